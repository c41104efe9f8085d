"""The demo's stockpile results against the bag's truth, and the pictures for the report:
`tools/demo_stockpile_report.py RECORDED_BAG SOURCE_BAG [--out out/demo/lidar_stockpile]`.

SOURCE_BAG is the LiDAR bag (its merged scan carries per-point truth) or the UAV orbit bag
(graphs/uav_stockpile.yaml: each point of the recorded reconstruction is labelled with the
nearest true rock when it is within 15 mm and nearer than the ground, the rocks read from the
meshes stored beside the bag's truth, agg_core.truth).

Each completed rock of the recorded /complete/completed is matched to the true rock that
owns most of its points (the `instance` field of the bag's merged scan, IoU >= 0.5) and its
ESD, volume and mass compared with the library truth, for all rocks and the accepted ones.
Writes OUT/truth.json (the visible rocks' ESD, 3D FER and mass, for `agg report --truth`) and
OUT/pile.png: the segmented scan from above, the completed rocks (accepted coloured,
rejected grey) from above and from the side."""

from __future__ import annotations

import argparse
import ast
import json
from pathlib import Path

import numpy as np
from agg_core.instance_metrics import label_iou_matrix, match_instances
from agg_ros.convert import pointcloud2_to_structured, pointcloud2_to_xyz
from agg_tools.testing import read_bag_messages

MERGED = "/lidar/merged/points"


def _truth_rocks(lidar_bag: Path) -> dict[int, dict]:
    document = json.loads((lidar_bag / "ground_truth.json").read_text())
    rocks = document["instances"]
    rocks = ast.literal_eval(rocks) if isinstance(rocks, str) else rocks      # bag metadata keeps it as text
    return {int(r["instance_id"]): r for r in rocks}


