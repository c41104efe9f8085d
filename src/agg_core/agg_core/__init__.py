"""The pure core shared by the packages: 2D and 3D morphology (the exact minimum-volume box),
gradations, instance metrics, units, rig constants, stamp pairing, point sampling, ground truth
and labelled-photo formats, the training loop. No ROS: the ROS layer is agg_ros, the CLI and
bag tools agg_tools."""
