"""Instance-segmentation metrics for 2D masks and 3D point sets (dissertation ch. 5 and 8),
one implementation for every evaluation.

The seed's metrics: instances are matched one to one at IoU >= 0.5; completeness is the
matched share of the ground truth (recall), precision ("IoU AP" in ch. 8) is the mean IoU
of the matched pairs. COCO's mask AP (IoU 0.50:0.95) and AP50 come from pycocotools.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["InstanceScores", "aabb_iou_matrix", "coco_mask_ap", "finite_mean", "iou_average_precision",
           "label_iou_matrix", "match_instances", "score_instances"]


@dataclass(frozen=True)
class InstanceScores:
    ground_truth: int
    predicted: int
    matched: int
    completeness: float          # matched / ground truth
    precision: float             # mean IoU of the matched pairs (NaN when none)
    pairs: tuple[tuple[int, int, float], ...]   # (predicted index, truth index, IoU)


def label_iou_matrix(predicted: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IoU between every predicted and every true instance of two label arrays of the same
    shape (label images, or per-point labels; 0 or negative = none). Returns (IoU matrix
    (P, G), predicted ids, true ids) from one contingency table, not P x G mask passes."""
    predicted = np.asarray(predicted).ravel()
    truth = np.asarray(truth).ravel()
    if predicted.shape != truth.shape:
        raise ValueError(f"label arrays differ in size: {predicted.size} vs {truth.size}")
    predicted_ids = np.unique(predicted[predicted > 0])
    truth_ids = np.unique(truth[truth > 0])
    p_index = np.searchsorted(predicted_ids, predicted)
    t_index = np.searchsorted(truth_ids, truth)
    p_valid = (predicted > 0)
    t_valid = (truth > 0)
    both = p_valid & t_valid
    p_count, t_count = len(predicted_ids), len(truth_ids)
    intersection = np.bincount(p_index[both] * t_count + t_index[both], minlength=p_count * t_count)
    intersection = intersection.reshape(p_count, t_count).astype(float)
    p_area = np.bincount(p_index[p_valid], minlength=p_count).astype(float)
    t_area = np.bincount(t_index[t_valid], minlength=t_count).astype(float)
    union = p_area[:, None] + t_area[None, :] - intersection
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, intersection / union, 0.0)
    return iou, predicted_ids, truth_ids


def aabb_iou_matrix(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """IoU of axis-aligned boxes, each row (min_x, min_y, min_z, max_x, max_y, max_z) (or the
    2D analogue with four columns)."""
    # an empty side (no instances) takes its row width from the other (6 when both are empty)
    width = next((np.shape(boxes)[-1] for boxes in (predicted, truth) if np.size(boxes)), 6)
    predicted = np.asarray(predicted, float).reshape(-1, width)
    truth = np.asarray(truth, float).reshape(-1, width)
    d = predicted.shape[1] // 2
    low = np.maximum(predicted[:, None, :d], truth[None, :, :d])
    high = np.minimum(predicted[:, None, d:], truth[None, :, d:])
    intersection = np.prod(np.clip(high - low, 0, None), axis=2)
    volume_p = np.prod(predicted[:, d:] - predicted[:, :d], axis=1)
    volume_t = np.prod(truth[:, d:] - truth[:, :d], axis=1)
    union = volume_p[:, None] + volume_t[None, :] - intersection
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, intersection / union, 0.0)


def match_instances(iou: np.ndarray, threshold: float = 0.5) -> list[tuple[int, int, float]]:
    """One-to-one matching, highest IoU first, pairs at IoU >= threshold."""
    iou = np.asarray(iou, float)
    if iou.size == 0:
        return []
    order = np.argsort(-iou, axis=None)
    used_p, used_t, pairs = set(), set(), []
    for flat in order:
        p, t = np.unravel_index(flat, iou.shape)
        value = iou[p, t]
        if value < threshold:
            break
        if p in used_p or t in used_t:
            continue
        used_p.add(p)
        used_t.add(t)
        pairs.append((int(p), int(t), float(value)))
    return pairs


def score_instances(iou: np.ndarray, threshold: float = 0.5) -> InstanceScores:
    """The seed's completeness and precision from a (predicted x truth) IoU matrix."""
    iou = np.asarray(iou, float)
    if iou.ndim != 2:
        raise ValueError(f"expected a (predicted, truth) IoU matrix, got shape {iou.shape}")
    pairs = match_instances(iou, threshold)
    truth_count, predicted_count = iou.shape[1], iou.shape[0]
    completeness = len(pairs) / truth_count if truth_count else float("nan")
    precision = float(np.mean([v for _, _, v in pairs])) if pairs else float("nan")
    return InstanceScores(truth_count, predicted_count, len(pairs), completeness, precision, tuple(pairs))


