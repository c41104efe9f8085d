"""What a QA/QC engineer signs: D-values read on the rocks' own curve (not snapped to bins),
the per-rock table in SI or US units, and the verdict against a specification's bands with
a bootstrap interval per control point (undecided when the sample is too small)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from agg_core.errors import ExitCode, UsageError
from agg_core.gradation import STANDARD_BINS, d_values, gradation
from agg_core.specs import evaluate_spec, find_spec, load_spec_file

INCH = 0.0254


def test_d_values_are_read_on_the_rocks_curve_not_on_the_bins():
    edges = STANDARD_BINS["equivalent_diameter_m"][1]
    sizes = np.array([0.110, 0.120, 0.130, 0.140])
    curve = gradation(sizes, edges, size_metric="equivalent_diameter_m", size_unit="m")
    d10, d50, d90 = curve.d_values((10, 50, 90))
    # Hazen positions 12.5, 37.5, 62.5, 87.5 %: D50 halfway (log) between 0.12 and 0.13
    assert d50 == pytest.approx(np.sqrt(0.12 * 0.13), rel=1e-9)
    assert d10 == pytest.approx(0.110) and d90 == pytest.approx(0.140)
    assert not np.isclose(d50, edges).any()                         # no bin edge
    by_mass = gradation(sizes, edges, size_metric="equivalent_diameter_m", size_unit="m", masses=[1, 1, 1, 9])
    assert by_mass.d_values((50,))[0] > 0.135                       # the heavy rock carries the mass curve
    run = curve + gradation([0.5], edges, size_metric="equivalent_diameter_m", size_unit="m")
    assert run.sample_size == 5 and run.d_values((100,))[0] == pytest.approx(0.5)
    assert np.isnan(d_values([], None, (50,))).all()


def test_the_gradation_message_carries_the_interpolated_d_values():
    from agg_ros.agg_convert import gradation_to_msg

    edges = STANDARD_BINS["mass_kg"][1]
    message = gradation_to_msg(gradation([1.0, 2.0, 4.0], edges, size_metric="mass_kg", size_unit="kg"))
    assert list(message.d_percents) == [10, 15, 30, 50, 60, 85, 90, 100]
    assert message.d_values[3] == pytest.approx(2.0) and message.d_values[-1] == pytest.approx(4.0)


def test_rock_rows_in_si_and_us_units():
    from agg_core.rocks import RockRow, rows_to_csv, rows_to_json

    row = RockRow("/complete/completed", "completed", 5, "map", "pile", 3, "metric cloud", False,
                  "shape percentage 0.50 < 0.75", "shape_percentage>=0.75", intermediate_dimension_m=0.254,
                  mass_kg=4.5359237, volume_m3=0.0283168466)
    csv_us = rows_to_csv([row], "us").splitlines()
    header = csv_us[0].split(",")
    assert "intermediate_dimension_in" in header and "mass_lb" in header and "volume_ft3" in header
    values = dict(zip(header, csv_us[1].split(",")))
    assert float(values["intermediate_dimension_in"]) == pytest.approx(10.0)
    assert float(values["mass_lb"]) == pytest.approx(10.0) and float(values["volume_ft3"]) == pytest.approx(1.0)
    assert values["counted"] == "False" and values["sphericity"] == ""             # NaN: an empty cell
    rock = json.loads(rows_to_json([row], "si"))["rocks"][0]
    assert rock["mass_kg"] == pytest.approx(4.5359237) and rock["sphericity"] is None


def _fp14_sample(spec, count, rng):
    """Intermediate dimensions whose count curve runs through the middle of the band."""
    points = spec.points
    percents = np.array([0.0] + [p.percent for p in points])
    middles = np.array([points[0].low_si] + [math.sqrt(p.low_si * p.high_si) for p in points])
    return np.exp(np.interp(rng.uniform(0, 100, count), percents, np.log(middles)))


def test_a_large_sample_in_the_band_passes_a_small_one_is_undecided_another_class_fails():
    spec, family = find_spec("FP14-3")
    rng = np.random.default_rng(7)
    big = _fp14_sample(spec, 2000, rng)
    verdict = evaluate_spec(spec, big)
    assert verdict.sample_size == 2000
    assert [p.status for p in verdict.points[:3]] == ["pass", "pass", "pass"], verdict.points
    small = evaluate_spec(spec, big[:6])
    assert small.status == "undecided" and any(p.status == "undecided" for p in small.points)
    other = evaluate_spec(find_spec("FP14-6")[0], big)
    assert other.status == "fail"
    ranked = sorted(family, key=lambda s: evaluate_spec(s, big, resamples=1).distance())
    assert ranked[0].name == "FP14-3"


@pytest.mark.parametrize("text, reason", [
    ("standard: x\nbasis: count\nmeasure: mass\nclasses: {A: [[50, 1, 2]]}\n", "missing 'unit'"),
    ("standard: x\nbasis: count\nmeasure: mass\nunit: lb\nclasses:\n  A: [[50, 1, 2], [100, 3, 1]]\n",
     ":6: class A: at 100% min 3 is above max 1"),
    ("standard: x\nbasis: count\nmeasure: mass\nunit: lb\nclasses:\n  A: [[50, 5, 9], [100, 3, 4]]\n",
     ":6: class A: limits fall from 50% to 100%"),
    ("standard: x\nbasis: count\nmeasure: mass\nunit: lb\nclasses:\n  A: [[50, 1, 5]]\n  B: [[50, 2, 6]]\n",
     ":7: classes A and B overlap at every control point"),
    ("standard: x\nbasis: count\nmeasure: weight\nunit: lb\nclasses: {A: [[50, 1, 2]]}\n", "measure 'weight'"),
    ("standard: x\nbasis: count\nmeasure: mass\nunit: in\nclasses: {A: [[50, 1, 2]]}\n", "unit 'in' does not measure"),
])
def test_bad_spec_files_are_refused_with_the_line(tmp_path, text, reason):
    path = tmp_path / "bands.yaml"
    path.write_text(text)
    with pytest.raises(UsageError, match=re.escape(reason)):
        load_spec_file(path)


def test_unknown_spec_names_the_known_ones():
    with pytest.raises(UsageError, match="unknown spec 'RR9'; known: FP14-1, FP14-1-MASS"):
        find_spec("RR9")


def _results_bag(path: Path) -> Path:
    """A results bag as shape_completion records it: one scan's completed rocks (accepted and
    not) and the run's gradation."""
    from agg_core.morphology3d import Morphology3D
    from agg_ros.agg_convert import gradation_to_msg, morphology3d_to_msg
    from agg_ros.convert import make_header
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from rclpy.serialization import serialize_message

    from agg_msgs.msg import CompletedShape, CompletedShapeArray

    rng = np.random.default_rng(3)
    spec = find_spec("FP14-3")[0]
    dims = _fp14_sample(spec, 40, rng)
    shapes = []
    for index, b in enumerate(dims):
        morphology = Morphology3D(volume_m3=b**3 * 0.6, surface_area_m2=5 * b**2, equivalent_spherical_diameter_m=b * 1.1,
                                  shortest_dimension_m=0.6 * b, intermediate_dimension_m=b, longest_dimension_m=1.6 * b,
                                  flat_elongated_ratio=1.6 / 0.6, sphericity=0.8)
        accepted = index % 10 != 0
        shapes.append(CompletedShape(id=index + 1, shape_percentage=0.9 if accepted else 0.5, instance_score=0.95,
                                     accepted=accepted, morphology=morphology3d_to_msg(morphology),
                                     density_kg_m3=2650.0, estimated_mass_kg=b**3 * 0.6 * 2650,
                                     corrected_volume_m3=b**3 * 0.6, corrected_mass_kg=b**3 * 0.6 * 2650))
    array = CompletedShapeArray(header=make_header("map", 1_700_000_000_000_000_000), shapes=shapes,
                                instance_count=40, completed_count=40, accepted_count=36, shape_percentage_threshold=0.75)
    kept = dims[[i % 10 != 0 for i in range(40)]]
    report = gradation_to_msg(gradation(kept * 1.1, STANDARD_BINS["equivalent_diameter_m"][1],
                                        size_metric="equivalent_diameter_m", size_unit="m",
                                        filters=["shape_percentage>=0.75"]), sample_id="pile_1",
                              header=make_header("map", 1_700_000_000_000_000_000))
    with BagWriter(path) as writer:
        for topic, type_name, message in (("/complete/completed", "agg_msgs/msg/CompletedShapeArray", array),
                                          ("/complete/gradation", "agg_msgs/msg/GradationReport", report)):
            writer.add_topic(topic, type_name, message_definition(type_name), [RELIABLE_VOLATILE])
            writer.write(topic, 1_700_000_000_000_000_000, serialize_message(message))
    return path


