"""The stockpile-cloud core without ROS: invalid points left out and counted, ground removal
and density thinning as options, labels carried back to every input point, oriented boxes."""

from __future__ import annotations

import numpy as np
from agg_seg3d.core.geometric import GeometricSegmenter
from agg_seg3d.core.stockpile_cloud import CloudConfig, density_voxel_m, segment_cloud
from test_seg3d_baseline import _two_rocks_on_ground


def test_invalid_points_are_left_out_and_every_valid_point_labelled():
    xyz, truth = _two_rocks_on_ground()
    xyz[::50] = np.nan
    xyz[1::77, 2] = np.inf
    result = segment_cloud(xyz, GeometricSegmenter())
    invalid = ~np.isfinite(xyz).all(axis=1)
    assert result.points_in == len(xyz) and result.points_finite == int((~invalid).sum())
    assert any("not finite" in p for p in result.problems)
    assert np.all(result.labels[invalid] == 0) and len(result.instances) == 2
    for rock in result.instances:
        rock_truth = np.bincount(truth[rock.point_indices]).argmax()
        assert rock_truth > 0 and np.isfinite(xyz[rock.point_indices]).all()
        assert np.allclose(rock.rotation @ rock.rotation.T, np.eye(3), atol=1e-6) and np.linalg.det(rock.rotation) > 0
        assert 0.07 < rock.size_m.max() < 0.13            # a 10 cm sphere's box


def test_thinning_and_ground_removal_keep_labels_for_all_points():
    xyz, truth = _two_rocks_on_ground(1)
    density = 80_000
    result = segment_cloud(xyz, GeometricSegmenter(), CloudConfig(remove_ground=True, density_per_m2=density))
    assert result.points_segmented < result.points_finite
    assert density_voxel_m(density) == np.sqrt(1 / density)
    rocks = truth > 0
    assert (result.labels[rocks] > 0).mean() > 0.85 and (result.labels[~rocks] > 0).mean() < 0.05


def test_too_few_points_is_a_problem_not_a_crash():
    result = segment_cloud(np.full((10, 3), np.nan), GeometricSegmenter())
    assert result.instances == [] and any("fewer than" in p for p in result.problems)
    assert segment_cloud(np.zeros((0, 3)), GeometricSegmenter()).labels.shape == (0,)
