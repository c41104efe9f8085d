"""Multi-view reconstruction core (no ROS): a simulated orbit reconstructed to a metric cloud
and evaluated against its true surfaces; marker frame, keyframes and the failures that must
give a reason and no cloud."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from agg_capture.core.datasets import orbit_capture
from agg_capture.core.references import calibration_ball
from agg_capture.core.sensors import Camera, RenderStyle, SceneGeometry, render
from agg_eval.recon import (
    evaluate_metric_cloud,
    evaluate_reconstruction,
    label_points_by_rock,
    marker_config_from_truth,
    marker_to_world,
)
from agg_recon3d.core.dense import DenseConfig, dense_cpu, stereo_depth_maps
from agg_recon3d.core.keyframes import KeyframeSelector
from agg_recon3d.core.markers import MarkerConfig, MarkerDetection, detect_markers, solve_marker_frame, triangulate
from agg_recon3d.core.reconstruction import (
    ReconstructionConfig,
    reconstruct,
    reconstruct_fusion_variants,
    transform_sfm,
)
from agg_recon3d.core.sfm import SfmConfig, SfmResult, SfmView, run_sfm


@pytest.fixture(scope="module")
def orbit():
    return orbit_capture(3, images=16, width=640, height=480, rocks=40, heights_m=(1.6,))


@pytest.fixture(scope="module")
def views(orbit):
    return [SfmView(c.name, o["rgb"], c.k, stamp_ns=i) for i, (c, o) in enumerate(zip(orbit.cameras, orbit.renders))]


@pytest.fixture(scope="module")
def reconstruction(orbit, views):
    # one SfM thread: the same poses on every run (COLMAP's threads race), so the figures the
    # tests below compare do not move from run to run
    return reconstruct(views, ReconstructionConfig(sfm=SfmConfig(threads=1), markers=marker_config_from_truth(orbit.truth())))


def test_an_orbit_reconstructs_to_a_metric_cloud_on_the_true_surface(orbit, reconstruction):
    assert reconstruction.ok, reconstruction.message
    assert reconstruction.frame == "markers" and reconstruction.report["matching"] == "exhaustive"
    result = evaluate_reconstruction(reconstruction, orbit.truth(), orbit.surface_mesh(), orbit.visible_surface())
    assert result["registered_pct"] >= 90
    assert abs(result["scale_error_pct"]) < 1.0 and result["scale_residual_pct"] < 2.0
    assert result["surface_error_median_mm"] < 5.0 and result["surface_error_p95_mm"] < 25.0
    assert result["completeness_10mm_pct"] > 40
    # the marker frame: the ground is z = 0, the pile above it
    heights = reconstruction.xyz[:, 2]
    assert abs(np.median(heights)) < 0.01 and np.percentile(heights, 99) > 0.03
    assert set(reconstruction.cameras) == set(reconstruction.sfm.registered)


def test_ground_removal_and_density_normalisation_for_segmentation(orbit, views, reconstruction):
    config = ReconstructionConfig(markers=marker_config_from_truth(orbit.truth()), remove_ground=True,
                                  density_per_m2=25_000, crop_radius_m=1.5)
    # same SfM input, so only the post-processing differs; a second run must also reach the target
    thinned = reconstruct(views, config)
    assert thinned.ok, thinned.message
    assert thinned.report["ground_points_removed"] > 0
    assert len(thinned.xyz) < 0.5 * len(reconstruction.xyz)
    assert np.percentile(thinned.xyz[:, 2], 5) > 0.005           # what is left stands on the ground
    cells = np.unique(np.floor(thinned.xyz / (1 / np.sqrt(25_000))).astype(int), axis=0)
    assert len(cells) == len(thinned.xyz)                       # one point per density voxel


def test_averaged_fusion_gives_one_thinner_surface_layer(orbit, views, reconstruction):
    # the same poses fused twice: each view's own points, and the agreeing views' mean
    metric = transform_sfm(reconstruction.sfm, reconstruction.markers.transform)
    errors = {}
    for average in (False, True):
        dense = dense_cpu(views, metric, DenseConfig(average_consistent=average, voxel=0.002))
        errors[average] = evaluate_metric_cloud(dense.xyz, {}, orbit.truth(), orbit.surface_mesh())
    # 3.4 -> 2.5 mm when written
    assert errors[True]["surface_error_median_mm"] < 0.85 * errors[False]["surface_error_median_mm"]
    assert errors[True]["surface_error_p95_mm"] < errors[False]["surface_error_p95_mm"]


def test_a_search_cap_that_clips_a_pairs_disparity_range_is_counted_and_the_default_clips_none(views,
                                                                                                 reconstruction):
    """Converging orbit photos need a wide disparity search (560-620 px on 1600 x 1200 photos
    15 degrees apart); a cap below that left the nearest third of every such photo matched
    wrongly without a word (the cap was 384 until 2026-12-24). Each clipped pair is counted now."""
    metric = transform_sfm(reconstruction.sfm, reconstruction.markers.transform)
    full = stereo_depth_maps(views, metric, DenseConfig(scale=1.0))
    assert full.pairs_matched > 0 and full.pairs_range_clipped == 0
    capped = stereo_depth_maps(views, metric, DenseConfig(scale=1.0, max_disparities=32))
    assert capped.pairs_range_clipped == capped.pairs_matched == full.pairs_matched
    # a clipped search matches the near pixels wrongly (SGBM still answers for most of them)
    matched = agreeing = 0
    for name, depth in full.depths.items():
        known = np.isfinite(depth)
        matched += known.sum()
        agreeing += (np.abs(capped.depths[name][known] - depth[known]) <= 0.01 * depth[known]).sum()
    assert agreeing < 0.5 * matched, (agreeing, matched)
    assert reconstruction.report["stereo_pairs_range_clipped"] == 0


def test_points_other_views_see_past_are_dropped_and_the_bulk_volume_comes_down_to_the_truth(orbit, views,
                                                                                           reconstruction):
    """A block matcher fattens each rock into the ground beside it; another view that sees that
    ground sees past the fattened points (they lie in its free space), and the fusion drops them:
    the cloud's bulk volume comes closer to the truth and its far errors shrink."""
    metric = transform_sfm(reconstruction.sfm, reconstruction.markers.transform)
    results = {}
    for violations in (-1, 0):
        dense = dense_cpu(views, metric, DenseConfig(max_free_space_violations=violations, voxel=0.002))
        results[violations] = evaluate_metric_cloud(dense.xyz, {}, orbit.truth(), orbit.surface_mesh())
    assert results[-1]["volume_error_pct"] > 5, results                 # the fattened cloud: too much volume
    # +7.5% -> -4.6% when written (16 images on one orbit: fewer views see the ground)
    assert abs(results[0]["volume_error_pct"]) < 0.7 * results[-1]["volume_error_pct"], results
    assert results[0]["surface_error_p95_mm"] <= results[-1]["surface_error_p95_mm"], results
    with pytest.raises(ValueError, match="max_free_space_violations"):
        DenseConfig(max_free_space_violations=-2)
    with pytest.raises(ValueError, match="max_disparities=40: a multiple of 16"):
        DenseConfig(max_disparities=40)


