# Three-camera conveyor rig (seed ch. 4): the bundled conveyor bag (per rock a calibration
# triplet of the ball alone, then three re-orientations) replayed into the three-view node;
# volumes, overlays and diagnostics recorded, volumes echoed.
#   .venv/bin/agg launch graphs/conveyor.yaml
#   .venv/bin/agg echo /conveyor/particle_volume --field volume_m3      (from another shell)
name: conveyor
nodes:
  - name: three_view
    package: agg_recon3d
    executable: three_view
    namespace: conveyor
    parameters:
      ball_diameter_m: 0.0381        # the 1.5 in. white calibration ball
      specific_gravity: 2.65
      # c1: the seed's is 0.954; 0.9016 is this simulated rig's, fitted on a calibration set
      # (agg eval three-view --fit-c1-on data/conveyor_cal). Fit a real rig's the same way.
      systematic_correction: 0.9016
      tolerance_s: 0.05
  - name: recorder
    package: agg_capture
    executable: bag_recorder
    parameters:
      output: out/conveyor/results
      topics: [/conveyor/particle_volume, /conveyor/overlay, /diagnostics]
      compression: zstd
  - name: volumes
    command: [agg, echo, /conveyor/particle_volume, --field, estimated_mass_kg, --timeout, "120"]
  - name: conveyor_player
    package: agg_capture
    executable: bag_player
    parameters:
      bag: bags/sim_conveyor
      wait_for_subscribers_s: 60.0
      # the recorder and the echo subscribed to the node's outputs before the belt goes out
      wait_for_topics: [/conveyor/particle_volume:2, /conveyor/overlay:1]
      delay_s: 1.0                   # then the last publishers and subscribers match
    on_exit: shutdown
    shutdown_delay_s: 60.0           # at most: the graph stops once the last triplet is measured and recorded
