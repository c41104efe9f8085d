"""The completion and stockpile commands end to end on tiny generated datasets: `agg train
completion` (tiny, resumable), `agg eval completion` on a pair dataset, `agg eval stockpile`
on a simulated pile with its per-rock truth (true labels and PointGroup), and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def tiny_pile(tmp_path_factory):
    from agg_capture.core.datasets import write_piles

    out = tmp_path_factory.mktemp("pile")
    write_piles(out, 1, 11, mix="RR3", rocks=27)
    return out


@pytest.fixture(scope="module")
def tiny_pairs(tmp_path_factory):
    from agg_capture.core.datasets import write_pairs

    out = tmp_path_factory.mktemp("pairs")
    write_pairs(out, 2, 5, orientations=4)
    return out


def test_eval_stockpile_with_true_labels_and_with_pointgroup(harness, tiny_pile, tmp_path):
    truth = json.loads((tiny_pile / "scene_0000.json").read_text())
    visible = sum(1 for r in truth["instances"] if r["visible_points"] > 0)
    code, output = harness.run_agg("eval", "stockpile", "--dataset", str(tiny_pile), "--segmentation", "truth",
                                   "--json", str(tmp_path / "truth.json"), "--quiet", timeout_s=600)
    assert code == 0, output
    assert "at SP >= 0.75, score >= 0.9:" in output and "ESD MAPE" in output
    result = json.loads((tmp_path / "truth.json").read_text())
    pile = result["piles"][0]
    assert pile["truth_rocks"] == visible and pile["matched"] >= visible - 2
    row = next(r for r in result["table"]["all"] if r["sp_level"] == 0.75)
    assert 0 < row["rocks"] <= pile["matched"]
    assert row["equivalent_spherical_diameter_m_mape_pct"] < 25          # a working chain, not a target
    assert "analysis settings other than the defaults: none" in output
    # with --graph the pile is analysed as that graph's shape_completion node would, the flags over it
    lidar_graph = str(Path(__file__).resolve().parents[1] / "graphs" / "lidar_stockpile.yaml")
    code, output = harness.run_agg("eval", "stockpile", "--dataset", str(tiny_pile), "--graph", lidar_graph,
                                   "--quiet", timeout_s=600)
    assert code == 0 and "segmentation pointgroup" in output, output
    assert "analysis settings other than the defaults: smooth_partial_neighbours=10" in output


def test_eval_stockpile_flags_override_the_graphs_analysis_settings():
    import argparse

    from agg_core.errors import UsageError
    from agg_eval.cli.stockpile import add_arguments, analysis_config, changed_settings

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    lidar_graph = str(Path(__file__).resolve().parents[1] / "graphs" / "lidar_stockpile.yaml")
    assert changed_settings(analysis_config(parser.parse_args([]))) == "none"
    from_graph = analysis_config(parser.parse_args(["--graph", lidar_graph]))
    assert changed_settings(from_graph) == "smooth_partial_neighbours=10"
    overridden = analysis_config(parser.parse_args(["--graph", lidar_graph, "--smooth-partial-neighbours", "0",
                                                    "--sp-threshold", "0.6"]))
    assert overridden.smooth_partial_neighbours == 0 and changed_settings(overridden) == "sp_threshold=0.6"
    with pytest.raises(UsageError, match=r"completion settings \(--graph .*lidar_stockpile.yaml\)"):
        analysis_config(parser.parse_args(["--graph", lidar_graph, "--completion-views", "0"]))


def test_eval_and_train_completion_on_a_pair_dataset(harness, tiny_pairs, tmp_path):
    code, output = harness.run_agg("eval", "completion", "--dataset", str(tiny_pairs), "--split", "test",
                                   "--limit", "8", "--json", str(tmp_path / "pairs.json"), "--quiet", timeout_s=600)
    assert code == 0, output
    assert "split test: 8 pairs of 1 rocks" in output and "MAPE % vs complete cloud" in output
    summary = json.loads((tmp_path / "pairs.json").read_text())["summary"]
    assert summary["pairs"] == 8 and 0 < summary["chamfer_mm"] < 5
    # where the 3D FER error comes from: per sensor count, and the shape's part along the truth's box axes
    assert "along the complete cloud's box axes" in output and "by sensors seeing the partial" in output
    assert sum(row["pairs"] for row in summary["fer_by_sensors"].values()) == 8
    assert 0 <= summary["fer_in_truth_box_mape_pct"] < 100
    weights = tmp_path / "tiny.pt"
    arguments = ["train", "completion", "--dataset", str(tiny_pairs), "--out", str(weights), "--epochs", "1",
                 "--limit", "8", "--batch-size", "4", "--output-factors", "1,2", "--quiet"]
    code, output = harness.run_agg(*arguments, timeout_s=600)
    assert code == 0 and weights.is_file(), output
    code, output = harness.run_agg(*arguments, timeout_s=600)
    assert code == 0 and "resuming" in output, output


def test_the_commands_name_bad_input(harness, tmp_path):
    code, output = harness.run_agg("eval", "stockpile", "--dataset", str(tmp_path), "--quiet")
    assert code != 0 and "not a piles dataset" in output
    code, output = harness.run_agg("eval", "stockpile", "--quiet")
    assert code != 0 and "give --dataset (simulated pile scans) or --orbits" in output
    uav_graph = str(Path(__file__).resolve().parents[1] / "graphs" / "uav_stockpile.yaml")
    code, output = harness.run_agg("eval", "stockpile", "--orbits", str(tmp_path), "--graph", uav_graph,
                                   "--min-consistent-views", "0", "--quiet")
    assert code != 0 and "--min-consistent-views: min_consistent_views=0: at least 1" in output
    code, output = harness.run_agg("eval", "stockpile", "--orbits", str(tmp_path), "--graph", uav_graph, "--quiet")
    assert code != 0 and "no orbit_*/truth.json" in output and "agg sim orbits" in output
    code, output = harness.run_agg("eval", "stockpile", "--dataset", str(tmp_path), "--no-dense-average", "--quiet")
    assert code != 0 and "they need --orbits" in output
    code, output = harness.run_agg("eval", "stockpile", "--orbits", str(tmp_path), "--graph", str(tmp_path / "none.yaml"))
    assert code != 0 and "--graph" in output and "none.yaml" in output
    (tmp_path / "lidar.yaml").write_text("nodes:\n  - name: idle\n    command: [sleep, '1']\n")
    code, output = harness.run_agg("eval", "stockpile", "--orbits", str(tmp_path), "--graph", str(tmp_path / "lidar.yaml"))
    assert code != 0 and "has 0 multiview_reconstruction nodes" in output
    # the UAV orbits are analysed with the graph's shape_completion settings: a bad one is named
    bad_setting = Path(uav_graph).read_text().replace("smooth_partial_neighbours: 40", "smooth_partial_neighbours: 2")
    assert "smooth_partial_neighbours: 2" in bad_setting
    (tmp_path / "bad.yaml").write_text(bad_setting)
    code, output = harness.run_agg("eval", "stockpile", "--orbits", str(tmp_path), "--graph", str(tmp_path / "bad.yaml"))
    assert code != 0 and "bad.yaml" in output and "smooth_partial_neighbours 2" in output, output
    code, output = harness.run_agg("eval", "completion", "--dataset", str(tmp_path), "--quiet")
    assert code != 0 and "not a shape-pair dataset" in output
    code, output = harness.run_agg("train", "completion", "--dataset", str(tmp_path), "--out", str(tmp_path / "w.pt"),
                                   "--output-factors", "one,two")
    assert code != 0 and "--output-factors" in output


def test_fer_along_the_truths_box_axes_separates_shape_from_box_orientation():
    """The complete cloud itself has no FER error along its own box axes; the same shape turned
    45 degrees about its longest axis has the same FER in its own box but not along the truth's
    axes (that part of an error is the box turning, not the shape)."""
    import numpy as np
    from agg_core.morphology3d import morphology_of_points
    from agg_eval.completion import fer_in_truth_box_error_pct

    rng = np.random.default_rng(0)
    complete = rng.uniform(-1, 1, size=(3000, 3)) * np.array([0.06, 0.03, 0.015])
    true_fer = morphology_of_points(complete).flat_elongated_ratio
    assert fer_in_truth_box_error_pct(complete, complete, true_fer) == pytest.approx(0, abs=1e-6)
    angle = np.radians(45)
    turned = complete @ np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]).T
    assert morphology_of_points(turned).flat_elongated_ratio == pytest.approx(true_fer, rel=0.01)
    assert fer_in_truth_box_error_pct(turned, complete, true_fer) < -30
