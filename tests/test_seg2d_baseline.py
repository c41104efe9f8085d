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
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tmp_path),
                           "--model", "watershed", "--quiet", "--json", str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "watershed on 2 images: completeness" in done.stdout
    summary = json.loads((tmp_path / "out.json").read_text())["summary"]
    assert summary["completeness"] == pytest.approx(1.0) and summary["precision"] > 0.8 and summary["ap50"] > 0.9
    missing = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tmp_path / "x")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "not an images dataset" in missing.stderr
    unet_only = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tmp_path),
                                "--model", "watershed", "--flip-average"], capture_output=True, text=True, timeout=120)
    assert unet_only.returncode == 2 and "flip_average applies to the unet model only" in unet_only.stderr
    score_floor = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tmp_path),
                                  "--model", "watershed", "--min-score", "0.5"], capture_output=True, text=True, timeout=120)
    assert score_floor.returncode == 2 and "min_score applies to the unet model only" in score_floor.stderr
    widen_alone = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "train", "seg2d", "--dataset", str(tmp_path),
                                  "--out", str(tmp_path / "w.pt"), "--widen", "24", "48", "96", "144", "192"],
                                 capture_output=True, text=True, timeout=120)
    assert widen_alone.returncode == 2 and "--widen: a unet going on from saved weights" in widen_alone.stderr


def test_the_size_error_compares_instances_above_the_truths_size_floor_and_clear_of_the_border():
    """The truth holds no rock under MIN_TRUTH_PX, so predicted specks that small are not
    in the predicted median either (nor is anything cut by the border)."""
    from agg_eval.seg2d import MIN_TRUTH_PX, _esd_clear_of_border

    labels = np.zeros((100, 100), np.int32)
    cv2.circle(labels, (30, 30), 10, 1, -1)                 # a rock
    labels[60:64, 60:64] = 2                                 # a 16 px speck
    cv2.circle(labels, (0, 80), 12, 3, -1)                   # cut by the border
    assert (labels == 2).sum() < MIN_TRUTH_PX
    esd = _esd_clear_of_border(labels)
    assert len(esd) == 1 and esd[0] == pytest.approx(2 * np.sqrt((labels == 1).sum() / np.pi))


def test_min_visible_fraction_leaves_highly_occluded_rocks_out_of_the_truth_and_their_matches_out_of_the_predictions(
        tmp_path):
    """The seed's labellers skip highly occluded rocks: with --min-visible-fraction such a truth
    rock is no longer missed when undetected, nor a false positive when found."""
    from agg_core.errors import UsageError
    from agg_eval.seg2d import evaluate_images, summarise_images
    from agg_segment2d.core.instances import Instances

    write_disc_dataset(tmp_path)
    coco = json.loads((tmp_path / "annotations.json").read_text())
    photos = [cv2.cvtColor(cv2.imread(str(tmp_path / "images" / f"s{i}.png")), cv2.COLOR_BGR2RGB) for i in range(2)]
    truths = [cv2.imread(str(tmp_path / "instances" / f"s{i}.png"), cv2.IMREAD_UNCHANGED) for i in range(2)]

    class FindsDiscsOneAndThree:
        """Predicts truth discs 1 and 3 of each photo exactly; disc 2 is missed."""

        def segment(self, rgb):
            truth = next(t for photo, t in zip(photos, truths) if (photo == rgb).all())
            labels = np.select([truth == 1, truth == 3], [1, 2], 0).astype(np.int32)
            return Instances(labels, np.array([0.9, 0.8]))

    # disc 2 mostly hidden, disc 3 a third in view
    fractions = {1: 1.0, 2: 0.2, 3: 0.34}
    coco["annotations"] = [{"id": 3 * image + i, "image_id": image + 1, "instance_id": i, "category_id": 1,
                            "visible_fraction": fractions[i]} for image in range(2) for i in (1, 2, 3)]
    (tmp_path / "annotations.json").write_text(json.dumps(coco))
    segmenter = FindsDiscsOneAndThree()
    everyone = summarise_images(evaluate_images(tmp_path, segmenter))
    assert everyone["completeness"] == pytest.approx(2 / 3)
    visible = evaluate_images(tmp_path, segmenter, min_visible_fraction=1 / 3)
    assert summarise_images(visible)["completeness"] == pytest.approx(1.0)
    assert visible[0].ground_truth == 2 and visible[0].predicted == 2
    # now disc 3 is the hidden one, and it is found: its prediction is ignored, not a false positive
    stricter = evaluate_images(tmp_path, segmenter, min_visible_fraction=0.5)
    assert stricter[0].ground_truth == 1 and stricter[0].predicted == 1
    assert summarise_images(stricter)["completeness"] == pytest.approx(1.0)
    assert stricter[0].ap == pytest.approx(1.0)
    # a dataset without the fractions: a clear error, not a silent truth of every rock
    for annotation in coco["annotations"]:
        del annotation["visible_fraction"]
    (tmp_path / "annotations.json").write_text(json.dumps(coco))
    with pytest.raises(UsageError, match="no visible_fraction"):
        evaluate_images(tmp_path, segmenter, min_visible_fraction=0.25)