def _uav_scan(recorded_bag: Path, source_bag: Path, document: dict):
    """The reconstructed cloud the graph segmented (recorded /recon/cloud, marker frame) and
    a true rock id per point (label_points_by_rock on the stored rocks; 0: ground or none)."""
    from agg_core.truth import read_stored_surfaces
    from agg_eval.recon import label_points_by_rock

    clouds = read_bag_messages(recorded_bag, ["/recon/cloud"]).of("/recon/cloud")
    if not clouds:
        return None
    xyz = pointcloud2_to_xyz(clouds[-1], skip_nans=False).astype(float)
    rocks = read_stored_surfaces(source_bag, document).rock_meshes()
    return xyz, label_points_by_rock(xyz, document, rocks)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recorded", type=Path)
    parser.add_argument("lidar_bag", type=Path)
    parser.add_argument("--out", type=Path, default=Path("out/demo/lidar_stockpile"))
    args = parser.parse_args()
    recorded = read_bag_messages(args.recorded, ["/seg3d/instances", "/complete/completed"])
    arrays, completed = recorded.of("/seg3d/instances"), recorded.of("/complete/completed")
    if not arrays or not completed:
        print("no /seg3d/instances or /complete/completed recorded")
        return 1
    document = json.loads((args.lidar_bag / "ground_truth.json").read_text())
    if "capture" in document:            # a UAV orbit: the graph segmented its own reconstruction
        found = _uav_scan(args.recorded, args.lidar_bag, document)
        if found is None:
            print("no /recon/cloud recorded")
            return 1
        xyz, truth_labels = found
    else:
        scan = pointcloud2_to_structured(read_bag_messages(args.lidar_bag, [MERGED]).of(MERGED)[0])
        xyz = np.stack([scan[a] for a in "xyz"], 1).astype(float)
        truth_labels = scan["instance"].astype(np.int64)
    truth = _truth_rocks(args.lidar_bag)
    predicted = np.zeros(len(xyz), np.int64)
    for instance in arrays[-1].instances:
        predicted[np.asarray(instance.point_indices, np.int64)] = instance.id
    iou, predicted_ids, truth_ids = label_iou_matrix(predicted, truth_labels)
    owner = {int(predicted_ids[p]): int(truth_ids[t]) for p, t, _ in match_instances(iou, 0.5)}
    shapes = completed[-1]
    threshold = shapes.shape_percentage_threshold
    rows = []
    for shape in shapes.shapes:
        if shape.diagnostic or shape.id not in owner or owner[shape.id] not in truth:
            continue
        rock = truth[owner[shape.id]]
        true_esd, true_volume = rock["morphology"]["equivalent_spherical_diameter_m"], rock["morphology"]["volume_m3"]
        rows.append((float(shape.accepted), 100 * (shape.morphology.equivalent_spherical_diameter_m / true_esd - 1),
                     100 * (shape.morphology.volume_m3 / true_volume - 1),
                     100 * (shape.estimated_mass_kg / rock["mass_kg"] - 1)))
    rows = np.array(rows, float).reshape(-1, 4)
    print(f"{shapes.instance_count} instances, {shapes.completed_count} completed, {shapes.accepted_count} accepted "
          f"(SP >= {threshold:g} and the instance-score filter); {len(rows)} matched to a true rock")
    for label, keep in (("all matched", np.ones(len(rows), bool)), ("accepted", rows[:, 0] > 0)):
        chosen = rows[keep]
        if len(chosen):
            print(f"  {label:12} {len(chosen):3d} rocks: MAPE ESD {np.mean(np.abs(chosen[:, 1])):.1f}%, volume "
                  f"{np.mean(np.abs(chosen[:, 2])):.1f}%, mass {np.mean(np.abs(chosen[:, 3])):.1f}% (MPE volume "
                  f"{np.mean(chosen[:, 2]):+.1f}%)")
    args.out.mkdir(parents=True, exist_ok=True)
    visible = [truth[i] for i in np.unique(truth_labels[truth_labels > 0]) if i in truth]
    (args.out / "truth.json").write_text(json.dumps({"truth": {
        "equivalent_diameter_m": [r["morphology"]["equivalent_spherical_diameter_m"] for r in visible],
        "flat_elongated_ratio": [r["morphology"]["flat_elongated_ratio"] for r in visible],
        "mass_kg": [r["mass_kg"] for r in visible]}}, indent=1))
    _picture(xyz, predicted, shapes, args.out / "pile.png")
    print(f"wrote {args.out / 'truth.json'} ({len(visible)} visible rocks) and {args.out / 'pile.png'}")
    return 0


def _picture(xyz: np.ndarray, predicted: np.ndarray, shapes, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    palette = np.random.default_rng(0).uniform(0.2, 1.0, (int(max(predicted.max(), 1)) + 1, 3))
    figure, axes = plt.subplots(1, 3, figsize=(18, 6))
    colours = np.where(predicted[:, None] > 0, palette[predicted], 0.85)
    order = np.argsort(xyz[:, 2])
    axes[0].scatter(xyz[order, 0], xyz[order, 1], c=colours[order], s=0.3, linewidths=0)
    axes[0].set_title("segmented scan (stockpile_seg3d)")
    for shape in shapes.shapes:
        if shape.diagnostic:
            continue
        points = pointcloud2_to_xyz(shape.completed)
        colour = palette[shape.id % len(palette)] if shape.accepted else (0.6, 0.6, 0.6)
        for axis, (i, j) in ((axes[1], (0, 1)), (axes[2], (0, 2))):
            axis.scatter(points[:, i], points[:, j], color=colour, s=0.2, linewidths=0)
    axes[1].set_title("completed rocks from above (grey: SP below the threshold)")
    axes[2].set_title("completed rocks from the side")
    for axis, ylabel in zip(axes, ("y (m)", "y (m)", "z (m)")):
        axis.set_aspect("equal")
        axis.set_xlabel("x (m)")
        axis.set_ylabel(ylabel)
    figure.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(figure)


if __name__ == "__main__":
    raise SystemExit(main())