def test_fusion_variants_share_one_reconstruction_and_each_fuses_as_on_its_own(orbit, views):
    """`agg eval recon --max-free-space-violations=-1,0` sweeps the fusion from one SfM and one
    set of depth maps: each variant's cloud is the one its own fusion of those poses gives."""
    config = ReconstructionConfig(sfm=SfmConfig(threads=1), markers=marker_config_from_truth(orbit.truth()),
                                  dense_method="cpu")
    variants = [DenseConfig(), DenseConfig(max_free_space_violations=0),
                DenseConfig(max_free_space_violations=0, free_space_support_ratio=0.3)]
    unfiltered, strict, lenient = reconstruct_fusion_variants(views, config, variants)
    assert unfiltered.ok and strict.ok and lenient.ok, (unfiltered.message, strict.message, lenient.message)
    assert unfiltered.sfm is strict.sfm is lenient.sfm
    # a point many views agree on may be seen past by a few more: between none and all kept
    assert 0 < len(strict.xyz) < len(lenient.xyz) < len(unfiltered.xyz)
    metric = transform_sfm(strict.sfm, strict.markers.transform)
    for variant, result in zip(variants, (unfiltered, strict, lenient)):
        alone = dense_cpu(views, metric, replace(variant, voxel=config.voxel_m))
        assert np.array_equal(result.xyz, alone.xyz) and result.report["fused_points"] == len(alone.xyz)
    with pytest.raises(ValueError, match="scale"):
        reconstruct_fusion_variants(views, config, [DenseConfig(scale=0.25)])
    with pytest.raises(ValueError, match="CPU dense stereo"):      # COLMAP's fusion ignores them all alike
        reconstruct_fusion_variants(views, replace(config, dense_method="colmap"), variants)
    with pytest.raises(ValueError, match="free_space_support_ratio"):
        DenseConfig(free_space_support_ratio=-0.1)


