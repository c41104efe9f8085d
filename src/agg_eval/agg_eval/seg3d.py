"""Evaluation of a stockpile-cloud segmenter on `agg sim piles` datasets, with the seed's
metrics (ch. 8): instances matched at IoU >= 0.5 of their axis-aligned boxes; completeness
(matched over ground truth) and IoU AP (mean IoU of the matched); the same with point-mask
IoU, plus COCO-style AP and AP50 on point masks (ranked by the segmenter's scores); per
pile, per pile type (RR3, RR4, RR3+RR4) and averaged."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from agg_core.instance_metrics import aabb_iou_matrix, finite_mean, iou_average_precision, label_iou_matrix, score_instances

__all__ = ["PileScores", "dataset_folders", "evaluate_piles", "instance_boxes", "pile_kind", "summarise_by_kind",
           "summarise_piles"]

METRICS = ("box_completeness", "box_iou_ap", "point_completeness", "point_iou_ap", "point_ap", "point_ap50", "seconds")


@dataclass
class PileScores:
    scene: str
    kind: str                 # pile type (the dataset's mix)
    points: int
    ground_truth: int
    predicted: int
    box_completeness: float
    box_iou_ap: float
    point_completeness: float
    point_iou_ap: float
    point_ap: float
    point_ap50: float
    seconds: float


def instance_boxes(xyz: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ids, boxes (N, 6) min/max) of the labelled instances."""
    ids = np.unique(labels[labels > 0])
    boxes = np.array([np.r_[xyz[labels == i].min(axis=0), xyz[labels == i].max(axis=0)] for i in ids]).reshape(-1, 6)
    return ids, boxes


def dataset_folders(dataset: Path) -> list[Path]:
    """A piles dataset, or a folder of them (one per pile type)."""
    dataset = Path(dataset)
    if list(dataset.glob("scene_*.npz")):
        return [dataset]
    return sorted(p for p in dataset.iterdir() if p.is_dir() and list(p.glob("scene_*.npz"))) if dataset.is_dir() else []


def pile_kind(folder: Path) -> str:
    try:
        return str(json.loads((folder / "dataset.json").read_text()).get("mix", folder.name))
    except (OSError, ValueError):
        return folder.name


def _segment(segmenter, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(segmenter, "instances"):
        return segmenter.instances(xyz)
    labels = segmenter.segment(xyz)
    return labels, np.ones(int(labels.max(initial=0)))


def evaluate_piles(dataset: Path, segmenter, *, limit: int | None = None, progress=lambda n: None) -> list[PileScores]:
    results = []
    for folder in dataset_folders(dataset):
        kind = pile_kind(folder)
        for path in sorted(folder.glob("scene_*.npz"))[:limit]:
            with np.load(path) as scan:
                xyz, truth = scan["xyz"].astype(float), scan["instance_id"].astype(np.int64)
            start = time.perf_counter()
            predicted, scores = _segment(segmenter, xyz)
            seconds = time.perf_counter() - start
            predicted_ids, predicted_boxes = instance_boxes(xyz, predicted)
            _, truth_boxes = instance_boxes(xyz, truth)
            boxes = score_instances(aabb_iou_matrix(predicted_boxes, truth_boxes))
            point_iou = label_iou_matrix(predicted, truth)[0]
            points = score_instances(point_iou)
            ranked = iou_average_precision(point_iou, np.asarray(scores, float)[predicted_ids - 1])
            name = path.stem if len(dataset_folders(dataset)) == 1 else f"{folder.name}/{path.stem}"
            results.append(PileScores(name, kind, len(xyz), boxes.ground_truth, boxes.predicted, boxes.completeness,
                                      boxes.precision, points.completeness, points.precision, ranked["ap"],
                                      ranked["ap50"], seconds))
            progress(1)
    return results


def summarise_piles(results: list[PileScores]) -> dict[str, float]:
    return {k: finite_mean(results, k) for k in METRICS}


def summarise_by_kind(results: list[PileScores]) -> dict[str, dict[str, float]]:
    kinds = sorted({r.kind for r in results})
    return {kind: summarise_piles([r for r in results if r.kind == kind]) for kind in kinds}