def test_export_and_report_with_a_spec_verdict(harness, tmp_path):
    bag = _results_bag(tmp_path / "results")
    code, output = harness.run_agg("export", str(bag), "--csv", str(tmp_path / "rocks.csv"), "--json",
                                   str(tmp_path / "rocks.json"), "--units", "us")
    assert code == 0, output
    assert "/complete/completed: 40 rocks, 36 counted in the gradation" in output
    rocks = json.loads((tmp_path / "rocks.json").read_text())["rocks"]
    assert len(rocks) == 40 and {r["sample_id"] for r in rocks} == {"pile_1"}
    assert rocks[0]["counted"] is False and rocks[0]["why_not"] == "shape percentage 0.50 < 0.75"
    assert rocks[1]["filters"] == "shape_percentage>=0.75" and rocks[1]["mass_lb"] > 0
    assert "intermediate_dimension_in" in (tmp_path / "rocks.csv").read_text().splitlines()[0]

    code, output = harness.run_agg("report", str(bag), "--out", str(tmp_path / "report"), "--spec", "FP14-3",
                                   "--units", "us")
    assert code == 0, output
    assert "/complete/completed against FP14-3:" in output and "best-matching class FP14-3" in output
    assert "36 rocks" in output and "D50:" in output
    page = (tmp_path / "report" / "index.html").read_text()
    assert "FP14-3" in page and "95% interval" in page and "(bin)" not in page
    assert (tmp_path / "report" / "rocks.csv").is_file()

    code, output = harness.run_agg("report", str(bag), "--out", str(tmp_path / "r2"), "--spec", "RR9")
    assert code == ExitCode.USAGE and "known: FP14-1" in output


