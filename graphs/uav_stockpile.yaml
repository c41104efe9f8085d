# The stockpile job from a UAV fly-around (seed ch. 6, 8-10): the bundled orbit's images
# reconstructed to a metric cloud in the marker ground frame, cropped to the pile and
# thinned to the seed's density, split into rocks by 3D instance segmentation, every rock
# completed, measured, filtered by shape percentage and reported; everything recorded.
#   .venv/bin/agg launch graphs/uav_stockpile.yaml
#   .venv/bin/agg eval recon --results out/uav_stockpile/results --truth bags/sim_uav_orbit
#   .venv/bin/agg report out/uav_stockpile/results --out out/uav_stockpile/report
name: uav_stockpile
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
      sfm_threads: 1                 # the same poses on every run (threaded matching/BA differ slightly), ~10 s more
      dense_scale: 1.0                # full-resolution stereo: ~30 s more, finer rock surfaces
      dense_average: true             # one surface layer (the agreeing views' mean), not each view's noisy copy
      dense_min_consistent_views: 3   # a point needs 3 agreeing views: less of the noisy shell on rock flanks
      crop_radius_m: 1.2             # the pile and a ring of ground around it
      density_per_m2: 25000.0        # the seed's segmentation density
      remove_ground: true            # the reconstructed ground is not what PointGroup learnt from LiDAR scans
      ground_height_m: 0.008
  - name: stockpile_seg3d
    package: agg_seg3d
    executable: stockpile_seg3d
    namespace: seg3d
    parameters:
      cloud_topic: /recon/cloud
      model: pointgroup
      remove_ground: false           # the network separates rock from ground itself
  - name: shape_completion
    package: agg_complete
    executable: shape_completion
    namespace: complete
    parameters:
      instances_topic: /seg3d/instances
      sp_threshold: 0.75
      specific_gravity: 2.65
      volume_correction: none
      # a stereo surface is a shell of depth noise: each rock's points are cleaned harder and
      # moved onto their 40-neighbour plane before completion, so the hull does not grow with
      # the noise (chosen on simulated orbits seeds 1-2: `agg sim orbits --capture-seeds 1 2`,
      # then `agg eval stockpile --orbits` with --partial-std-ratio / --smooth-partial-neighbours;
      # README)
      partial_std_ratio: 1.5
      smooth_partial_neighbours: 40
      sample_id: uav_stockpile
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/uav_stockpile/results
      topics: [/recon/cloud, /recon/camera_poses, /recon/report, /seg3d/instances, /seg3d/labelled_cloud,
               /complete/completed, /complete/completed_cloud, /complete/gradation, /diagnostics]
      compression: zstd
  - name: report                     # the stockpile's gradation reports echoed; the graph ends with them (or,
                                     # a result lost upstream, gives up at the deadline: exit 9)
    command: [agg, echo, /complete/gradation, --count, "3", --timeout, "400", --deadline, "1800", --max-array, "8"]
    on_exit: shutdown
    shutdown_delay_s: 30.0           # at most: the graph stops once the nodes are done and recorded
  - name: uav_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_uav_orbit
      topics: [/uav/camera/camera_info, /uav/camera/image_raw/compressed]
      wait_for_subscribers_s: 60.0
      # the nodes, the recorder and the echo subscribed to each other's outputs before the images go out
      wait_for_topics: [/recon/cloud:2, /recon/camera_poses:1, /recon/report:1, /seg3d/instances:2,
                        /seg3d/labelled_cloud:1, /complete/completed:1, /complete/completed_cloud:1,
                        /complete/gradation:2]
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: continue
