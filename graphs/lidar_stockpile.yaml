# The main stockpile job (seed ch. 8-10), LiDAR rig: the bundled 15-LiDAR stockpile scan
# replayed as the rig publishes it (each scanner's cloud in its own frame, their poses on
# /tf_static), merged into the map frame, split into rocks by 3D instance segmentation, every rock completed by SnowflakeNet, measured,
# filtered by shape percentage and reported; the pile's bulk volume and tonnage measured; everything
# recorded.
#   .venv/bin/agg launch graphs/lidar_stockpile.yaml
#   .venv/bin/agg report out/lidar_stockpile/results --out out/lidar_stockpile/report
#   .venv/bin/python tools/demo_stockpile_report.py out/lidar_stockpile/results bags/sim_lidar_stockpile
# Live: `agg echo /complete/gradation --field sample_size` beside it.
name: lidar_stockpile
nodes:
  - name: cloud_merge
    package: agg_seg3d
    executable: cloud_merge
    namespace: lidar
    parameters:
      input_topics: [/lidar/l00/points, /lidar/l01/points, /lidar/l02/points, /lidar/l03/points, /lidar/l04/points,
                     /lidar/l05/points, /lidar/l06/points, /lidar/l07/points, /lidar/l08/points, /lidar/l09/points,
                     /lidar/l10/points, /lidar/l11/points, /lidar/l12/points, /lidar/l13/points, /lidar/l14/points]
      output_topic: /lidar/map/points
      target_frame: map              # each scanner's cloud moved by its transform on /tf_static
  - name: stockpile_seg3d
    package: agg_seg3d
    executable: stockpile_seg3d
    namespace: seg3d
    parameters:
      cloud_topic: /lidar/map/points
      model: pointgroup
      remove_ground: false           # the network separates rock from ground itself
      queue_depth: 4
  - name: shape_completion
    package: agg_complete
    executable: shape_completion
    namespace: complete
    parameters:
      instances_topic: /seg3d/instances
      sp_threshold: 0.75             # seed ch. 10: rocks seen less are reported, not counted
      specific_gravity: 2.65
      volume_correction: none        # or seed_densely_stacked / seed_flat_layered / a factor
      # each rock's points moved onto their 10-neighbour plane before completion: the scan's
      # range noise out of the hull (chosen on the validation piles, data/piles_val and
      # data/piles_val2, `agg eval stockpile --smooth-partial-neighbours K`; README)
      smooth_partial_neighbours: 10
      sample_id: lidar_stockpile
      queue_depth: 4
  - name: pile_volume
    package: agg_complete
    executable: pile_volume
    namespace: pile
    parameters:
      cloud_topic: /lidar/map/points
      base: plane                    # the ground around the pile
      cell_m: 0.01
      cell_height: surface           # each scanner's surface (the merged cloud's vp_x, vp_y, vp_z); chosen on the
                                     # validation piles at rest (`agg eval volume --dataset data/piles_val_clear`)
      specific_gravity: 2.65         # the tonnage: Gs and the pile's porosity (set your pile's), or a
      porosity: 0.4                  # bulk_density_kg_m3
      sample_id: lidar_stockpile
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/lidar_stockpile/results
      topics: [/lidar/map/points, /seg3d/instances, /seg3d/labelled_cloud, /complete/completed, /complete/completed_cloud,
               /complete/gradation, /pile/volume, /diagnostics]
      compression: zstd
  - name: report                     # the stockpile's gradation reports echoed; the graph ends with them (or,
                                     # a result lost upstream, gives up at the deadline: exit 9)
    command: [agg, echo, /complete/gradation, --count, "3", --timeout, "120", --deadline, "900", --max-array, "8"]
    on_exit: shutdown
    shutdown_delay_s: 30.0           # at most: the graph stops once the nodes are done and recorded
  - name: lidar_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_lidar_stockpile
      topics: [/tf_static, /lidar/l00/points, /lidar/l01/points, /lidar/l02/points, /lidar/l03/points,
               /lidar/l04/points, /lidar/l05/points, /lidar/l06/points, /lidar/l07/points, /lidar/l08/points,
               /lidar/l09/points, /lidar/l10/points, /lidar/l11/points, /lidar/l12/points, /lidar/l13/points,
               /lidar/l14/points]
      wait_for_subscribers_s: 60.0
      # the nodes and the recorder subscribed to each other's outputs before the scan goes out
      # (a fixed 3 s delay was short on a loaded 2-core machine: the merged scan went out first)
      wait_for_topics: [/lidar/map/points:3, /seg3d/instances:2, /complete/completed:1, /complete/gradation:2,
                        /pile/volume:1]
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: continue                # the report's echo ends the graph once the pile is reported
