"""The ROS layer every node uses: numpy <-> Image / PointCloud2 / CameraInfo / Header, agg_core's
measurements <-> agg_msgs, QoS profiles, diagnostics and counters, parameters from dataclasses,
the node runner, the bounded worker, and the transport defaults. Nothing here measures anything:
the algorithms are agg_core's and each perception package's core."""
