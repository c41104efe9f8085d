# Stockpile photos (seed ch. 5): the bundled handheld walk-around bag replayed into the 2D
# instance segmentation node; instances, label images, overlays, per-image and run
# gradations and diagnostics recorded, the run's gradation echoed.
#   .venv/bin/agg launch graphs/stockpile_2d.yaml
#   .venv/bin/agg report out/stockpile_2d/results --out out/stockpile_2d/report \
#       --truth bags/sim_stockpile_photos/ground_truth.json
name: stockpile_2d
nodes:
  - name: stockpile_2d
    package: agg_segment2d
    executable: stockpile_2d
    namespace: stockpile
    parameters:
      camera: /camera
      model: unet                    # unet (default), maskrcnn or watershed
      ball_diameter_m: 0.05715       # the 2.25 in. blue calibration ball
      fer_3d: 2.0                    # assumed 3D flat and elongated ratio (seed: ~1.9-2.0 for riprap)
      specific_gravity: 2.65
      queue_depth: 8                 # a walk-around bag: keep every photo
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/stockpile_2d/results
      topics: [/stockpile/instances, /stockpile/overlay, /stockpile/gradation, /stockpile/image_gradation,
               /diagnostics]
      compression: zstd
  - name: gradation
    command: [agg, echo, /stockpile/gradation, --field, summaries, --timeout, "180"]
  - name: photo_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_stockpile_photos
      wait_for_subscribers_s: 60.0
      # the recorder and the echo subscribed to the node's outputs before the photos go out
      wait_for_topics: [/stockpile/instances:1, /stockpile/overlay:1, /stockpile/gradation:2,
                        /stockpile/image_gradation:1]
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: shutdown
    shutdown_delay_s: 120.0          # at most: the graph stops once the last photos are segmented and recorded
