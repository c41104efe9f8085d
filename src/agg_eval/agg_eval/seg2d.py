"""Evaluation of a stockpile-photo segmenter against a `agg sim images` dataset: the seed's
completeness and precision (matched at IoU >= 0.5), COCO mask AP and AP50, and the error of
the predicted size distribution (ESD of instances clear of the image border) against the
true one, per image and averaged."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from agg_core.errors import UsageError
from agg_core.instance_metrics import coco_mask_ap, finite_mean, label_iou_matrix, score_instances
from agg_core.morphology2d import enclosing_circle
from agg_segment2d.core.instances import InstanceSegmenter
from agg_segment2d.core.stockpile_photo import find_ball, touches_border

__all__ = ["ImageScores", "evaluate_images", "summarise_images"]

#: labels at or above this are scale references (ball 1000, marker blocks 1001-1003), not rocks
REFERENCE_LABELS = 1000
BALL_LABEL = 1000
#: truth fragments smaller than this are not in the dataset's COCO annotations (a sliver of a
#: rock between others): they are not ground truth here either
MIN_TRUTH_PX = 30


@dataclass
class ImageScores:
    file_name: str
    camera: str
    ground_truth: int
    predicted: int
    completeness: float
    precision: float
    ap: float
    ap50: float
    d50_error_pct: float             # predicted vs true median ESD of instances clear of the border
    ball: str = "absent"             # absent | found | missed | false (found where there is none)
    ball_diameter_error_pct: float = float("nan")   # against the true mask's enclosing circle
    truth_areas_px: list = None       # per truth rock: its area ...
    truth_best_iou: list = None       # ... and the best IoU of a predicted instance with it


def _esd_clear_of_border(labels: np.ndarray) -> np.ndarray:
    """ESD (px) of the instances clear of the border and of the truth's size floor: the truth
    holds no rock under MIN_TRUTH_PX, so a prediction that small has nothing to compare with
    and would only pull the predicted median down."""
    ids = np.unique(labels[labels > 0])
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    areas = np.bincount(labels.ravel())
    return np.array([2 * np.sqrt(areas[i] / np.pi) for i in ids if i not in border and areas[i] >= MIN_TRUTH_PX])


def _score_ball(rgb: np.ndarray, instances, true_ball: np.ndarray) -> tuple[str, float]:
    """The scale reference: is the ball found where it is (fully in view, 20 px or more),
    and how far is its diameter from the true mask's enclosing circle."""
    detection, _ = find_ball(rgb, instances)
    measurable = true_ball.sum() >= 20 and not touches_border(true_ball)
    if detection is None:
        return ("missed" if measurable else "absent"), float("nan")
    if not (detection.mask & true_ball).any():
        return "false", float("nan")
    if not measurable:
        return "absent", float("nan")
    return "found", float(100 * (detection.diameter_px / enclosing_circle(true_ball)[1] - 1))


def _visible_fractions(dataset: Path, coco: dict) -> dict[int, dict[int, float]]:
    """Per image id, per truth instance id: the share of the rock in view (`agg sim images`
    annotations' visible_fraction). A dataset made before they were is a UsageError."""
    fractions: dict[int, dict[int, float]] = {}
    for annotation in coco["annotations"]:
        if "visible_fraction" not in annotation:
            raise UsageError(f"{dataset}: its annotations have no visible_fraction (made before 2026-12-20 "
                             "afternoon): make the dataset again with `agg sim images` (the same photos)")
        fractions.setdefault(annotation["image_id"], {})[annotation["instance_id"]] = annotation["visible_fraction"]
    return fractions


def _drop_hidden_rocks(truth: np.ndarray, predicted, fractions: dict[int, float], min_visible_fraction: float):
    """The seed's labelling leaves out "highly occluded" rocks (ch. 5): truth rocks with less
    than `min_visible_fraction` of themselves in view are taken out of the truth, and a
    predicted instance that matches one of them (IoU >= 0.5) out of the predictions (as
    COCO ignores detections of its ignored regions): found or not, they count neither way."""
    hidden_ids = [i for i in np.unique(truth[truth > 0]) if fractions.get(int(i), 1.0) < min_visible_fraction]
    if not hidden_ids:
        return truth, predicted
    hidden = np.isin(truth, hidden_ids)
    iou, predicted_ids, _ = label_iou_matrix(predicted.labels, np.where(hidden, truth, 0))
    matches_hidden = np.zeros(predicted.count, bool)
    if iou.size:
        matches_hidden[predicted_ids[iou.max(axis=1) >= 0.5] - 1] = True
    return np.where(hidden, 0, truth), predicted.select(~matches_hidden)