def coco_mask_ap(predicted_masks: list[np.ndarray], scores: list[float], truth_masks: list[np.ndarray]) -> dict[str, float]:
    """COCO mask AP (IoU 0.50:0.95) and AP50 of one image's predictions (pycocotools)."""
    import contextlib
    import io

    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    def rle(mask):
        encoded = mask_utils.encode(np.asfortranarray(np.asarray(mask, np.uint8)))
        encoded["counts"] = encoded["counts"].decode()
        return encoded

    if not truth_masks:
        return {"ap": float("nan"), "ap50": float("nan")}
    height, width = np.asarray(truth_masks[0]).shape
    truth = COCO()
    truth.dataset = {"images": [{"id": 1, "height": height, "width": width}], "categories": [{"id": 1, "name": "rock"}],
                     "annotations": [{"id": i + 1, "image_id": 1, "category_id": 1, "segmentation": rle(m),
                                      "area": float(np.asarray(m).sum()), "bbox": list(mask_utils.toBbox(rle(m))),
                                      "iscrowd": 0} for i, m in enumerate(truth_masks)]}
    with contextlib.redirect_stdout(io.StringIO()):
        truth.createIndex()
        if predicted_masks:
            detections = truth.loadRes([{"image_id": 1, "category_id": 1, "segmentation": rle(m), "score": float(s)}
                                        for m, s in zip(predicted_masks, scores)])
        else:
            return {"ap": 0.0, "ap50": 0.0}
        evaluation = COCOeval(truth, detections, "segm")
        evaluation.params.maxDets = [1, 10, max(100, len(predicted_masks))]
        evaluation.evaluate()
        evaluation.accumulate()
    # read the precision table at our own detection limit: COCOeval.summarize() asks for
    # maxDets=100 in places and reports -1 (no such limit) for photos of over 100 rocks
    precision = evaluation.eval["precision"][:, :, 0, 0, -1]          # IoU thresholds x recall

    def mean_precision(rows):
        valid = rows[rows > -1]
        return float(valid.mean()) if valid.size else 0.0

    return {"ap": mean_precision(precision), "ap50": mean_precision(precision[0])}


def iou_average_precision(iou: np.ndarray, scores: np.ndarray) -> dict[str, float]:
    """COCO's AP (IoU 0.50:0.95) and AP50 from a (predicted x truth) IoU matrix and the
    predictions' scores, for instances pycocotools cannot hold (point sets): per threshold,
    predictions by descending score take the best still unmatched truth at IoU >= t, and
    the precision envelope is read at COCO's 101 recall points."""
    iou = np.asarray(iou, float)
    if iou.ndim != 2 or iou.shape[0] != len(scores):   # (predictions x truth); (0, T) when nothing was found
        iou = iou.reshape(len(scores), -1)
    truth_count = iou.shape[1]
    if truth_count == 0:
        return {"ap": float("nan"), "ap50": float("nan")}
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    recall_points = np.linspace(0, 1, 101)
    values = []
    for threshold in np.linspace(0.5, 0.95, 10):
        taken = np.zeros(truth_count, bool)
        hits = np.zeros(len(order), bool)
        for rank, index in enumerate(order):
            candidates = np.where(taken, -1.0, iou[index])
            best = int(np.argmax(candidates)) if truth_count else 0
            if candidates[best] >= threshold:
                taken[best] = hits[rank] = True
        true_positives = np.cumsum(hits)
        recall = true_positives / truth_count
        precision = true_positives / np.arange(1, len(order) + 1)
        envelope = np.maximum.accumulate(precision[::-1])[::-1] if len(order) else precision
        at = np.searchsorted(recall, recall_points, side="left")
        values.append(np.where(at < len(envelope), envelope[np.minimum(at, len(envelope) - 1)], 0.0).mean()
                      if len(order) else 0.0)
    return {"ap": float(np.mean(values)), "ap50": float(values[0])}


def finite_mean(records, name: str) -> float:
    """Mean of attribute `name` over per-image or per-pile records, NaNs skipped (an image
    without matches has no precision); NaN when none is finite."""
    values = [getattr(r, name) for r in records if np.isfinite(getattr(r, name))]
    return float(np.mean(values)) if values else float("nan")
