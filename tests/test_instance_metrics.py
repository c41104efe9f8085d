"""Instance-segmentation metrics (agg_core.instance_metrics)."""

from __future__ import annotations

import numpy as np
import pytest
from agg_core.instance_metrics import (
    aabb_iou_matrix,
    coco_mask_ap,
    iou_average_precision,
    label_iou_matrix,
    match_instances,
    score_instances,
)


def _labels():
    truth = np.zeros((40, 60), np.int32)
    truth[5:15, 5:15] = 1        # 100 px
    truth[5:15, 30:50] = 2       # 200 px
    truth[25:35, 5:25] = 3       # 200 px
    predicted = np.zeros_like(truth)
    predicted[5:15, 5:14] = 7    # 90 of rock 1: IoU 0.9
    predicted[5:15, 30:40] = 8   # half of rock 2: IoU 0.5
    predicted[30:40, 40:60] = 9  # nothing
    return predicted, truth


def test_label_iou_matrix_and_the_seeds_scores():
    predicted, truth = _labels()
    iou, predicted_ids, truth_ids = label_iou_matrix(predicted, truth)
    assert predicted_ids.tolist() == [7, 8, 9] and truth_ids.tolist() == [1, 2, 3]
    np.testing.assert_allclose(iou, [[0.9, 0, 0], [0, 0.5, 0], [0, 0, 0]])
    scores = score_instances(iou)
    assert scores.matched == 2 and scores.completeness == pytest.approx(2 / 3)
    assert scores.precision == pytest.approx(0.7)


def test_matching_is_one_to_one_highest_first():
    iou = np.array([[0.8, 0.6], [0.7, 0.55]])
    assert match_instances(iou) == [(0, 0, 0.8), (1, 1, 0.55)]
    assert match_instances(np.zeros((0, 3))) == []
    empty = score_instances(np.zeros((0, 3)))
    assert empty.completeness == 0 and np.isnan(empty.precision)


def test_axis_aligned_box_iou():
    boxes = np.array([[0, 0, 0, 1, 1, 1], [0.5, 0, 0, 1.5, 1, 1]])
    np.testing.assert_allclose(aabb_iou_matrix(boxes[:1], boxes), [[1.0, 1 / 3]])
    # a segmenter that finds nothing: an empty matrix, not an error
    assert aabb_iou_matrix(np.zeros((0,)), boxes).shape == (0, 2)
    assert aabb_iou_matrix(boxes, []).shape == (2, 0) and aabb_iou_matrix([], []).shape == (0, 0)
    assert iou_average_precision(np.zeros((0, 2)), np.zeros(0)) == {"ap": 0.0, "ap50": 0.0}


def test_coco_mask_ap_perfect_and_half():
    _, truth = _labels()
    masks = [truth == i for i in (1, 2, 3)]
    assert coco_mask_ap(masks, [0.9, 0.8, 0.7], masks) == {"ap": pytest.approx(1.0), "ap50": pytest.approx(1.0)}
    half = coco_mask_ap(masks[:1], [0.9], masks)
    assert half["ap50"] == pytest.approx(1 / 3, abs=0.02)
    assert coco_mask_ap([], [], masks) == {"ap": 0.0, "ap50": 0.0}
