"""The stockpile PointGroup's parts without ROS: the plain-torch sparse convolutions against
torch's dense ones, their hand-written backward against autograd's, clustering, NMS, the
score targets, a tiny training run that resumes, and `agg eval seg3d` on its weights."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from agg_seg3d.models.pointgroup import (
    VoxelScene,
    cluster_by_radius,
    grow_orphans,
    load_pointgroup,
    non_maximum_suppression,
    outvoted_points_relabelled,
    proposal_iou_targets,
    settle_ground_contact,
)
from agg_seg3d.models.sparse import SparseDown, SparseUp, SubMConv3d, VoxelHierarchy, _gather_rows, unique_rows
from agg_seg3d.models.training import TrainConfig, augment_scan, train
from test_seg3d_baseline import _two_rocks_on_ground


def _random_voxels(seed=0, count=300, side=8):
    rng = np.random.default_rng(seed)
    return np.unique(np.c_[np.zeros(count, np.int64), rng.integers(0, side, (count, 3))], axis=0)


def _dense(coords, features, side):
    grid = torch.zeros(1, features.shape[1], side, side, side, dtype=features.dtype)
    grid[0, :, coords[:, 1], coords[:, 2], coords[:, 3]] = features.T
    return grid


def test_submanifold_convolution_equals_dense_convolution_at_the_occupied_voxels():
    torch.manual_seed(0)
    coords = _random_voxels()
    hierarchy = VoxelHierarchy(coords, 2)
    features = torch.randn(len(coords), 3, dtype=torch.float64)
    conv = SubMConv3d(3, 5).double()
    sparse = conv(features, hierarchy.neighbours[0], hierarchy.neighbours_inverse[0])
    # weight rows are (offset, in channel) with offsets in (dx, dy, dz) order, -1..1 each
    kernel = conv.weight.detach().view(3, 3, 3, 3, 5).permute(4, 3, 0, 1, 2)
    dense = torch.nn.functional.conv3d(_dense(coords, features, 8), kernel, padding=1)
    expected = dense[0, :, coords[:, 1], coords[:, 2], coords[:, 3]].T
    assert torch.allclose(sparse, expected, atol=1e-10)


def test_down_and_up_equal_dense_strided_and_transposed_convolutions():
    torch.manual_seed(1)
    coords = _random_voxels(1)
    hierarchy = VoxelHierarchy(coords, 2)
    coarse = hierarchy.coords[1]
    features = torch.randn(len(coords), 2, dtype=torch.float64)
    down = SparseDown(2, 4).double().eval()
    sparse = down(features, hierarchy.children[0], hierarchy.children_inverse[0])
    kernel = down.weight.detach().view(2, 2, 2, 2, 4).permute(4, 3, 0, 1, 2)
    activated = torch.relu(down.norm(features))                 # BN (eval: identity stats) and ReLU come first
    dense = torch.nn.functional.conv3d(_dense(coords, activated, 8), kernel, stride=2)
    assert torch.allclose(sparse, dense[0, :, coarse[:, 1], coarse[:, 2], coarse[:, 3]].T, atol=1e-10)
    up = SparseUp(4, 3).double().eval()
    coarse_features = torch.randn(len(coarse), 4, dtype=torch.float64)
    sparse_up = up(coarse_features, hierarchy.spread_index[0], hierarchy.spread_inverse[0])
    transposed = up.weight.detach().view(4, 2, 2, 2, 3).permute(0, 4, 1, 2, 3)
    dense_up = torch.nn.functional.conv_transpose3d(_dense(coarse, torch.relu(up.norm(coarse_features)), 4),
                                                    transposed, stride=2)
    assert torch.allclose(sparse_up, dense_up[0, :, coords[:, 1], coords[:, 2], coords[:, 3]].T, atol=1e-10)


def test_gather_backward_equals_autograd():
    hierarchy = VoxelHierarchy(_random_voxels(2, 400, 9), 3)
    for level in range(2):
        for index, inverse, rows in ((hierarchy.neighbours[level], hierarchy.neighbours_inverse[level], hierarchy.size(level)),
                                     (hierarchy.children[level], hierarchy.children_inverse[level], hierarchy.size(level)),
                                     (hierarchy.spread_index[level], hierarchy.spread_inverse[level],
                                      8 * hierarchy.size(level + 1))):
            x = torch.randn(rows, 4, dtype=torch.float64, requires_grad=True)
            weights = torch.randn(*index.shape, 4, dtype=torch.float64)
            (_gather_rows(x, index, inverse) * weights).sum().backward()
            ours, x.grad = x.grad.clone(), None
            (torch.cat([x, x.new_zeros(1, 4)])[index] * weights).sum().backward()
            assert torch.allclose(ours, x.grad)


def test_clustering_nms_and_score_targets():
    rng = np.random.default_rng(0)
    blobs = np.concatenate([rng.normal(0, 0.005, (50, 3)), rng.normal(0.2, 0.005, (40, 3)), [[1.0, 1.0, 1.0]]])
    clusters = cluster_by_radius(blobs, 0.03, min_size=5)
    assert sorted(len(c) for c in clusters) == [40, 50]
    assert cluster_by_radius(blobs, 0.03, min_size=5, max_size=45)[0].size == 40
    truth = np.r_[np.ones(50, np.int64), np.full(40, 2), 0]
    proposals = [np.arange(50), np.arange(45), np.arange(50, 90), np.arange(0, 90)]
    iou = proposal_iou_targets(proposals, truth)
    assert iou == pytest.approx([1.0, 0.9, 1.0, 50 / 90])
    kept = non_maximum_suppression(proposals, np.array([0.9, 0.95, 0.8, 0.1]), len(truth), 0.3)
    assert kept == [1, 2]             # the 45-voxel one outranks its near-duplicate; the merged one overlaps both


def test_left_over_rock_voxels_grow_onto_the_rock_their_offsets_point_to():
    rng = np.random.default_rng(4)
    # two touching rocks (x < 0 and x > 0) and a stray blob far away; every voxel's shifted
    # position lands near its rock's centre, but only the cores were kept as proposals
    left = rng.uniform([-0.2, -0.1, 0], [0, 0.1, 0.1], (600, 3))
    right = rng.uniform([0, -0.1, 0], [0.2, 0.1, 0.1], (600, 3))
    stray = rng.uniform([1.0, 1.0, 0], [1.05, 1.05, 0.05], (50, 3))
    position = np.r_[left, right, stray]
    truth = np.r_[np.ones(600, np.int64), np.full(600, 2), np.zeros(50, np.int64)]
    centres = np.array([[0, 0, 0], [-0.1, 0, 0.05], [0.1, 0, 0.05]])
    shifted = centres[truth] + rng.normal(0, 0.01, (len(position), 3))
    shifted[truth == 0] = position[truth == 0]
    labels = np.where(np.abs(position[:, 0] - centres[truth, 0]) < 0.05, truth, 0)
    grown = grow_orphans(position, shifted, np.ones(len(position), bool), labels, radius=0.03, max_gap=2.0)
    assert np.array_equal(grown[truth > 0], truth[truth > 0])
    assert np.all(grown[truth == 0] == 0)            # nothing within reach: left alone
    assert np.array_equal(grow_orphans(position, shifted, np.zeros(len(position), bool), labels, 0.03, 2.0), labels)


def _rock_side_on_noisy_ground(seed: int, lowest_m: float):
    """A 1 m ground grid (1 mm noise) and one side of a 10 cm rock from `lowest_m` up:
    (rng, ground points, rock heights, all points)."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(-0.5, 0.5, 0.005), np.arange(-0.5, 0.5, 0.005)), -1).reshape(-1, 2)
    ground = np.c_[grid, rng.normal(0, 0.001, len(grid))]
    side = rng.uniform(-0.05, 0.05, (4000, 2))
    height = rng.uniform(lowest_m, 0.1, 4000)
    rock = np.c_[side[:, 0], np.full(4000, -0.05), height]
    return rng, ground, height, np.r_[ground, rock]


