# The demo graph: replay the bundled rig recording into the graph, record what the graph
# carries, and echo one camera calibration. Perception nodes join this graph as the
# later packages land (agg_segment2d, agg_seg3d, agg_complete).
#   .venv/bin/agg launch graphs/demo.yaml
name: demo
nodes:
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/demo/recorded
      topics: [/rig/camera/image_raw, /rig/camera/camera_info, /rig/lidar/points]
      compression: zstd
  - name: calibration
    command: [agg, echo, /rig/camera/camera_info, --once, --field, k, --timeout, "60"]
  - name: player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sensor_smoke
      rate: 1.0
    on_exit: shutdown
