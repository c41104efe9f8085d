"""The watershed baseline behind the instance-segmenter interface, and `agg eval seg2d`."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from agg_segment2d.core.watershed import WatershedSegmenter


def _discs(size=(240, 320), seed=0):
    rng = np.random.default_rng(seed)
    image = np.full((*size, 3), 40, np.uint8)
    truth = np.zeros(size, np.uint16)
    for label, (x, y, r) in enumerate(((70, 80, 40), (180, 90, 45), (120, 180, 35)), start=1):
        colour = tuple(int(v) for v in rng.integers(140, 230, size=3))
        cv2.circle(image, (x, y), r, colour, -1)
        cv2.circle(truth, (x, y), r, label, -1)
    image = np.clip(image + rng.normal(0, 3, image.shape), 0, 255).astype(np.uint8)
    return image, truth


def write_disc_dataset(root, *, ball: bool = False):
    """A two-image dataset in `agg sim images` layout: disc rocks (and a square "ball")."""
    (root / "images").mkdir()
    (root / "instances").mkdir()
    images = []
    for index in range(2):
        image, truth = _discs(seed=index)
        if ball:
            truth[5:20, 5:20] = 1000
        cv2.imwrite(str(root / "images" / f"s{index}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(root / "instances" / f"s{index}.png"), truth)
        images.append({"id": index + 1, "file_name": f"images/s{index}.png", "width": 320, "height": 240, "camera": "c"})
    (root / "annotations.json").write_text(json.dumps({"images": images, "annotations": [], "categories": []}))
    return root


def test_watershed_finds_separated_rocks():
    image, truth = _discs()
    instances = WatershedSegmenter().segment(image)
    assert instances.labels.shape == truth.shape and instances.count == len(instances.scores) >= 3
    for label in (1, 2, 3):
        overlaps = [np.logical_and(m, truth == label).sum() / np.logical_or(m, truth == label).sum() for m in instances.masks()]
        assert max(overlaps) > 0.8


def test_eval_seg2d_prints_the_seed_metrics_and_ap(tmp_path):
    write_disc_dataset(tmp_path)
    done = subprocess.run([sys.executable, "-m", "agg_core.cli.main", "eval", "seg2d", "--dataset", str(tmp_path),
                           "--model", "watershed", "--quiet", "--json", str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "watershed on 2 images: completeness" in done.stdout
    summary = json.loads((tmp_path / "out.json").read_text())["summary"]
    assert summary["completeness"] == pytest.approx(1.0) and summary["precision"] > 0.8 and summary["ap50"] > 0.9
    missing = subprocess.run([sys.executable, "-m", "agg_core.cli.main", "eval", "seg2d", "--dataset", str(tmp_path / "x")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "not an images dataset" in missing.stderr
    unet_only = subprocess.run([sys.executable, "-m", "agg_core.cli.main", "eval", "seg2d", "--dataset", str(tmp_path),
                                "--model", "watershed", "--flip-average"], capture_output=True, text=True, timeout=120)
    assert unet_only.returncode == 2 and "--model unet only" in unet_only.stderr
    widen_alone = subprocess.run([sys.executable, "-m", "agg_core.cli.main", "train", "seg2d", "--dataset", str(tmp_path),
                                  "--out", str(tmp_path / "w.pt"), "--widen", "24", "48", "96", "144", "192"],
                                 capture_output=True, text=True, timeout=120)
    assert widen_alone.returncode == 2 and "--widen: a unet going on from saved weights" in widen_alone.stderr


def test_the_size_error_compares_instances_above_the_truths_size_floor_and_clear_of_the_border():
    """The truth holds no rock under MIN_TRUTH_PX, so predicted specks that small are not
    in the predicted median either (nor is anything cut by the border)."""
    from agg_segment2d.core.evaluation import MIN_TRUTH_PX, _esd_clear_of_border

    labels = np.zeros((100, 100), np.int32)
    cv2.circle(labels, (30, 30), 10, 1, -1)                 # a rock
    labels[60:64, 60:64] = 2                                 # a 16 px speck
    cv2.circle(labels, (0, 80), 12, 3, -1)                   # cut by the border
    assert (labels == 2).sum() < MIN_TRUTH_PX
    esd = _esd_clear_of_border(labels)
    assert len(esd) == 1 and esd[0] == pytest.approx(2 * np.sqrt((labels == 1).sum() / np.pi))