def evaluate_images(dataset: Path, segmenter: InstanceSegmenter, *, limit: int | None = None,
                    min_visible_fraction: float = 0.0, progress=lambda n: None) -> list[ImageScores]:
    """Every photo of the dataset (the first `limit`) segmented and scored. Truth: the rocks of
    at least MIN_TRUTH_PX pixels; with `min_visible_fraction` > 0 only those with at least that
    share of themselves in view (`_drop_hidden_rocks`, the seed's labelling)."""
    dataset = Path(dataset)
    coco = json.loads((dataset / "annotations.json").read_text())
    fractions = _visible_fractions(dataset, coco) if min_visible_fraction > 0 else {}
    results = []
    for image in coco["images"][:limit]:
        rgb = cv2.cvtColor(cv2.imread(str(dataset / image["file_name"])), cv2.COLOR_BGR2RGB)
        truth = cv2.imread(str(dataset / image["file_name"].replace("images/", "instances/")), cv2.IMREAD_UNCHANGED)
        true_ball = truth == BALL_LABEL
        truth = np.where((truth > 0) & (truth < REFERENCE_LABELS), truth, 0).astype(np.int64)
        truth = np.where(np.bincount(truth.ravel())[truth] >= MIN_TRUTH_PX, truth, 0)
        instances = segmenter.segment(rgb)
        predicted = instances.rocks()                      # the ball is no rock
        if min_visible_fraction > 0:
            truth, predicted = _drop_hidden_rocks(truth, predicted, fractions.get(image["id"], {}),
                                                  min_visible_fraction)
        ball, ball_error = _score_ball(rgb, instances, true_ball)
        iou, _, truth_ids = label_iou_matrix(predicted.labels, truth)
        scores = score_instances(iou)
        areas = np.bincount(truth.ravel())
        best = iou.max(axis=0) if iou.shape[0] else np.zeros(len(truth_ids))
        ap = coco_mask_ap(predicted.masks(), list(predicted.scores), [truth == i for i in truth_ids])
        true_esd, predicted_esd = _esd_clear_of_border(truth), _esd_clear_of_border(predicted.labels)
        d50 = (100 * (np.median(predicted_esd) / np.median(true_esd) - 1)
               if len(true_esd) and len(predicted_esd) else float("nan"))
        results.append(ImageScores(image["file_name"], image.get("camera", ""), scores.ground_truth, scores.predicted,
                                   scores.completeness, scores.precision, ap["ap"], ap["ap50"], float(d50), ball,
                                   ball_error, [int(areas[t]) for t in truth_ids], [float(b) for b in best]))
        progress(1)
    return results


#: truth rock sizes (px) for the breakdown: where the metrics are lost
SIZE_BINS_PX = (30, 100, 300, 1000, 3000)


def summarise_by_size(results: list[ImageScores]) -> list[dict]:
    """Per truth-size bin: rocks, the share matched at IoU >= 0.5 and their mean IoU. (The
    best IoU is taken here, not the one-to-one match, so this reads as an upper bound.)"""
    areas = np.concatenate([np.asarray(r.truth_areas_px or [], float) for r in results] or [np.zeros(0)])
    best = np.concatenate([np.asarray(r.truth_best_iou or [], float) for r in results] or [np.zeros(0)])
    rows = []
    for low, high in zip(SIZE_BINS_PX, (*SIZE_BINS_PX[1:], np.inf)):
        chosen = best[(areas >= low) & (areas < high)]
        matched = chosen[chosen >= 0.5]
        rows.append({"min_px": low, "max_px": float(high), "rocks": int(len(chosen)),
                     "matched": float(len(matched) / len(chosen)) if len(chosen) else float("nan"),
                     "matched_iou": float(matched.mean()) if len(matched) else float("nan")})
    return rows


def summarise_images(results: list[ImageScores]) -> dict[str, float]:
    def mean(name):
        return finite_mean(results, name)

    return {"images": len(results), "completeness": mean("completeness"), "precision": mean("precision"),
            "ap": mean("ap"), "ap50": mean("ap50"),
            "d50_abs_error_pct": float(np.mean([abs(r.d50_error_pct) for r in results if np.isfinite(r.d50_error_pct)]))
            if results else float("nan"),
            "ball_found": sum(r.ball == "found" for r in results),
            "ball_measurable": sum(r.ball in ("found", "missed") for r in results),
            "ball_false": sum(r.ball == "false" for r in results),
            "ball_abs_diameter_error_pct": float(np.mean(errors)) if (errors := [abs(r.ball_diameter_error_pct)
                                                                                 for r in results if r.ball == "found"])
            else float("nan")}