def test_a_fusion_sweep_runs_the_unfiltered_fusion_once():
    """`--max-free-space-violations=-1,0 --free-space-support-ratio 0.05,0.1`: the unfiltered
    fusion reads no r, so it is fused and printed once, without an r in its label."""
    from agg_eval.cli.recon import _variant_label, fusion_sweep

    sweep = fusion_sweep([-1, 0], [0.05, 0.1])
    assert sweep == [(-1, 0.0), (0, 0.05), (0, 0.1)]
    assert [_variant_label(sweep, *variant) for variant in sweep] == [" N=-1", " N=0 r=0.05", " N=0 r=0.1"]
    assert fusion_sweep([0, 2], [0.1]) == [(0, 0.1), (2, 0.1)]
    assert [_variant_label([(0, 0.1), (2, 0.1)], *v) for v in ((0, 0.1), (2, 0.1))] == [" N=0", " N=2"]
    assert fusion_sweep([-1], [0.0]) == [(-1, 0.0)] and _variant_label([(-1, 0.0)], -1, 0.0) == ""


def test_reconstructed_points_are_labelled_with_their_true_rock(orbit):
    # points on a rock's true surface (and 5 mm off it) take its id, points on the ground 0:
    # the per-point truth `agg eval stockpile --orbits` and the demo's report match by
    truth = orbit.truth()
    origin = marker_to_world(np.zeros((1, 3)), truth)[0]
    basis = marker_to_world(np.eye(3), truth) - origin
    def to_marker(world):
        return (world - origin) @ np.linalg.inv(basis)
    index = int(np.argmax([i.translation[2] for i in orbit.scene.instances]))     # the top rock: seen, not buried
    vertices, _ = orbit.scene.instance_mesh(index)
    centre = vertices.mean(axis=0)
    outward = (vertices - centre) / np.linalg.norm(vertices - centre, axis=1, keepdims=True)
    on_rock = np.concatenate([vertices[::10], vertices[::10] + 0.005 * outward[::10]])
    ground = np.array([[1.4, 1.4, 0.0], [-1.4, 1.3, 0.002]])
    labels = label_points_by_rock(to_marker(np.concatenate([on_rock, ground])), truth, orbit.rock_meshes())
    rock_id = orbit.scene.instances[index].instance_id
    assert np.mean(labels[: len(on_rock)] == rock_id) > 0.95
    assert (labels[len(on_rock):] == 0).all()


def test_transforming_the_sfm_keeps_every_projection(reconstruction):
    sfm = reconstruction.sfm
    transform = reconstruction.markers.transform
    moved = transform_sfm(sfm, transform)
    name = sfm.registered[0]
    point = sfm.sparse_xyz[:5]
    before = (point @ sfm.rotations[name].T + sfm.translations[name])
    after = (moved.sparse_xyz[:5] @ moved.rotations[name].T + moved.translations[name])
    np.testing.assert_allclose(before[:, :2] / before[:, 2:], after[:, :2] / after[:, 2:], atol=1e-6)
    np.testing.assert_allclose(after[:, 2] / before[:, 2], reconstruction.scale, rtol=1e-6)


def _synthetic_sfm(points: dict[str, np.ndarray]) -> tuple[SfmResult, dict]:
    """Three cameras looking down at markers, with exact detections."""
    k = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    sfm = SfmResult(True, "", 3)
    detections = {}
    for index, eye in enumerate(([0.5, -2.0, 3.0], [2.5, 0.5, 3.0], [-1.5, 1.5, 3.0])):
        camera = Camera.from_fov(640, 480, 60, eye, [0.4, 0.4, 0.0])
        name = f"c{index}"
        w2c = camera.world_to_camera
        sfm.registered.append(name)
        sfm.rotations[name], sfm.translations[name], sfm.intrinsics[name] = w2c[:3, :3], w2c[:3, 3], k
        detections[name] = {}
        for colour, xyz in points.items():
            uvw = k @ (w2c[:3, :3] @ xyz + w2c[:3, 3])
            detections[name][colour] = MarkerDetection(colour, uvw[:2] / uvw[2], 100, 1)
    return sfm, detections