def test_a_bag_without_rocks_says_which_topics_it_has(harness):
    bag = Path(__file__).resolve().parents[1] / "bags" / "sensor_smoke"
    code, output = harness.run_agg("export", str(bag), "--csv", "/tmp/never.csv")
    assert code == ExitCode.USAGE
    assert "no measured rocks recorded" in output and "/rig/camera/image_raw (sensor_msgs/msg/Image)" in output


def test_photo_rocks_count_unless_cut_by_the_border_or_unscaled_and_the_ball_is_no_rock():
    from agg_ros.agg_convert import instances2d_to_rows
    from agg_ros.convert import make_header

    from agg_msgs.msg import Instance2D, Instance2DArray

    def instance(number, label="rock", border=False):
        item = Instance2D(id=number, label=label, touches_border=border, score=0.9, estimated_mass_kg=2.0)
        item.morphology.equivalent_diameter_m, item.morphology.feret_min_m = 0.1, 0.08
        return item

    array = Instance2DArray(header=make_header("camera_optical", 5), scale_source="ball",
                            instances=[instance(1), instance(2, border=True), instance(3, "calibration_ball")])
    rows = instances2d_to_rows(array, source="/stockpile/instances", filters=["touches_border=false"])
    assert [(r.rock_id, r.counted, r.why_not) for r in rows] == [(1, True, ""), (2, False, "cut by the image border")]
    assert rows[0].intermediate_dimension_m == pytest.approx(0.08) and rows[0].scale_source == "ball"
    array.scale_source = "none"
    assert {r.why_not for r in instances2d_to_rows(array, source="s")} == {"no scale in this photo: sizes in pixels only"}


def test_a_results_bag_recorded_before_the_d_values_still_reports(harness, tmp_path):
    """GradationReport gained d_percents and d_values: a bag recorded with the older definition
    is decoded with its own (mcap_ros2's dynamic decoder), the D-values then read on the bins."""
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from mcap_ros2._dynamic import serialize_dynamic

    type_name = "agg_msgs/msg/GradationReport"
    old = "\n".join(line for line in message_definition(type_name).splitlines()
                    if not line.startswith(("float64[] d_percents", "float64[] d_values")))
    encode = serialize_dynamic(type_name, old)[type_name]
    edges = list(STANDARD_BINS["mass_kg"][1])
    message = {"header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": ""}, "sample_id": "old", "size_metric": "mass_kg",
               "size_unit": "kg", "weighting": "mass", "bin_edges": edges, "counts": [0] * (len(edges) - 2) + [3],
               "percent_passing": [0.0] * (len(edges) - 2) + [100.0], "summaries": [], "sample_size": 3,
               "rejected_count": 0, "filters_applied": []}
    with BagWriter(tmp_path / "old") as writer:
        writer.add_topic("/complete/gradation", type_name, old, [RELIABLE_VOLATILE])
        writer.write("/complete/gradation", 1_000_000_000, encode(message))
    code, output = harness.run_agg("report", str(tmp_path / "old"), "--out", str(tmp_path / "report"))
    assert code == 0, output
    assert "old mass_kg: 3 particles" in output
    assert "(bin)" in (tmp_path / "report" / "index.html").read_text()
