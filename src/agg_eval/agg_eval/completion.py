"""Completion quality on a shape-pair dataset (seed ch. 9): per pair the L1 Chamfer distance
between the completed and the complete cloud (mm, in the rock's metric frame) and the
percentage errors of the completed rock's 3D morphology (agg_core, convex hull surface):
against the complete cloud measured the same way (the seed's comparison of completed and
ground-truth shapes: the completion's own error), and against the library mesh (what a
user gets: completion plus the measurement's bias; the hull overestimates concave rocks);
per split the means and the MAPE of each index."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from agg_complete.core.completion import STRAY_STD_RATIO, measured_points
from agg_core.errors import AggError
from agg_core.morphology3d import (
    COMPARED_INDICES,
    Morphology3D,
    minimum_volume_box,
    morphology_of_points,
    percentage_errors,
)
from scipy.spatial import cKDTree

__all__ = ["PairResult", "chamfer_l1_m", "evaluate_pairs", "summarise_pairs", "truth_morphologies"]


@dataclass
class PairResult:
    pair: str
    shape: str
    visibility: int
    chamfer_mm: float
    errors_pct: dict[str, float] = field(default_factory=dict)         # against the complete cloud
    mesh_errors_pct: dict[str, float] = field(default_factory=dict)    # against the library mesh
    # the completed rock's 3D FER taken along the complete cloud's own minimum-box axes,
    # against the complete cloud's FER: the shape's part of the FER error, without the part
    # where the completed rock's own minimum box turns to another orientation
    fer_in_truth_box_error_pct: float = float("nan")


def chamfer_l1_m(a: np.ndarray, b: np.ndarray) -> float:
    """L1 Chamfer distance of two clouds (m): mean nearest distances both ways, halved."""
    return float((cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean()) / 2)


def truth_morphologies(dataset: Path) -> dict[str, Morphology3D]:
    """The library meshes' morphology, stored with the pairs by `agg sim pairs`
    (shapes_truth.json): read back, never regenerated."""
    path = Path(dataset) / "shapes_truth.json"
    if not path.is_file():
        raise AggError(f"{dataset}: no shapes_truth.json (a pairs dataset made before stored truth, or not one "
                       "written by `agg sim pairs`: regenerate it)")
    document = json.loads(path.read_text())
    if document.get("format_version") != 1:
        raise AggError(f"{path}: format version {document.get('format_version')!r}, this version reads 1")
    return {shape: Morphology3D(**record["morphology"]) for shape, record in document["shapes"].items()}


def evaluate_pairs(files: list[Path], completer, truths: dict[str, Morphology3D], *, views: int = 1,
                   hull_with_observed: bool = True, std_ratio: float = STRAY_STD_RATIO,
                   progress=None) -> list[PairResult]:
    """Each pair's partial completed (`views` turns) and measured as the stockpile analysis
    measures (`hull_with_observed`: the partial's points in the hull, measure_completed)."""
    results = []
    for start in range(0, len(files), completer.batch_size):
        chunk = files[start:start + completer.batch_size]
        partials, completes = [], []
        for path in chunk:
            with np.load(path) as pair:
                partials.append(pair["partial"].astype(np.float64))
                completes.append(pair["complete"].astype(np.float64))
        for path, partial, completed, complete in zip(chunk, partials, completer.complete(partials, views), completes):
            shape, _, visibility = path.stem.rsplit("_", 2)
            points = measured_points(completed, partial if hull_with_observed else None, std_ratio=std_ratio)
            estimate, truth = morphology_of_points(points), morphology_of_points(complete)
            results.append(PairResult(path.stem, shape, int(visibility[1:]), 1000 * chamfer_l1_m(completed, complete),
                                      percentage_errors(estimate, truth), percentage_errors(estimate, truths[shape]),
                                      fer_in_truth_box_error_pct(points, complete, truth.flat_elongated_ratio)))
        if progress:
            progress(len(chunk))
    return results


def fer_in_truth_box_error_pct(points: np.ndarray, complete: np.ndarray, true_fer: float) -> float:
    """The FER of `points` measured along the complete cloud's minimum-volume box axes (its
    extents there, longest over shortest) against the true FER, in percent."""
    extents = np.ptp(np.asarray(points) @ minimum_volume_box(complete).axes.T, axis=0)
    return float(100 * (extents.max() / extents.min() / true_fer - 1))


def summarise_pairs(results: list[PairResult]) -> dict:
    if not results:
        return {"pairs": 0}
    summary = {"pairs": len(results), "shapes": len({r.shape for r in results}),
               "chamfer_mm": float(np.mean([r.chamfer_mm for r in results]))}
    for name in COMPARED_INDICES:
        for prefix, attribute in (("", "errors_pct"), ("mesh_", "mesh_errors_pct")):
            errors = np.array([getattr(r, attribute)[name] for r in results])
            summary[f"{prefix}{name}_mape_pct"] = float(np.mean(np.abs(errors)))
            summary[f"{prefix}{name}_mpe_pct"] = float(np.mean(errors))
    in_box = np.array([r.fer_in_truth_box_error_pct for r in results])
    summary["fer_in_truth_box_mape_pct"] = float(np.nanmean(np.abs(in_box))) if np.isfinite(in_box).any() else float("nan")
    summary["fer_in_truth_box_mpe_pct"] = float(np.nanmean(in_box)) if np.isfinite(in_box).any() else float("nan")
    summary["fer_by_sensors"] = {
        str(count): {"pairs": int(len(errors)), "mape_pct": float(np.mean(np.abs(errors))),
                     "mpe_pct": float(np.mean(errors))}
        for count in sorted({r.visibility for r in results})
        for errors in [np.array([r.errors_pct["flat_elongated_ratio"] for r in results if r.visibility == count])]}
    return summary