def test_rock_bottoms_in_ground_voxels_rejoin_their_rock_and_the_ground_stays():
    # a rock standing on the ground: a 10 cm cube's sides from 5 mm up (its lowest points
    # share the ground's voxel layer, which a voxel labelling gives to the ground)
    _, ground, height, xyz = _rock_side_on_noisy_ground(3, 0.005)
    labels = np.r_[np.zeros(len(ground), np.int64), np.where(height > 0.015, 1, 0)]
    lifted = settle_ground_contact(xyz, labels, labels == 0, radius=0.02, sigmas=3.0)
    bottom = len(ground) + np.nonzero(height <= 0.015)[0]
    assert np.all(lifted[bottom] == 1)
    assert np.mean(lifted[: len(ground)] > 0) < 0.001
    assert np.array_equal(lifted[labels > 0], labels[labels > 0])
    assert np.array_equal(settle_ground_contact(xyz, np.zeros_like(labels), labels == 0, 0.02, 3.0), np.zeros_like(labels))


def test_ground_points_given_to_a_rock_by_its_voxels_return_to_the_ground():
    rng, ground, _, xyz = _rock_side_on_noisy_ground(4, 0.008)
    # the rock's voxels also hold the ground round its foot (within 1.5 cm of the side)
    foot = np.abs(ground[:, 1] + 0.05) < 0.015
    foot &= np.abs(ground[:, 0]) < 0.05
    labels = np.r_[np.where(foot, 1, 0), np.ones(4000, np.int64)]
    settled = settle_ground_contact(xyz, labels, labels == 0, radius=0.02, sigmas=3.0, band_sigmas=3.0)
    assert foot.sum() > 50 and np.mean(settled[: len(ground)][foot] == 0) > 0.97     # 3 sigma: all but a few
    assert np.all(settled[len(ground):] == 1)                     # 8 mm up: 8 noise sigmas, the rock keeps it
    untouched = settle_ground_contact(xyz, labels, labels == 0, radius=0.02, sigmas=3.0, band_sigmas=0.0)
    assert np.array_equal(untouched[len(ground):], labels[len(ground):])
    # a cloud whose ground was removed: the left-over unlabelled points (a rock's flat top)
    # fit a plane with the rocks beneath it, which is not the ground: nothing changes
    top = np.c_[rng.uniform(-0.1, 0.1, (1000, 2)), np.full(1000, 0.2)]
    below = np.c_[rng.uniform(-0.1, 0.1, (3000, 2)), rng.uniform(0.0, 0.2, 3000)]   # some within 1 mm of it
    cloud = np.r_[top, below]
    rock_labels = np.r_[np.zeros(1000, np.int64), np.ones(3000, np.int64)]
    assert np.array_equal(settle_ground_contact(cloud, rock_labels, rock_labels == 0, 0.02, 3.0, band_sigmas=3.0),
                          rock_labels)


