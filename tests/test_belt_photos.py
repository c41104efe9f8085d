"""Belt photos (`agg sim images --style belt`): a rock field seen from above with fines,
belts or soil and a belt camera's exposure; deterministic by seed, truth that holds only
the rocks (fines and clumps are not rock), readable as labelled photos."""

from __future__ import annotations

import json

import cv2
import numpy as np
from agg_core.labelled_photos import sim_dataset
from pycocotools import mask as coco_mask


def _write(tmp_path, name, seed=3):      # one scene of 24 rocks, 3 tiny views: seconds
    from agg_capture.core.belt_photos import write_belt_images

    out = tmp_path / name
    write_belt_images(out, 1, seed, views=3, width=96, height=80, rocks=24)
    return out


def test_belt_photos_are_deterministic_and_their_truth_is_the_rocks(tmp_path):
    first, again = _write(tmp_path, "a"), _write(tmp_path, "b")
    coco = json.loads((first / "annotations.json").read_text())
    assert len(coco["images"]) == 3 and {c["name"] for c in coco["categories"]} == {"rock"}
    image = coco["images"][0]
    assert image["palette"] and image["background"] and image["fines"] >= 1500
    for entry in coco["images"]:
        name = entry["file_name"]
        assert np.array_equal(cv2.imread(str(first / name)), cv2.imread(str(again / name)))
        labels = cv2.imread(str(first / name.replace("images/", "instances/")), cv2.IMREAD_UNCHANGED)
        assert labels.dtype == np.uint16 and labels.max() < 1000          # rocks only: no ball, no markers
        for annotation in (a for a in coco["annotations"] if a["image_id"] == entry["id"]):
            decoded = coco_mask.decode(annotation["segmentation"]).astype(bool)
            assert np.array_equal(decoded, labels == annotation["instance_id"])
            assert 0 < annotation["visible_fraction"] <= 1
    views = [cv2.imread(str(first / entry["file_name"])) for entry in coco["images"]]
    assert not np.array_equal(views[0], views[1])                          # each view its own camera and exposure
    photo = sim_dataset(first).load(0)
    assert photo.rgb.shape == (80, 96, 3) and not photo.ball.any()


def test_fines_are_not_rock_and_lie_on_what_is_below_them():
    from agg_capture.core.belt_photos import belt_scene_geometry
    from agg_capture.core.datasets import make_pile

    scene = make_pile(7, form="layered", rocks=12)
    geometry = belt_scene_geometry(scene, np.random.default_rng(0), palette="mixed", background="soil", fines=300)
    rocks = [m for m in geometry.meshes if m[2] > 0]
    fines = [m for m in geometry.meshes if m[2] == 0]
    assert len(rocks) == len(scene.instances) and 250 <= len(fines) <= 300
    lowest = np.array([m[0][:, 2].min() for m in fines])
    assert (lowest > -0.03).all()                                          # resting, sunk at most a little
    sizes = np.array([np.ptp(m[0][:, :2], axis=0).max() for m in fines])
    assert np.median(sizes) < 0.03 and sizes.max() < 0.11                 # grains and clumps, smaller than rocks
