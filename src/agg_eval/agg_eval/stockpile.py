"""End-to-end validation on simulated piles with per-rock truth (seed ch. 10): each pile scan
segmented (PointGroup, or the true labels to isolate completion), every instance completed
and measured, instances matched one-to-one to the true rocks at point IoU >= 0.5, and the
completed rocks' morphology and mass compared with the library meshes': MAPE and MPE of
ESD, a, b, c, 3D FER, surface area, volume and mass, for all matched rocks and for those
at or above each shape-percentage level (the seed's SP study)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from agg_complete.core.stockpile import StockpileConfig, analyse_instances
from agg_core.instance_metrics import label_iou_matrix, match_instances
from agg_core.morphology3d import COMPARED_INDICES, Morphology3D, percentage_errors

__all__ = ["MatchedRock", "PileValidation", "SP_LEVELS", "summarise_rocks", "validate_cloud", "validate_pile"]

SP_LEVELS = (0.0, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85)
_MORPHOLOGY_FIELDS = {f.name for f in fields(Morphology3D)}


@dataclass
class MatchedRock:
    pile: str
    truth_id: int
    particle_id: str
    shape_percentage: float
    point_iou: float
    accepted: bool                        # passed the SP and instance-score filters
    instance_score: float                 # the segmenter's confidence in the instance (1 for true labels)
    errors_pct: dict[str, float]          # signed, per compared index and "mass_kg"
    corrected_volume_error_pct: float = float("nan")


@dataclass
class PileValidation:
    pile: str
    kind: str
    truth_rocks: int
    instances: int
    matched: int
    completed: int
    seconds_segment: float
    seconds_complete: float
    rocks: list[MatchedRock] = field(default_factory=list)


def validate_pile(scene: Path, kind: str, segmenter, completer, config: StockpileConfig) -> PileValidation:
    """One `agg sim piles` scan (scene_*.npz and its .json); segmenter None: the scan's true
    labels stand in for the segmentation."""
    with np.load(scene) as data:
        xyz, truth_labels = data["xyz"].astype(np.float64), data["instance_id"].astype(np.int64)
    records = json.loads(scene.with_suffix(".json").read_text())["instances"]
    return validate_cloud(scene.stem, kind, xyz, truth_labels, records, segmenter, completer, config)


def validate_cloud(name: str, kind: str, xyz: np.ndarray, truth_labels: np.ndarray, records: list[dict], segmenter,
                   completer, config: StockpileConfig) -> PileValidation:
    """Any pile cloud with a true rock id per point (0: ground or none) and the rocks' truth
    records (instance_id, particle_id, morphology, mass_kg): a simulated scan, or a
    reconstruction labelled from its scene."""
    from agg_seg3d.core.stockpile_cloud import segment_cloud

    truth = {r["instance_id"]: r for r in records}
    started = time.perf_counter()
    if segmenter is None:
        labels, scores = truth_labels.copy(), {}
    else:
        segmentation = segment_cloud(xyz, segmenter)
        labels, scores = segmentation.labels, {r.id: r.score for r in segmentation.instances}
    seconds_segment = time.perf_counter() - started
    iou, predicted_ids, truth_ids = label_iou_matrix(labels, truth_labels)
    pairs = match_instances(iou, 0.5)
    started = time.perf_counter()
    instances = [(int(i), xyz[labels == i]) for i in predicted_ids]
    analysis = analyse_instances(instances, completer, config, scores=scores)
    seconds_complete = time.perf_counter() - started
    by_id = {rock.instance_id: rock for rock in analysis.rocks}
    result = PileValidation(name, kind, len(truth_ids), len(predicted_ids), 0, analysis.completed_count,
                            seconds_segment, seconds_complete)
    for p, t, value in pairs:
        rock = by_id[int(predicted_ids[p])]
        record = truth.get(int(truth_ids[t]))
        if rock.morphology is None or record is None:
            continue
        true_morphology = Morphology3D(**{k: v for k, v in record["morphology"].items() if k in _MORPHOLOGY_FIELDS})
        errors = percentage_errors(rock.morphology, true_morphology)
        errors["mass_kg"] = 100.0 * (rock.mass_kg / float(record["mass_kg"]) - 1.0)
        result.rocks.append(MatchedRock(name, int(truth_ids[t]), record["particle_id"], rock.shape_percentage,
                                        value, rock.accepted, rock.instance_score, errors,
                                        100.0 * (rock.corrected_volume_m3 / true_morphology.volume_m3 - 1)))
    result.matched = len(result.rocks)
    return result


def summarise_rocks(rocks: list[MatchedRock], levels=SP_LEVELS, *, min_instance_score: float = 0.0) -> list[dict]:
    """Per SP level: rocks kept (SP >= level and instance score >= min_instance_score), and
    MAPE / MPE of every index over them."""
    names = (*COMPARED_INDICES, "mass_kg")
    table = []
    for level in levels:
        kept = [r for r in rocks if r.shape_percentage >= level and r.instance_score >= min_instance_score]
        row = {"sp_level": level, "min_instance_score": min_instance_score, "rocks": len(kept)}
        for name in names:
            errors = np.array([r.errors_pct[name] for r in kept])
            row[f"{name}_mape_pct"] = float(np.mean(np.abs(errors))) if len(kept) else float("nan")
            row[f"{name}_mpe_pct"] = float(np.mean(errors)) if len(kept) else float("nan")
        corrected = np.array([r.corrected_volume_error_pct for r in kept])
        row["corrected_volume_mape_pct"] = float(np.mean(np.abs(corrected))) if len(kept) else float("nan")
        table.append(row)
    return table
