"""Evaluation of a stockpile-photo segmenter against labelled photos (an `agg sim images` dataset,
or a COCO file of real photos: agg_core.labelled_photos): the seed's
completeness and precision (matched at IoU >= 0.5), COCO mask AP and AP50, and the error of
the predicted size distribution (ESD of instances clear of the image border) against the
true one, per image and averaged."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from agg_core.errors import UsageError
from agg_core.instance_metrics import coco_mask_ap, finite_mean, label_iou_matrix, score_instances
from agg_core.labelled_photos import as_photo_dataset
from agg_core.morphology2d import enclosing_circle
from agg_segment2d.core.instances import InstanceSegmenter
from agg_segment2d.core.stockpile_photo import find_ball, touches_border

__all__ = ["ImageScores", "evaluate_images", "summarise_images"]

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


def evaluate_images(dataset, segmenter: InstanceSegmenter, *, limit: int | None = None,
                    min_visible_fraction: float = 0.0, overlays: Path | None = None,
                    progress=lambda n: None) -> list[ImageScores]:
    """Every photo of the dataset (an `agg sim images` folder or any agg_core PhotoDataset,
    a COCO file of real photos among them; the first `limit`) segmented and scored. Truth: the
    rocks of at least MIN_TRUTH_PX pixels; with `min_visible_fraction` > 0 only those with at
    least that share of themselves in view (`_drop_hidden_rocks`, the seed's labelling: a
    dataset must know the shares). `overlays`: a folder for one PNG per photo to look at."""
    photos = as_photo_dataset(dataset)
    if min_visible_fraction > 0 and not photos.has_visible_fraction:
        raise UsageError(f"{photos.name}: its annotations have no visible_fraction (the share of each rock in "
                         "view, written by `agg sim images` since 2026-12-20 afternoon): evaluate it without "
                         "--min-visible-fraction, or make the dataset again with `agg sim images` (the same photos)")
    if overlays is not None:
        Path(overlays).mkdir(parents=True, exist_ok=True)
    results = []
    for index in range(len(photos) if limit is None else min(limit, len(photos))):
        photo = photos.load(index)
        rgb, truth = photo.rgb, photo.labels
        truth = np.where(np.bincount(truth.ravel())[truth] >= MIN_TRUTH_PX, truth, 0)
        instances = segmenter.segment(rgb)
        predicted = instances.rocks()                      # the ball is no rock
        if min_visible_fraction > 0:
            truth, predicted = _drop_hidden_rocks(truth, predicted, photo.visible_fraction, min_visible_fraction)
        ball, ball_error = _score_ball(rgb, instances, photo.ball)
        iou, predicted_ids, truth_ids = label_iou_matrix(predicted.labels, truth)
        scores = score_instances(iou)
        areas = np.bincount(truth.ravel())
        best = iou.max(axis=0) if iou.shape[0] else np.zeros(len(truth_ids))
        ap = coco_mask_ap(predicted.masks(), list(predicted.scores), [truth == i for i in truth_ids])
        true_esd, predicted_esd = _esd_clear_of_border(truth), _esd_clear_of_border(predicted.labels)
        d50 = (100 * (np.median(predicted_esd) / np.median(true_esd) - 1)
               if len(true_esd) and len(predicted_esd) else float("nan"))
        result = ImageScores(photo.file_name, photo.camera, scores.ground_truth, scores.predicted,
                             scores.completeness, scores.precision, ap["ap"], ap["ap50"], float(d50), ball,
                             ball_error, [int(areas[t]) for t in truth_ids], [float(b) for b in best])
        if overlays is not None:
            _write_overlay(Path(overlays), rgb, truth, predicted.labels, (predicted_ids, truth_ids, scores.pairs), result)
        results.append(result)
        progress(1)
    return results


def _write_overlay(folder: Path, rgb: np.ndarray, truth: np.ndarray, predicted: np.ndarray, matching,
                   result: ImageScores) -> None:
    """The photo with the truth rocks outlined (green where found, yellow where missed) and the
    predictions (blue where matched, red where they match no rock), its figures on top."""
    from agg_segment2d.core.overlay import draw_outlines, label_text

    predicted_ids, truth_ids, pairs = matching
    found = {int(truth_ids[t]) for _, t, _ in pairs}
    matched = {int(predicted_ids[p]) for p, _, _ in pairs}
    scale = max(1, int(np.ceil(512 / max(rgb.shape[:2]))))         # small photos enlarged to look at
    big = lambda image: cv2.resize(image.astype(np.uint16), None, fx=scale, fy=scale,   # noqa: E731
                                   interpolation=cv2.INTER_NEAREST) if scale > 1 else image
    canvas = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR) if scale > 1 else rgb
    truth_big, predicted_big = big(truth), big(predicted)
    outlines = [(truth_big == i, (40, 220, 40) if int(i) in found else (255, 220, 0)) for i in truth_ids]
    outlines += [(predicted_big == i, (60, 120, 255) if int(i) in matched else (255, 40, 40)) for i in predicted_ids]
    canvas = draw_outlines(canvas, outlines, thickness=1 if scale == 1 else 2)
    label_text(canvas, [f"{result.file_name}: {result.ground_truth} rocks, {result.predicted} predicted",
                        f"completeness {100 * result.completeness:.1f}%, precision {100 * result.precision:.1f}%, "
                        f"AP {100 * result.ap:.1f}"], scale=0.45)
    name = Path(result.file_name).with_suffix(".png").name
    cv2.imwrite(str(folder / name), cv2.cvtColor(canvas, cv2.COLOR_RGB2BGR))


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