def test_marker_frame_from_three_crosses():
    # an SfM model at half scale: markers measured 1.6 m and 2.26 m apart appear at 0.8 / 1.13
    points = {"red": np.array([0.0, 0.0, 0.05]), "blue": np.array([0.8, 0.0, 0.05]), "yellow": np.array([0.0, 0.8, 0.05])}
    sfm, detections = _synthetic_sfm(points)
    config = MarkerConfig(blue_red_m=1.6, blue_yellow_m=1.6 * np.sqrt(2), marker_height_m=0.1)
    frame = solve_marker_frame(sfm, detections, config)
    assert frame.ok, frame.message
    assert frame.scale == pytest.approx(2.0, rel=1e-6) and frame.scale_residual < 1e-6
    np.testing.assert_allclose(frame.apply(points["blue"][None])[0], [0, 0, 0.1], atol=1e-6)   # the cross, 0.1 m up
    np.testing.assert_allclose(frame.apply(points["red"][None])[0], [1.6, 0, 0.1], atol=1e-6)
    assert frame.apply(np.array([[0.0, 0.0, 1.0]]))[0, 2] > 0     # z up, towards the cameras
    # a wrong tape measurement: the legs disagree, no scale
    wrong = solve_marker_frame(sfm, detections, replace(config, blue_yellow_m=1.9))
    assert not wrong.ok and "legs disagree" in wrong.message
    # a marker seen nowhere
    for detection in detections.values():
        detection.pop("yellow")
    missing = solve_marker_frame(sfm, detections, config)
    assert not missing.ok and "yellow marker found in 0 registered images" in missing.message


def test_a_wrong_blob_in_one_image_does_not_cost_the_marker():
    # eight views on a ring, one detection 574 px off (simulated orbit seed 1 had such a one:
    # least squares over all views then dropping the worst view found no point at all)
    k = np.array([[800.0, 0, 512], [0, 800, 384], [0, 0, 1]])
    marker = np.array([-1.0, 1.2, 0.05])
    projections, uvs = [], []
    for angle in np.linspace(0, 2 * np.pi, 9)[:-1]:
        w2c = Camera.from_fov(1024, 768, 60, [3 * np.cos(angle), 3 * np.sin(angle), 2.5], [0, 0, 0]).world_to_camera
        projections.append(k @ w2c[:3])
        uvw = projections[-1] @ np.append(marker, 1.0)
        uvs.append(uvw[:2] / uvw[2])
    uvs[0] = uvs[0] + [574.0, 0.0]
    point, residual_px, views = triangulate(projections, uvs, 3.0)
    assert views == 7 and residual_px < 1e-6
    np.testing.assert_allclose(point, marker, atol=1e-6)
    # two views that disagree give no point
    assert triangulate(projections[:2], uvs[:2], 3.0) is None


def test_many_views_with_pixel_noise_give_the_marker_every_time():
    """24 orbit views at two heights (1600 x 1200), detections with 1.2 px of noise: the
    refined point keeps the views it reprojects within 3 px. Requiring every view of the
    first consensus to stay within 3 px after the (algebraic) refinement lost the marker on
    16 of 40 such seeds (2026-12-22; on the 1600 x 1200 test orbits it lost a marker in each)."""
    k = np.array([[1200.0, 0, 800], [0, 1200, 600], [0, 0, 1]])
    marker = np.array([-1.05, 1.05, 0.1])
    for seed in range(20):
        rng = np.random.default_rng(seed)
        projections, uvs = [], []
        for index, angle in enumerate(np.linspace(0, 2 * np.pi, 25)[:-1]):
            eye = [3.5 * np.cos(angle), 3.5 * np.sin(angle), 2.5 if index % 2 else 4.0]
            projections.append(k @ Camera.from_fov(1600, 1200, 60, eye, [0, 0, 0]).world_to_camera[:3])
            uvw = projections[-1] @ np.append(marker, 1.0)
            uvs.append(uvw[:2] / uvw[2] + rng.normal(0, 1.2, 2))
        solved = triangulate(projections, uvs, 3.0)
        assert solved is not None, seed
        point, residual_px, views = solved
        assert np.linalg.norm(point - marker) < 0.005 and views >= 18 and residual_px < 2.0, (seed, views)


