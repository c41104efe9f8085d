"""The demo's segmented LiDAR scan against the bag's per-point truth, and a picture of it:
`tools/demo_seg3d_report.py RECORDED_BAG LIDAR_BAG [--png out/demo/stockpile_seg3d.png]`.

Prints the seed's completeness and IoU AP (axis-aligned boxes and point masks) of the
recorded /seg3d/instances against the `instance` field of the bag's merged cloud; draws the
labelled cloud from above, one colour per rock, beside the truth."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from agg_core.instance_metrics import aabb_iou_matrix, label_iou_matrix, score_instances
from agg_eval.seg3d import instance_boxes
from agg_ros.convert import pointcloud2_to_structured
from agg_tools.testing import read_bag_messages

MERGED = "/lidar/merged/points"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recorded", type=Path)
    parser.add_argument("lidar_bag", type=Path)
    parser.add_argument("--png", type=Path, default=Path("out/demo/stockpile_seg3d.png"))
    args = parser.parse_args()
    scan = pointcloud2_to_structured(read_bag_messages(args.lidar_bag, [MERGED]).of(MERGED)[0])
    arrays = read_bag_messages(args.recorded, ["/seg3d/instances"]).of("/seg3d/instances")
    if not arrays:
        print("no /seg3d/instances recorded")
        return 1
    xyz = np.stack([scan[a] for a in "xyz"], 1).astype(float)
    truth = scan["instance"].astype(np.int64)
    predicted = np.zeros(len(xyz), np.int64)
    for instance in arrays[-1].instances:
        predicted[np.asarray(instance.point_indices, np.int64)] = instance.id
    boxes = score_instances(aabb_iou_matrix(instance_boxes(xyz, predicted)[1], instance_boxes(xyz, truth)[1]))
    points = score_instances(label_iou_matrix(predicted, truth)[0])
    print(f"{len(arrays[-1].instances)} rocks segmented in {len(xyz):,} points; truth {boxes.ground_truth} rocks: "
          f"completeness {100 * boxes.completeness:.1f}%, IoU AP {100 * boxes.precision:.1f}% (boxes); "
          f"{100 * points.completeness:.1f}% / {100 * points.precision:.1f}% (point masks)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 6))
    palette = np.random.default_rng(0).uniform(0.2, 1.0, (int(max(predicted.max(), truth.max())) + 1, 3))
    for axis, labels, title in ((axes[0], predicted, "segmented (stockpile_seg3d)"), (axes[1], truth, "truth")):
        colours = np.where(labels[:, None] > 0, palette[labels], 0.85)
        order = np.argsort(xyz[:, 2])
        axis.scatter(xyz[order, 0], xyz[order, 1], c=colours[order], s=0.3, linewidths=0)
        axis.set_title(title)
        axis.set_aspect("equal")
        axis.set_xlabel("x (m)")
        axis.set_ylabel("y (m)")
    args.png.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.png, dpi=110, bbox_inches="tight")
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
