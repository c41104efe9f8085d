"""`agg echo`: ros2-topic-echo-like text for every type on the graph."""

from __future__ import annotations

import numpy as np
import pytest
from agg_ros.convert import make_header, numpy_to_image
from agg_tools.bag import BagWriter, message_definition
from agg_tools.ros.format import format_message
from rclpy.serialization import serialize_message

QOS = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
        "liveliness": "automatic", "deadline_ns": 0, "lifespan_ns": 0, "liveliness_lease_duration_ns": 0,
        "avoid_ros_namespace_conventions": False}]


def _report():
    from agg_msgs.msg import GradationReport, MetricSummary
    report = GradationReport(header=make_header("map", 5_000_000_123), sample_id="RR3-pile-1",
                             size_metric="equivalent_diameter_m", size_unit="m", weighting="mass",
                             bin_edges=[0.05, 0.1, 0.2], counts=[3, 4], percent_passing=[42.5, 100.0],
                             sample_size=7, filters_applied=["shape_percentage>=0.5"])
    report.summaries = [MetricSummary(name="flat_elongated_ratio", unit="", count=7, mean=1.8, std=0.2,
                                      min=1.2, max=2.5, percentiles=[50.0], percentile_values=[1.7])]
    return report


def test_format_matches_ros2_topic_echo_layout():
    text = format_message(_report())
    assert text.startswith("header:\n  stamp:\n    sec: 5\n    nanosec: 123\n  frame_id: map\n")
    assert "sample_id: RR3-pile-1" in text
    assert "bin_edges:\n- 0.05\n- 0.1\n- 0.2" in text
    assert "summaries:\n- name: flat_elongated_ratio\n  unit: ''\n  count: 7\n" in text
    assert "filters_applied:\n- shape_percentage>=0.5" in text or "- 'shape_percentage>=0.5'" in text


def test_long_arrays_and_strings_are_summarised():
    image = numpy_to_image(np.zeros((480, 640, 3), np.uint8), "rgb8")
    text = format_message(image)
    assert "data: '<sequence type: uint8, length: 921600>'" in text
    assert len(text.splitlines()) < 20
    from std_msgs.msg import String
    assert format_message(String(data="x" * 300), max_string=10) == "data: xxxxxxxxxx..."


def _bag(tmp_path):
    from agg_msgs.msg import GradationReport
    path = tmp_path / "reports"
    with BagWriter(path) as writer:
        writer.add_topic("/report", "agg_msgs/msg/GradationReport",
                         message_definition("agg_msgs/msg/GradationReport"), QOS)
        writer.add_topic("/image", "sensor_msgs/msg/Image", message_definition("sensor_msgs/msg/Image"), QOS)
        for i in range(3):
            report = _report()
            report.sample_size = i
            writer.write("/report", 1_000_000 * (i + 1), serialize_message(report))
            writer.write("/image", 1_000_000 * (i + 1) + 1,
                         serialize_message(numpy_to_image(np.full((4, 300), i, np.uint8), "mono8")))
    assert isinstance(_report(), GradationReport)
    return path


def test_echo_agg_msgs_type_with_count_and_field(harness, tmp_path):
    bag = _bag(tmp_path)
    echo = harness.agg("echo", "/report", "--count", "2", "--timeout", "60", name="echo")
    field_echo = harness.agg("echo", "/report", "--field", "summaries", "--once", "--timeout", "60", name="echo field")
    # the echos subscribe once the player's publishers appear; the player waits for both
    code, output = harness.play(bag, "--topics", "/report", "--subscribers", "2", "--wait-for-subscribers", "60")
    assert code == 0, output
    assert echo.wait(30) == 0 and field_echo.wait(30) == 0
    documents = [d for d in echo.output.split("---") if d.strip()]
    assert len(documents) == 2
    assert "sample_size: 0" in documents[0] and "sample_size: 1" in documents[1]
    assert field_echo.output.startswith("value:\n- name: flat_elongated_ratio")
    image_echo = harness.agg("echo", "/image", "--once", "--timeout", "60", name="echo image")
    code, output = harness.play(bag, "--topics", "/image", "--wait-for-subscribers", "60")
    assert code == 0, output
    assert image_echo.wait(30) == 0
    assert "data: '<sequence type: uint8, length: 1200>'" in image_echo.output


def test_echo_gives_up_at_its_deadline_saying_how_many_came(harness, tmp_path):
    """--deadline: a graph that ends on its echo ends when the messages do not all come (a
    result lost upstream), with exit 9 and the count, instead of waiting for ever."""
    from agg_core.errors import ExitCode

    bag = _bag(tmp_path)
    echo = harness.agg("echo", "/report", "--count", "5", "--timeout", "60", "--deadline", "20", name="echo")
    code, output = harness.play(bag, "--topics", "/report", "--wait-for-subscribers", "60")
    assert code == 0, output
    assert echo.wait(60) == ExitCode.NO_RESULT
    assert "/report: 3 of 5 messages in 20 s; giving up" in echo.output
    code, output = harness.run_agg("echo", "/report", "--deadline", "5")
    assert code == ExitCode.USAGE and "with --count N or --once" in output


def test_a_hung_agg_process_shows_its_stacks_when_the_harness_gives_up(harness):
    """A replay test that times out prints where the process hung (faulthandler on SIGABRT),
    not only its output."""
    hung = harness.agg("echo", "/never", "--timeout", "600", name="hung echo")
    with pytest.raises(AssertionError) as failure:
        hung.wait(3)
    assert "hung echo did not exit within 3 s" in str(failure.value)
    assert "most recent call first" in str(failure.value)
    assert hung.process.poll() is not None
