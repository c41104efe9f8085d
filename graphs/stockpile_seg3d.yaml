# Stockpile clouds (seed ch. 8): the bundled 15-LiDAR stockpile scan replayed into the 3D
# instance segmentation node; the instance array, the labelled cloud and diagnostics
# recorded (the node logs each cloud's rock count).
#   .venv/bin/agg launch graphs/stockpile_seg3d.yaml
#   .venv/bin/python tools/demo_seg3d_report.py out/stockpile_seg3d/results bags/sim_lidar_stockpile
# Live: `agg echo /seg3d/instances --field source_point_count` beside it.
name: stockpile_seg3d
nodes:
  - name: stockpile_seg3d
    package: agg_seg3d
    executable: stockpile_seg3d
    namespace: seg3d
    parameters:
      cloud_topic: /lidar/merged/points
      model: pointgroup              # pointgroup (default) or geometric
      remove_ground: false           # the network separates rock from ground itself
      density_per_m2: 0.0            # keep the scan's density (the network was trained on it)
      queue_depth: 4
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/stockpile_seg3d/results
      topics: [/seg3d/instances, /seg3d/labelled_cloud, /diagnostics]
      compression: zstd
  - name: lidar_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_lidar_stockpile
      topics: [/lidar/merged/points]
      wait_for_subscribers_s: 60.0
      wait_for_topics: [/seg3d/instances:1, /seg3d/labelled_cloud:1]   # the recorder on the node's outputs
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: shutdown
    shutdown_delay_s: 300.0          # at most: the graph stops once the scan is segmented and recorded
