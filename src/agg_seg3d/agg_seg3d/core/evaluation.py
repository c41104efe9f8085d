"""Evaluation of a stockpile-cloud segmenter on a `agg sim piles` dataset, with the seed's
metrics (ch. 8): instances matched at IoU >= 0.5 of their axis-aligned boxes; completeness
(matched over ground truth) and IoU AP (mean IoU of the matched); and the same with
point-mask IoU, per pile and averaged."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from agg_core.instance_metrics import aabb_iou_matrix, finite_mean, label_iou_matrix, score_instances

__all__ = ["PileScores", "evaluate_piles", "instance_boxes", "summarise_piles"]


@dataclass
class PileScores:
    scene: str
    points: int
    ground_truth: int
    predicted: int
    box_completeness: float
    box_iou_ap: float
    point_completeness: float
    point_iou_ap: float
    seconds: float


def instance_boxes(xyz: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ids, boxes (N, 6) min/max) of the labelled instances."""
    ids = np.unique(labels[labels > 0])
    boxes = np.array([np.r_[xyz[labels == i].min(axis=0), xyz[labels == i].max(axis=0)] for i in ids]).reshape(-1, 6)
    return ids, boxes


def evaluate_piles(dataset: Path, segmenter, *, limit: int | None = None, progress=lambda n: None) -> list[PileScores]:
    results = []
    for path in sorted(Path(dataset).glob("scene_*.npz"))[:limit]:
        with np.load(path) as scan:
            xyz, truth = scan["xyz"].astype(float), scan["instance_id"].astype(np.int64)
        start = time.perf_counter()
        predicted = segmenter.segment(xyz)
        seconds = time.perf_counter() - start
        _, predicted_boxes = instance_boxes(xyz, predicted)
        _, truth_boxes = instance_boxes(xyz, truth)
        boxes = score_instances(aabb_iou_matrix(predicted_boxes, truth_boxes))
        points = score_instances(label_iou_matrix(predicted, truth)[0])
        results.append(PileScores(path.stem, len(xyz), boxes.ground_truth, boxes.predicted, boxes.completeness,
                                  boxes.precision, points.completeness, points.precision, seconds))
        progress(1)
    return results


def summarise_piles(results: list[PileScores]) -> dict[str, float]:
    return {k: finite_mean(results, k) for k in ("box_completeness", "box_iou_ap", "point_completeness", "point_iou_ap",
                                                 "seconds")}