def test_points_outvoted_by_their_neighbours_take_the_neighbours_rock():
    rng = np.random.default_rng(5)
    left = rng.uniform([-0.1, -0.05, 0.0], [0.0, 0.05, 0.1], (3000, 3))
    right = rng.uniform([0.01, -0.05, 0.0], [0.11, 0.05, 0.1], (3000, 3))     # 1 cm apart
    ground = np.c_[rng.uniform(-0.2, 0.2, (2000, 2)), np.zeros(2000)] - [0, 0, 0.05]
    xyz = np.r_[left, right, ground]
    truth = np.r_[np.ones(3000, np.int64), np.full(3000, 2), np.zeros(2000, np.int64)]
    labels = truth.copy()
    strays = rng.choice(np.arange(3000, 6000), 20, replace=False)       # rock 2's points given to rock 1
    labels[strays] = 1
    relabelled = outvoted_points_relabelled(xyz, labels, 4)
    assert np.array_equal(relabelled, truth)
    assert np.array_equal(outvoted_points_relabelled(xyz, truth, 4), truth)        # a clean labelling stays
    unassigned = truth.copy()
    unassigned[strays] = 0                                               # 0 is never given nor taken
    assert np.array_equal(outvoted_points_relabelled(xyz, unassigned, 4), unassigned)


def test_unique_voxel_rows_equal_numpys_row_unique():
    rng = np.random.default_rng(6)
    coords = np.c_[rng.integers(0, 3, 5000), rng.integers(-40, 40, (5000, 3))]
    rows, inverse = unique_rows(coords)
    expected_rows, expected_inverse = np.unique(coords, axis=0, return_inverse=True)
    assert np.array_equal(rows, expected_rows) and np.array_equal(inverse, expected_inverse.reshape(-1))
    empty_rows, empty_inverse = unique_rows(np.zeros((0, 4), np.int64))
    assert empty_rows.shape == (0, 4) and empty_inverse.shape == (0,)


