# The demo graph: replay two bundled recordings of the simulated world (the conveyor
# three-view rig and the 15-LiDAR stockpile scan) into the graph; the three-view node
# measures every rock on the conveyor; record what the graph carries and echo each rock's
# volume and mass. The stockpile stages join as their packages land (agg_seg3d, agg_complete).
#   .venv/bin/agg launch graphs/demo.yaml
name: demo
nodes:
  - name: three_view
    package: agg_recon3d
    executable: three_view
    namespace: conveyor
    parameters:
      systematic_correction: 0.9016   # this simulated rig's c1 (see graphs/conveyor.yaml)
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/demo/recorded
      topics: [/conveyor/top/image_raw, /conveyor/front/image_raw, /conveyor/side/image_raw,
               /conveyor/top/camera_info, /conveyor/front/camera_info, /conveyor/side/camera_info,
               /lidar/merged/points, /conveyor/particle_volume, /conveyor/overlay, /diagnostics]
      compression: zstd
  - name: rocks
    command: [agg, echo, /conveyor/particle_volume, --timeout, "120", --field, estimated_mass_kg]
  - name: lidar_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_lidar_stockpile
      topics: [/lidar/merged/points]
  - name: conveyor_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_conveyor
      rate: 2.0
      wait_for_subscribers_s: 60.0
      # the recorder and the echo subscribed to the node's outputs before the belt goes out
      wait_for_topics: [/conveyor/particle_volume:2, /conveyor/overlay:1]
      delay_s: 1.0                   # then the last publishers and subscribers match
      min_subscribers: 2               # three_view and the recorder
    on_exit: shutdown
    shutdown_delay_s: 60.0           # at most: the graph stops once the last triplet is measured and recorded
