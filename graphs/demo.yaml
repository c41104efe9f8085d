# The demo graph: replay two bundled recordings of the simulated world (the conveyor
# three-view rig and the 15-LiDAR stockpile scan) into the graph, record what the graph
# carries, and echo one camera calibration. Perception nodes join this graph as the later
# packages land (agg_segment2d, agg_recon3d, agg_seg3d, agg_complete).
#   .venv/bin/agg launch graphs/demo.yaml
name: demo
nodes:
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/demo/recorded
      topics: [/conveyor/top/image_raw, /conveyor/front/image_raw, /conveyor/side/image_raw,
               /conveyor/top/camera_info, /conveyor/front/camera_info, /conveyor/side/camera_info,
               /lidar/merged/points]
      compression: zstd
  - name: calibration
    command: [agg, echo, /conveyor/top/camera_info, --once, --field, k, --timeout, "60"]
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
    on_exit: shutdown
