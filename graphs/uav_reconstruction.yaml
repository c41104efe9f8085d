# Multi-view reconstruction (seed ch. 6, 10): the bundled UAV orbit (24 JPEG images of an RR3
# pile with the three field markers) replayed into multiview_reconstruction; the metric
# cloud, camera poses, quality report and the pile's bulk volume recorded, the report echoed.
#   .venv/bin/agg launch graphs/uav_reconstruction.yaml
#   .venv/bin/agg eval recon --results out/uav_reconstruction/results --truth bags/sim_uav_orbit \
#       --cell-height median --base plane       # the volume by pile_volume's measure
name: uav_reconstruction
nodes:
  - name: multiview_reconstruction
    package: agg_recon3d
    executable: multiview_reconstruction
    namespace: recon
    parameters:
      camera: /uav/camera
      compressed: true
      scale_reference: markers
      blue_red_m: 1.6                # tape-measured distances between the marker crosses
      blue_yellow_m: 2.2627
      marker_height_m: 0.10
      reconstruct_after_idle_s: 3.0  # the end of the flight
      dense_scale: 1.0                # full-resolution stereo: ~30 s more, finer surfaces
      sfm_threads: 1                 # the same poses, cloud and volume on every run (threaded matching/BA
                                     # differ slightly, and this low pile's volume moved 5 points with them)
      dense_max_free_space_violations: 0   # the free-space filter chosen on the validation orbits
      dense_free_space_support_ratio: 0.1  # (docs/results.md): drops stereo's fattening at rock edges
  - name: pile_volume
    package: agg_complete
    executable: pile_volume
    namespace: pile
    parameters:
      cloud_topic: /recon/cloud
      base: plane                    # the ground around the pile
      cell_m: 0.01
      cell_height: median            # a cell's mean is pulled down by the oblique cameras' points on the
                                     # rocks' flanks (-10% on perfect depth; the median +0.6%)
      specific_gravity: 2.65         # the tonnage: Gs and the pile's porosity (set your pile's), or a
      porosity: 0.4                  # bulk_density_kg_m3
      sample_id: uav_orbit
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/uav_reconstruction/results
      topics: [/recon/cloud, /recon/camera_poses, /recon/report, /pile/volume, /diagnostics]
      compression: zstd
  - name: report                     # the quality report echoed; the graph ends with it (or at the deadline)
    command: [agg, echo, /recon/report, --count, "1", --timeout, "300", --deadline, "1200", --max-array, "4"]
    on_exit: shutdown
    shutdown_delay_s: 60.0           # at most: the graph stops once the pile's volume is measured and recorded
  - name: uav_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_uav_orbit
      topics: [/uav/camera/camera_info, /uav/camera/image_raw/compressed]
      wait_for_subscribers_s: 60.0
      # pile_volume, the recorder and the echo subscribed to the outputs before the images go out
      wait_for_topics: [/recon/cloud:2, /recon/camera_poses:1, /recon/report:2, /pile/volume:1]
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: continue