def test_the_blue_ball_is_not_taken_for_the_blue_marker(orbit):
    ball = calibration_ball((0.0, 0.0, 0.0286))
    geometry = SceneGeometry(meshes=list(ball.meshes))
    camera = Camera.from_fov(320, 240, 20, (0.5, 0.0, 0.4), (0, 0, 0.0286))
    image = render(geometry, camera, RenderStyle(), np.random.default_rng(0))["rgb"]
    assert "blue" not in detect_markers(image)
    first = orbit.renders[0]["rgb"]
    found = detect_markers(first)
    assert found and all(d.candidates == 1 for d in found.values())


def test_keyframes_skip_repeats_and_blur(views):
    selector = KeyframeSelector()
    assert selector.offer(views[0].rgb)[0]
    kept, why = selector.offer(views[0].rgb.copy())
    assert not kept and "too little motion" in why
    for view in views[1:4]:
        assert selector.offer(view.rgb)[0]
    import cv2
    kept, why = selector.offer(cv2.GaussianBlur(views[5].rgb, (0, 0), 6))
    assert not kept and "blurred" in why


def test_failures_say_why_and_give_no_cloud(orbit, views):
    assert "at least 3 are needed" in run_sfm(views[:2]).message
    rng = np.random.default_rng(0)
    noise = [SfmView(f"n{i}", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8), views[0].k) for i in range(4)]
    failed = reconstruct(noise)
    assert not failed.ok and len(failed.xyz) == 0 and failed.message
    # no markers set out (their saturated colours greyed): no made-up scale, no cloud
    import cv2
    greyed = []
    for view in views[:8]:
        hsv = cv2.cvtColor(view.rgb, cv2.COLOR_RGB2HSV)
        rgb = view.rgb.copy()
        rgb[hsv[..., 1] > 100] = 128
        greyed.append(replace(view, rgb=rgb))
    unscaled = reconstruct(greyed)
    assert not unscaled.ok and len(unscaled.xyz) == 0 and "marker found in 0 registered images" in unscaled.message
    assert unscaled.report["registered"] == 8                    # SfM itself worked
    with pytest.raises(ValueError, match="scale_reference"):
        ReconstructionConfig(scale_reference="tape")


def test_the_ball_is_the_alternative_scale(orbit, views):
    from agg_eval.recon import centre_fit_scale

    result = reconstruct(views, ReconstructionConfig(scale_reference="ball"))
    assert result.ok and result.frame == "sfm_scaled", result.message
    centres = {name: pose[:3, 3] for name, pose in result.cameras.items()}
    assert abs(1 / centre_fit_scale(centres, orbit.truth()) - 1) < 0.05       # 640 px: the ball is ~15 px across