def test_voxel_scene_labels_and_augmentation_are_deterministic():
    xyz, truth = _two_rocks_on_ground()
    scene = VoxelScene.from_points(xyz, 0.015)
    labels = scene.voxel_labels(truth)
    assert set(np.unique(labels)) == {0, 1, 2}
    assert np.all(np.abs(scene.features[:, 1:]) <= 0.5 + 1e-6)
    config = TrainConfig()
    first = augment_scan(xyz.copy(), truth, config, np.random.default_rng([0, 1, 2]))
    again = augment_scan(xyz.copy(), truth, config, np.random.default_rng([0, 1, 2]))
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])


def test_tiny_training_resumes_and_its_weights_evaluate(tmp_path):
    data = tmp_path / "piles"
    data.mkdir()
    for index in range(2):
        xyz, truth = _two_rocks_on_ground(index)
        np.savez_compressed(data / f"scene_{index:04d}.npz", xyz=xyz.astype(np.float32), instance_id=truth)
    weights = tmp_path / "pg.pt"
    command = [sys.executable, "-m", "agg_tools.cli.main", "train", "seg3d", "--dataset", str(data), "--out",
               str(weights), "--widths", "8,16", "--warmup", "2", "--quiet"]
    first = subprocess.run(command + ["--epochs", "2"], capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert weights.is_file() and weights.with_suffix(".pt.ckpt").is_file()
    second = subprocess.run(command + ["--epochs", "3"], capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert "resuming from" in second.stdout + second.stderr and "3 epochs" in second.stdout
    metadata = torch.load(weights, weights_only=True)["metadata"]
    assert [h["epoch"] for h in metadata["history"]] == [1, 2, 3]
    assert metadata["scenes"] == 2
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg3d", "--dataset", str(data),
                           "--model", "pointgroup", "--weights", str(weights), "--quiet", "--json",
                           str(tmp_path / "eval.json")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "pointgroup on 2 piles" in done.stdout
    summary = json.loads((tmp_path / "eval.json").read_text())["summary"]
    assert 0.0 <= summary["point_ap50"] <= 1.0 and summary["seconds"] > 0
    # the ScoreNet alone fine-tuned on the decoding's proposals: the backbone does not move
    tuned = tmp_path / "pg_score.pt"
    train([data], tuned, TrainConfig(epochs=1, warmup_steps=1, score_only=True), init=weights, progress=False,
          log=lambda *_: None)
    before, after = load_pointgroup(weights)[0].state_dict(), load_pointgroup(tuned)[0].state_dict()
    moved = {name for name in before if before[name].is_floating_point() and not torch.equal(before[name], after[name])}
    assert moved and all(name.startswith("score_net.") for name in moved)
    assert torch.load(tuned, weights_only=True)["metadata"]["init"] == str(weights)
    with pytest.raises(ValueError, match="weights to start from"):
        train([data], tuned, TrainConfig(epochs=1, score_only=True), progress=False)


def test_turn_averaged_network_outputs_turn_with_the_cloud():
    """Averaged over half turns, the rock probability and offsets of a cloud turned by half a
    turn are the same, the offsets turned with it: the turned runs are carried back right."""
    from agg_seg3d.models.registry import make_segmenter

    segmenter = make_segmenter("pointgroup", None, test_time_turns=2)
    xyz, _ = _two_rocks_on_ground()
    xyz = xyz + [0.013, -0.007, 0.0]                 # off the voxel grid's origin
    half_turn = np.diag([-1.0, -1.0, 1.0])
    outputs = []
    with torch.inference_mode():
        for cloud in (xyz, xyz @ half_turn.T):
            scene = VoxelScene.from_points(cloud, segmenter.config.voxel_m)
            _, probability, offset = segmenter._network_outputs(cloud, scene)
            outputs.append((probability[scene.point_voxel], offset[scene.point_voxel]))
    (probability, offset), (turned_probability, turned_offset) = outputs
    np.testing.assert_allclose(turned_probability, probability, atol=1e-4)
    np.testing.assert_allclose(turned_offset, offset @ half_turn.T, atol=1e-5)
    single = make_segmenter("pointgroup", None, test_time_turns=1)
    with torch.inference_mode():
        scene = VoxelScene.from_points(xyz, single.config.voxel_m)
        _, one_probability, one_offset = single._network_outputs(xyz, scene)
    assert not np.allclose(one_offset[scene.point_voxel], offset, atol=1e-5)     # the turn does add something
