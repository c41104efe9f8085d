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
      systematic_correction: 0.954   # the seed's c1; fit your rig's with `agg eval three-view --fit-c1-on`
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
    on_exit: shutdown
