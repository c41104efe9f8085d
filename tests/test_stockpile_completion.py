"""Stockpile rocks completed with the committed SnowflakeNet: completions of unseen rocks
closer to the truth than the partial views, the morphology and mass of a completed rock,
the SP filter in the gradations, the volume correction beside the raw values, and a
diagnostic (not a crash) for rocks that cannot be completed."""

from __future__ import annotations

import numpy as np
import pytest
from agg_complete.core.completion import ShapeCompleter
from agg_complete.core.stockpile import StockpileConfig, analyse_instances, volume_correction_factor
from agg_core.morphology3d import morphology_of_points
from agg_eval.completion import chamfer_l1_m


@pytest.fixture(scope="module")
def completer():
    return ShapeCompleter()


@pytest.fixture(scope="module")
def unseen_pairs():
    """Pairs of rocks the weights never saw (another seed than their training set)."""
    from agg_capture.core.pairs import PairConfig, shape_pairs
    from agg_capture.core.particles import generate_library

    library = generate_library({"RR3": 3}, seed=9001)
    config = PairConfig(orientations=1, visibility_levels=(5, 8))
    return [pair for i, rock in enumerate(library) for pair in shape_pairs(rock, config, np.random.default_rng(i))]


def _distances_m(cloud: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Distance from each target point to the nearest point of `cloud` (m)."""
    from scipy.spatial import cKDTree

    return cKDTree(cloud).query(targets)[0]


def _ellipsoid_surface(axes, count=1500, seed=0):
    # 1,500 points: a smooth analytic hull is the exact box's slowest input (every orientation
    # is nearly optimal), seconds at 6,000 points; real rock hulls take milliseconds
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return directions * np.asarray(axes)


def test_completions_of_unseen_rocks_beat_their_partial_views(completer, unseen_pairs):
    completed = completer.complete([p.partial for p in unseen_pairs])
    for pair, points in zip(unseen_pairs, completed):
        assert points.shape == (completer.output_points, 3)
        # the partial misses the far side; the completion must put points there, and stay on the surface
        unseen = pair.complete[_distances_m(pair.partial, pair.complete) > 0.005]      # the far side
        assert len(unseen) > 500
        assert _distances_m(points, unseen).mean() < 0.5 * _distances_m(pair.partial, unseen).mean()
        assert chamfer_l1_m(points, pair.complete) < 0.003


def test_completion_is_deterministic_and_in_the_rock_frame(completer, unseen_pairs):
    partial = unseen_pairs[0].partial + np.array([10.0, -4.0, 2.0])     # far from the origin, as in a scan
    first, second = completer.complete([partial]), completer.complete([partial])
    np.testing.assert_array_equal(first[0], second[0])
    assert np.linalg.norm(first[0].mean(axis=0) - partial.mean(axis=0)) < 0.05


def test_turned_completions_are_turned_back_onto_the_rock(completer, unseen_pairs):
    pair = unseen_pairs[0]
    partial = pair.partial + np.array([3.0, 1.0, 0.5])
    single, = completer.complete([partial])
    united, again = completer.complete([partial, partial], views=[4, 1])
    assert united.shape == (4 * completer.output_points, 3)
    # one view is the network's own output, and turn 0 no turn (equal but for the batch's float rounding)
    np.testing.assert_allclose(again, single, atol=1e-6)
    np.testing.assert_allclose(united[: completer.output_points], single, atol=1e-6)
    complete = pair.complete + np.array([3.0, 1.0, 0.5])
    for turn in range(4):
        # each turned completion lands on the rock where it is, not turned with the input
        part = united[turn * completer.output_points:(turn + 1) * completer.output_points]
        assert chamfer_l1_m(part, complete) < 0.003
    with pytest.raises(ValueError, match="views"):
        completer.complete([partial], views=[1, 2])
    with pytest.raises(ValueError, match="completion_views"):
        StockpileConfig(completion_views=0)


def test_only_rocks_that_enter_the_statistics_get_the_extra_views(completer):
    axes = np.array([0.06, 0.05, 0.04])
    surface = _ellipsoid_surface(axes, seed=3)
    seen = surface[surface[:, 2] > -0.5 * axes[2]]
    analysis = analyse_instances([(1, seen), (2, seen + 0.5)], completer, StockpileConfig(completion_views=3),
                                 scores={1: 0.99, 2: 0.6})
    accepted, doubtful = analysis.rocks
    assert accepted.accepted and len(accepted.completed) == 3 * completer.output_points
    assert not doubtful.accepted and len(doubtful.completed) == completer.output_points


def test_the_measured_hull_holds_the_observed_points_unless_told_otherwise(completer):
    """hull_with_observed: the observed side is measured where it was seen, even where the
    completion falls short of it (here a completion 20% short along x of the seen part, which
    holds the equator and so the whole length)."""
    from agg_complete.core.completion import measure_completed

    axes = np.array([0.07, 0.05, 0.04])
    surface = _ellipsoid_surface(axes, seed=4)
    seen = surface[surface[:, 2] > -0.3 * axes[2]]
    completed = surface * [0.8, 1.0, 1.0]                     # a completion shorter than what was seen
    assert measure_completed(completed, seen).longest_dimension_m == pytest.approx(2 * axes[0], rel=0.02)
    # rel 0.04: the 2-sigma stray cut trims the sparse tips of a 1,500-point random cloud
    # (-3.0% measured; -0.1% at 6,000 points)
    assert measure_completed(completed).longest_dimension_m == pytest.approx(2 * 0.8 * axes[0], rel=0.04)
    with_observed = analyse_instances([(1, seen)], completer).rocks[0].morphology
    without = analyse_instances([(1, seen)], completer, StockpileConfig(hull_with_observed=False)).rocks[0].morphology
    assert with_observed.volume_m3 >= without.volume_m3
    assert with_observed.longest_dimension_m >= 0.98 * 2 * axes[0]


def test_the_outlier_step_keeps_the_sparse_flanks_and_drops_the_strays():
    """A rock's top seen densely, its flanks sparsely (grazing rays), a neighbour's stray
    points around it: the default cut (3 sigmas) keeps the whole flank, so the rock's height;
    2 sigmas cuts the flank's lower part; neither keeps a stray point."""
    from agg_complete.core.completion import without_stray_points

    grid = np.arange(-0.05, 0.05, 0.002)
    xx, yy = np.meshgrid(grid, grid)
    top = np.c_[xx.ravel(), yy.ravel(), np.zeros(xx.size)]
    top = top[np.hypot(top[:, 0], top[:, 1]) < 0.05]
    turns, heights = np.meshgrid(np.arange(0, 2 * np.pi, 0.12), np.arange(-0.03, 0, 0.006))
    flank = np.c_[0.05 * np.cos(turns.ravel()), 0.05 * np.sin(turns.ravel()), heights.ravel()]
    strays = np.random.default_rng(0).normal(size=(8, 3))
    strays = 0.09 * strays / np.linalg.norm(strays, axis=1, keepdims=True)
    partial = np.vstack([top, flank, strays])
    default = without_stray_points(partial, std_ratio=StockpileConfig.partial_std_ratio)
    strict = without_stray_points(partial, std_ratio=2.0)
    for kept in (default, strict):
        assert not (np.linalg.norm(kept, axis=1) > 0.08).any()
    assert np.ptp(default[:, 2]) == pytest.approx(0.03, abs=1e-9) and np.ptp(strict[:, 2]) < 0.027
    with pytest.raises(ValueError, match="partial_std_ratio"):
        StockpileConfig(partial_std_ratio=0.0)


def test_smoothing_a_noisy_surface_takes_the_noise_out_of_the_hull():
    """A rock's surface with stereo-like depth noise (2.5 mm along the normal): its hull's
    volume grows by far more than the true rock's; each point moved onto its neighbours'
    plane brings the surface back to one layer and the volume near the truth. The smoothing
    is off by default (LiDAR scans) and its neighbour count validated."""
    from agg_complete.core.completion import projected_to_local_planes

    axes = np.array([0.07, 0.05, 0.04])
    exact = _ellipsoid_surface(axes, count=4000)
    normals = exact / axes**2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    noisy = exact + normals * np.random.default_rng(1).normal(scale=0.0025, size=(len(exact), 1))
    true_volume = 4 / 3 * np.pi * np.prod(axes)
    smoothed = projected_to_local_planes(noisy, 40)

    def off_surface_m(points):        # distance to the ellipsoid along the radius, approximately
        return np.abs(1 - 1 / np.linalg.norm(points / axes, axis=1)) * np.linalg.norm(points, axis=1)

    assert np.median(off_surface_m(smoothed)) < 0.5 * np.median(off_surface_m(noisy))
    noisy_error = morphology_of_points(noisy).volume_m3 / true_volume - 1
    smoothed_error = morphology_of_points(smoothed).volume_m3 / true_volume - 1
    assert noisy_error > 0.08 and abs(smoothed_error) < 0.5 * noisy_error
    assert projected_to_local_planes(noisy[:10], 40).shape == (10, 3)          # too few points: unchanged
    assert StockpileConfig().smooth_partial_neighbours == 0
    with pytest.raises(ValueError, match="smooth_partial_neighbours"):
        StockpileConfig(smooth_partial_neighbours=2)


def test_the_completed_clouds_stray_cut_is_the_measurements_and_is_validated():
    """measure_completed drops completed points beyond `std_ratio` sigmas before the hull: a
    cut loose enough keeps a far stray point and the hull grows to it."""
    from agg_complete.core.completion import measure_completed

    completed = _ellipsoid_surface(np.array([0.07, 0.05, 0.04]))
    with_stray = np.vstack([completed, [[0.0, 0.0, 0.09]]])              # 5 cm above the top
    assert measure_completed(with_stray).longest_dimension_m == pytest.approx(
        measure_completed(completed).longest_dimension_m, rel=0.02)
    assert measure_completed(with_stray, std_ratio=1e6).volume_m3 > 1.05 * measure_completed(completed).volume_m3
    with pytest.raises(ValueError, match="completed_std_ratio"):
        StockpileConfig(completed_std_ratio=-1.0)


def test_a_rock_seen_from_above_is_measured_within_the_seed_band(completer):
    axes = np.array([0.07, 0.05, 0.04])
    surface = _ellipsoid_surface(axes)
    partial = surface[surface[:, 2] > -0.3 * axes[2]]                     # the top ~65%, as a scan sees it
    analysis = analyse_instances([(7, partial + [0.5, 0.2, 0.1])], completer)
    rock = analysis.rocks[0]
    assert not rock.diagnostic and rock.morphology is not None
    true_volume = 4 / 3 * np.pi * np.prod(axes)
    true_esd = (6 * true_volume / np.pi) ** (1 / 3)
    assert abs(rock.morphology.equivalent_spherical_diameter_m / true_esd - 1) < 0.12
    assert rock.mass_kg == pytest.approx(rock.morphology.volume_m3 * 2650.0)
    assert 0.0 < rock.shape_percentage <= 1.0


def test_sp_filter_volume_correction_and_diagnostics(completer):
    axes = np.array([0.06, 0.05, 0.04])
    surface = _ellipsoid_surface(axes, seed=1)
    well_seen = surface[surface[:, 2] > -0.5 * axes[2]]
    barely_seen = surface[surface[:, 2] > 0.75 * axes[2]]                # a small cap
    line = np.c_[np.linspace(0, 0.1, 100), np.zeros(100), np.zeros(100)]
    with_nan = np.vstack([well_seen + 1.0, [[np.nan, 0, 0]] * 5])
    config = StockpileConfig(volume_correction="seed_densely_stacked")
    analysis = analyse_instances([(1, well_seen), (2, barely_seen), (3, line), (4, well_seen[:5]), (5, with_nan)],
                                 completer, config)
    rocks = {r.instance_id: r for r in analysis.rocks}
    assert rocks[1].accepted and rocks[5].accepted and len(rocks[5].partial) == len(well_seen)
    assert rocks[2].morphology is not None and not rocks[2].accepted and rocks[2].shape_percentage < 0.75
    assert "line" in rocks[3].diagnostic and rocks[3].morphology is None
    assert "too few points (5 < 30)" in rocks[4].diagnostic
    assert rocks[1].corrected_volume_m3 == pytest.approx(rocks[1].morphology.volume_m3 / 0.70)
    assert rocks[1].mass_kg == pytest.approx(rocks[1].morphology.volume_m3 * 2650.0)         # raw stays raw
    esd = analysis.gradations["equivalent_diameter_m"]
    assert esd.sample_size == 2 and esd.rejected == 3
    assert esd.filters == ["shape_percentage>=0.75", "instance_score>=0.9"]
    mass = analysis.gradations["mass_kg"]
    assert mass.weighting == "mass" and "volume_correction=1.429" in mass.filters
    assert analysis.summaries["mass_kg"].mean == pytest.approx(np.mean([rocks[1].corrected_mass_kg,
                                                                        rocks[5].corrected_mass_kg]))


def test_volume_correction_names_and_factors():
    assert volume_correction_factor("none")[1] == 1.0
    assert volume_correction_factor("seed_flat_layered")[1] == pytest.approx(1.25)
    assert volume_correction_factor("1.3")[:2] == ("factor", 1.3)
    for bad in ("-1", "0", "lots", "nan"):
        with pytest.raises(ValueError, match="volume correction"):
            volume_correction_factor(bad)
    with pytest.raises(ValueError, match="sp_threshold"):
        StockpileConfig(sp_threshold=1.5)


def test_an_empty_pile_reports_nothing_and_does_not_fail(completer):
    analysis = analyse_instances([], completer)
    assert analysis.rocks == [] and analysis.gradations["equivalent_diameter_m"].sample_size == 0


def test_hull_morphology_of_a_complete_ellipsoid_is_close_to_exact():
    # the measurement itself (agg_core) is not what limits the completed rocks
    axes = np.array([0.06, 0.05, 0.04])
    morphology = morphology_of_points(_ellipsoid_surface(axes))
    assert morphology.volume_m3 == pytest.approx(4 / 3 * np.pi * np.prod(axes), rel=0.02)


def test_instances_the_segmenter_doubts_are_completed_but_not_counted(completer):
    axes = np.array([0.06, 0.05, 0.04])
    surface = _ellipsoid_surface(axes, seed=2)
    seen = surface[surface[:, 2] > -0.5 * axes[2]]
    analysis = analyse_instances([(1, seen), (2, seen + 0.5)], completer, scores={1: 0.99, 2: 0.6})
    sure, doubtful = analysis.rocks
    assert sure.accepted and sure.instance_score == pytest.approx(0.99)
    assert doubtful.morphology is not None and not doubtful.accepted
    assert analysis.gradations["mass_kg"].sample_size == 1
    with pytest.raises(ValueError, match="min_instance_score"):
        StockpileConfig(min_instance_score=2.0)