def test_turntable_corner_labels_give_scale_and_frame():
    # the seed's particle set-up: red, green, blue, yellow labels at the corners of a 0.25 m
    # square on the turntable, here in an SfM model at half scale
    h = 0.25 / 4
    points = {"red": np.array([-h, -h, 0.0]), "green": np.array([h, -h, 0.0]), "blue": np.array([h, h, 0.0]),
              "yellow": np.array([-h, h, 0.0])}
    sfm, detections = _synthetic_sfm(points)
    config = MarkerConfig(layout="turntable", turntable_side_m=0.25)
    frame = solve_marker_frame(sfm, detections, config)
    assert frame.ok, frame.message
    assert frame.scale == pytest.approx(2.0, rel=1e-6) and frame.scale_residual < 1e-6
    mapped = {c: frame.apply(p[None])[0] for c, p in points.items()}
    np.testing.assert_allclose(np.mean(list(mapped.values()), axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(mapped["green"] - mapped["red"], [0.25, 0, 0], atol=1e-6)
    with pytest.raises(ValueError, match="layout"):
        MarkerConfig(layout="ring")


def test_turntable_labels_are_found_in_a_render():
    import open3d as o3d

    colours = {"red": (0.65, 0.08, 0.06), "green": (0.08, 0.45, 0.12), "blue": (0.08, 0.20, 0.60),
               "yellow": (0.80, 0.68, 0.08)}
    corners = {"red": (-0.1, -0.1), "green": (0.1, -0.1), "blue": (0.1, 0.1), "yellow": (-0.1, 0.1)}
    geometry = SceneGeometry(ground_albedo=(0.8, 0.8, 0.8), ground_texture=0.0)
    for label, (colour, (x, y)) in enumerate(zip(colours.values(), corners.values()), start=1001):
        box = o3d.geometry.TriangleMesh.create_box(0.03, 0.03, 0.001).translate((x - 0.015, y - 0.015, 0))
        geometry.meshes.append((np.asarray(box.vertices), np.asarray(box.triangles), label, np.array(colour)))
    camera = Camera.from_fov(640, 480, 50, (0.0, -0.5, 0.45), (0, 0, 0))
    image = render(geometry, camera, RenderStyle(), np.random.default_rng(0))["rgb"]
    found = detect_markers(image, MarkerConfig(layout="turntable"))
    assert set(found) == set(colours)
    for colour, (x, y) in corners.items():
        centre = camera.world_to_camera[:3, :3] @ np.array([x, y, 0.001]) + camera.world_to_camera[:3, 3]
        uv = (camera.k @ centre)[:2] / centre[2]
        assert np.linalg.norm(found[colour].uv - uv) < 2.0, colour


def test_foreground_masks_keep_the_background_out(orbit, views, reconstruction):
    # masks of the rocks and markers (the rendered instance ids, dilated): the ground is
    # background, so it gives no features and no dense points
    import cv2

    masked = []
    for view, output in zip(views, orbit.renders):
        mask = cv2.dilate((output["instance"] > 0).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        masked.append(replace(view, mask=mask))
    result = reconstruct(masked, ReconstructionConfig(markers=marker_config_from_truth(orbit.truth())))
    assert result.ok, result.message
    assert result.report["registered"] >= 0.9 * len(views)
    above_ground = np.mean(result.xyz[:, 2] > 0.004)
    unmasked_above = np.mean(reconstruction.xyz[:, 2] > 0.004)       # the same views without masks
    assert above_ground > 0.8 > unmasked_above


def test_alignment_to_known_camera_centres_recovers_the_similarity():
    """scale_reference poses: SfM centres in arbitrary units, rotated and shifted, are brought
    onto the cameras' known centres (a UAV's GNSS/INS on /tf) exactly, with the scale; fewer
    than three centres, or centres in a line, give no frame."""
    from types import SimpleNamespace

    from agg_recon3d.core.reconstruction import align_to_known_centres
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    world = {f"{i}": np.array([5 * np.cos(a), 5 * np.sin(a), 3 + 0.3 * np.sin(3 * a)])
             for i, a in enumerate(np.linspace(0, 2 * np.pi, 12, endpoint=False))}
    rotation, scale, shift = Rotation.random(random_state=3).as_matrix(), 0.37, np.array([1.0, -2.0, 0.5])
    sfm_centres = {n: (rotation.T @ (c - shift)) / scale for n, c in world.items()}     # world = s R x + t
    sfm = SimpleNamespace(centre=lambda n: sfm_centres[n])
    noisy = {n: c + rng.normal(0, 0.01, 3) for n, c in world.items()}
    transform, residual = align_to_known_centres(sfm, noisy)
    assert np.cbrt(np.linalg.det(transform[:3, :3])) == pytest.approx(scale, rel=0.01)
    moved = {n: transform[:3, :3] @ c + transform[:3, 3] for n, c in sfm_centres.items()}
    assert max(np.linalg.norm(moved[n] - world[n]) for n in world) < 0.03
    assert 0 < residual < 0.01
    assert align_to_known_centres(sfm, dict(list(noisy.items())[:2])) is None
    line = {f"{i}": np.array([i, 2.0 * i, 0.0]) for i in range(5)}
    assert align_to_known_centres(SimpleNamespace(centre=lambda n: line[n]), line) is None


def test_eval_recon_runs_the_cpu_fusion_whenever_one_of_its_settings_is_asked_for():
    # COLMAP's patch-match fusion (where pycolmap has CUDA) reads none of them: asked for, each
    # would otherwise be ignored without a word
    import argparse

    from agg_eval.cli.recon import _colmap_fusion_will_do, add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)

    def colmap_allowed(*options):
        args = parser.parse_args(["--dataset", "d", *options])
        sweep = [(n, r) for n in args.max_free_space_violations for r in args.free_space_support_ratio]
        return _colmap_fusion_will_do(args, sweep)

    assert colmap_allowed()
    assert not colmap_allowed("--min-consistent-views", "4")
    assert not colmap_allowed("--dense-average")
    assert not colmap_allowed("--max-free-space-violations", "0")
    assert not colmap_allowed("--free-space-support-ratio", "0.1")
