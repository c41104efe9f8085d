"""`ros2 param set` never lies: every node's own parameters are read at start into its core's
configs and declared read-only, so a set at run time is refused with the reason instead of
answering success while the node keeps the old value."""

from __future__ import annotations

import tempfile

import pytest
from agg_tools.cli.docs import REQUIRED_FOR_DESCRIPTION
from agg_tools.ros.introspect import node_entry_points, started_node
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

# a value of each type, to try: read-only refuses any value, the current one included
_TRIAL = {ParameterType.PARAMETER_BOOL: True, ParameterType.PARAMETER_INTEGER: 3,
          ParameterType.PARAMETER_DOUBLE: 2.7, ParameterType.PARAMETER_STRING: "changed",
          ParameterType.PARAMETER_STRING_ARRAY: ["/changed"], ParameterType.PARAMETER_DOUBLE_ARRAY: [1.0],
          ParameterType.PARAMETER_INTEGER_ARRAY: [1], ParameterType.PARAMETER_BOOL_ARRAY: [True]}


@pytest.mark.parametrize("entry", node_entry_points(), ids=lambda e: e.name)
def test_every_parameter_set_at_run_time_is_refused_with_the_reason(entry):
    with tempfile.TemporaryDirectory() as tmp:
        required = {name: (value.format(tmp=tmp) if isinstance(value, str) else value)
                    for name, value in REQUIRED_FOR_DESCRIPTION.get(entry.name, {}).items()}
        with started_node(entry, required) as node:
            own = sorted(set(node._parameters) - {"use_sim_time", "start_type_description_service"})
            assert own, entry.name
            for descriptor in node.describe_parameters(own):
                before = node.get_parameter_or(descriptor.name, Parameter(descriptor.name)).value
                result = node.set_parameters([Parameter(descriptor.name, value=_TRIAL[descriptor.type])])[0]
                assert not result.successful and "read-only" in result.reason, (descriptor.name, result.reason)
                assert node.get_parameter_or(descriptor.name, Parameter(descriptor.name)).value == before


def test_the_bag_player_answers_its_parameter_services_while_it_plays(harness, tmp_path):
    import rclpy
    from agg_tools.testing.bags import write_image_bag
    from agg_tools.testing.services import call_with_retry
    from rcl_interfaces.srv import GetParameters

    bag = write_image_bag(tmp_path / "images", count=60, width=32, height=24, rate_hz=5.0)
    launch = harness.launch({"nodes": [{"name": "bag_player", "package": "agg_capture", "executable": "bag_player",
                                        "parameters": {"bag": str(bag), "rate": 0.5, "wait_for_subscribers_s": 0.0}}]})
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(harness.env["ROS_DOMAIN_ID"]))
    try:
        launch.wait_for_line("started bag_player", 30)
        node = rclpy.create_node("asker", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        answer = call_with_retry(node, executor, GetParameters, "/bag_player/get_parameters",
                                 GetParameters.Request(names=["rate", "bag"]), timeout_s=40.0)
        assert answer is not None, launch.output
        rate, played = answer.values
        assert rate.double_value == 0.5 and played.string_value == str(bag)
        assert "published" not in launch.output                     # asked while it was still playing
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        launch.interrupt()
