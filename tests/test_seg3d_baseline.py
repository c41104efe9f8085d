"""The geometric (local-convexity) baseline for stockpile clouds, and `agg eval seg3d`."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from agg_core.instance_metrics import label_iou_matrix, score_instances
from agg_seg3d.core.geometric import GeometricSegmenter, remove_ground


def _two_rocks_on_ground(seed: int = 0):
    """Two touching spheres (r 5 cm) resting on a ground plane, sampled on their surfaces."""
    rng = np.random.default_rng(seed)
    ground = np.c_[rng.uniform(-0.3, 0.3, (6000, 2)), rng.normal(0, 0.0005, 6000)]
    parts, labels = [ground], [np.zeros(6000, np.int64)]
    for label, centre in ((1, (-0.049, 0, 0.05)), (2, (0.049, 0, 0.05))):
        directions = rng.normal(size=(5000, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        points = np.asarray(centre) + 0.05 * directions
        keep = (points[:, 2] > 0.004) & (np.abs(points[:, 0]) > 0.002)
        parts.append(points[keep])
        labels.append(np.full(int(keep.sum()), label))
    return np.concatenate(parts), np.concatenate(labels)


def test_ground_is_removed_and_touching_rocks_are_split():
    xyz, truth = _two_rocks_on_ground()
    above = remove_ground(xyz, 0.01)
    assert not above[truth == 0].any() and above[truth > 0].mean() > 0.85
    labels = GeometricSegmenter().segment(xyz)
    scores = score_instances(label_iou_matrix(labels, truth)[0])
    assert scores.completeness == 1.0 and scores.precision > 0.8


def test_eval_seg3d_on_a_tiny_dataset(tmp_path):
    for index in range(2):
        xyz, truth = _two_rocks_on_ground(index)
        np.savez_compressed(tmp_path / f"scene_{index:04d}.npz", xyz=xyz.astype(np.float32), instance_id=truth)
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg3d", "--dataset", str(tmp_path),
                           "--model", "geometric", "--quiet", "--json", str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "geometric on 2 piles: completeness" in done.stdout
    summary = json.loads((tmp_path / "out.json").read_text())["summary"]
    assert summary["box_completeness"] == pytest.approx(1.0) and summary["point_iou_ap"] > 0.8
    missing = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg3d", "--dataset", str(tmp_path / "x")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "not a piles dataset" in missing.stderr
