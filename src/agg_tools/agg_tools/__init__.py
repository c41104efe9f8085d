"""The tools around the graph: the `agg` CLI, rosbag2 MCAP reading and writing and their ROS
side (player, recorder, message types from bag schemas), the launcher, the interface builder,
photo folders to bags, and the replay-test harness with its bad-input corpus."""
