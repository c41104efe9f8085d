"""Evaluation of the three-view rig on a conveyor dataset (`agg sim conveyor`): per-rock
volume and mass errors for single runs and for the average of the re-orientations, beside
the hand-measurement cuboid, and segmentation IoU against the true masks per light.

The seed's systematic correction c1 is an empirical factor ("selected empirically based on
preliminary laboratory data"); `fit_systematic_correction` does that step on a calibration
dataset of rocks with known volume, which must not be the test set.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from agg_recon3d.core.three_view import ThreeViewConfig, ThreeViewError
from agg_recon3d.core.three_view_rig import ThreeViewRig

__all__ = ["RockRun", "ConveyorEvaluation", "evaluate_dataset", "fit_systematic_correction", "summarise"]


@dataclass
class RockRun:
    particle_id: str
    orientation: int
    light: str
    true_volume_m3: float
    true_mass_kg: float
    raw_volume_m3: float | None            # None: diagnosed, no volume
    resolution_factor: float
    cuboid_volume_m3: float | None
    error: str = ""


@dataclass
class ConveyorEvaluation:
    runs: list[RockRun] = field(default_factory=list)
    iou: list[tuple[str, str, str, float]] = field(default_factory=list)   # (light, object, view, IoU)
    seconds_per_triplet: list[float] = field(default_factory=list)
    density_kg_m3: float = 2650.0


def _read_rgb(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise FileNotFoundError(f"cannot read image {path}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def evaluate_dataset(dataset: Path, config: ThreeViewConfig = ThreeViewConfig(), *, limit: int | None = None,
                     progress=lambda n: None) -> ConveyorEvaluation:
    dataset = Path(dataset)
    sessions = json.loads((dataset / "conveyor.json").read_text())[:limit]
    evaluation = ConveyorEvaluation(density_kg_m3=config.specific_gravity * 1000.0)
    for session in sessions:
        rig = ThreeViewRig(config=config)
        for triplet in session["triplets"]:
            images = {v["camera"]: _read_rgb(dataset / v["image"]) for v in triplet["views"]}
            truths = {v["camera"]: cv2.imread(str(dataset / v["mask"]), cv2.IMREAD_UNCHANGED) for v in triplet["views"]}
            start = time.perf_counter()
            try:
                outcome = rig.analyse(images)
                error = ""
            except ThreeViewError as failure:
                outcome, error = None, str(failure)
            evaluation.seconds_per_triplet.append(time.perf_counter() - start)
            if triplet["kind"] == "calibration":
                if outcome is None or outcome.kind != "calibration":
                    raise ThreeViewError("", f"{session['particle_id']}: calibration triplet not recognised ({error})")
                for view, truth in truths.items():
                    evaluation.iou.append((triplet["light"], "ball", view, _iou(outcome.ball_masks[view], truth == 1000)))
                continue
            run = RockRun(session["particle_id"], triplet["orientation"], triplet["light"], session["volume_m3"],
                          session["mass_kg"], None, 1.0, None, error)
            if outcome is not None and outcome.result is not None:
                result = outcome.result
                run.raw_volume_m3 = result.raw_volume_m3
                run.resolution_factor = float(np.prod([c.factor for c in result.corrections if c.name == "resolution"]))
                run.cuboid_volume_m3 = result.cuboid_volume_m3
                for view, truth in truths.items():
                    evaluation.iou.append((triplet["light"], "rock", view, _iou(outcome.rock_masks[view], truth == 1)))
            else:
                for view in truths:
                    evaluation.iou.append((triplet["light"], "rock", view, 0.0))
            evaluation.runs.append(run)
        progress(1)
    return evaluation


def _volume(run: RockRun, systematic: float) -> float | None:
    return None if run.raw_volume_m3 is None else run.raw_volume_m3 * systematic * run.resolution_factor


def fit_systematic_correction(evaluation: ConveyorEvaluation) -> float:
    """c1 that makes the averaged volumes unbiased on this (calibration) set: the geometric
    mean of true / (raw x c2) over rocks."""
    ratios = []
    for runs in _by_rock(evaluation).values():
        volumes = [_volume(r, 1.0) for r in runs if r.raw_volume_m3 is not None]
        if volumes:
            ratios.append(runs[0].true_volume_m3 / np.mean(volumes))
    if not ratios:
        raise ThreeViewError("", "no rock measured in the calibration set")
    return float(np.exp(np.mean(np.log(ratios))))


def _by_rock(evaluation: ConveyorEvaluation) -> dict[str, list[RockRun]]:
    rocks: dict[str, list[RockRun]] = {}
    for run in evaluation.runs:
        rocks.setdefault(run.particle_id, []).append(run)
    return rocks


def summarise(evaluation: ConveyorEvaluation, systematic: float) -> dict:
    """Per-rock table and MAPE (percent) with the given c1."""
    rows, single, averaged, mass_single, mass_averaged, hand, raw = [], [], [], [], [], [], []
    density = evaluation.density_kg_m3
    for rock, runs in _by_rock(evaluation).items():
        truth = runs[0].true_volume_m3
        true_mass = runs[0].true_mass_kg
        volumes = [_volume(r, systematic) for r in runs]
        measured = [v for v in volumes if v is not None]
        errors = [None if v is None else 100 * (v / truth - 1) for v in volumes]
        single += [abs(e) for e in errors if e is not None]
        mass_single += [abs(100 * (v * density / true_mass - 1)) for v in measured]
        raw += [abs(100 * (r.raw_volume_m3 / truth - 1)) for r in runs if r.raw_volume_m3 is not None]
        cuboids = [r.cuboid_volume_m3 for r in runs if r.cuboid_volume_m3 is not None]
        average = float(np.mean(measured)) if measured else None
        row = {"rock": rock, "true_volume_m3": truth, "true_mass_kg": true_mass, "run_errors_pct": errors,
               "light": [r.light for r in runs], "diagnosed": [r.error for r in runs if r.error]}
        if average is not None:
            row["average_error_pct"] = 100 * (average / truth - 1)
            row["average_mass_error_pct"] = 100 * (average * density / true_mass - 1)
            averaged.append(abs(row["average_error_pct"]))
            mass_averaged.append(abs(row["average_mass_error_pct"]))
        if cuboids:
            row["hand_error_pct"] = 100 * (float(np.mean(cuboids)) / truth - 1)
            hand.append(abs(row["hand_error_pct"]))
        rows.append(row)

    def mape(values):
        return float(np.mean(values)) if values else float("nan")

    iou = {}
    for light, kind, _view, value in evaluation.iou:
        iou.setdefault(f"{kind}/{light}", []).append(value)
    return {
        "systematic_correction": systematic, "rocks": len(rows), "runs": len(evaluation.runs),
        "diagnosed_runs": sum(1 for r in evaluation.runs if r.raw_volume_m3 is None),
        "mape_single_pct": mape(single), "mape_averaged_pct": mape(averaged),
        "mass_mape_single_pct": mape(mass_single), "mass_mape_averaged_pct": mape(mass_averaged),
        "hand_mape_pct": mape(hand), "raw_mape_single_pct": mape(raw),
        "iou": {k: {"mean": float(np.mean(v)), "min": float(np.min(v)), "views": len(v)} for k, v in sorted(iou.items())},
        "seconds_per_triplet": float(np.mean(evaluation.seconds_per_triplet)) if evaluation.seconds_per_triplet else 0.0,
        "table": rows,
    }


def with_systematic(config: ThreeViewConfig, systematic: float) -> ThreeViewConfig:
    return replace(config, systematic_correction=systematic)
