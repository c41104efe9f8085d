"""Raycast sensors: LiDAR labels and geometry, camera renders, masks and depth."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from agg_capture.core.sensors import (
    Camera,
    LidarRig,
    RenderStyle,
    SceneGeometry,
    camera_ring,
    handheld_path,
    render,
    scan_lidars,
    uav_orbit,
)


@pytest.fixture
def two_boxes():
    geometry = SceneGeometry()
    for label, x in ((1, -0.3), (2, 0.3)):
        box = o3d.geometry.TriangleMesh.create_box(0.2, 0.2, 0.2).translate((x - 0.1, -0.1, 0.0))
        geometry.meshes.append((np.asarray(box.vertices), np.asarray(box.triangles), label, np.array([0.7, 0.7, 0.6])))
    return geometry


def test_lidar_rig_layout_follows_the_seed():
    rig = LidarRig()
    positions = rig.positions()
    assert len(positions) == 15
    half_diagonal = np.sqrt(8) / 2
    np.testing.assert_allclose(np.linalg.norm(positions[:6, :2], axis=1), 0.7 * half_diagonal)
    np.testing.assert_allclose(np.linalg.norm(positions[6:14, :2], axis=1), 1.5 * half_diagonal)
    assert np.allclose(positions[:6, 2], 1.5) and np.allclose(positions[6:14, 2], 1.0)
    np.testing.assert_allclose(positions[14], [0, 0, 1.5])
    targets = rig.targets()
    assert np.isclose(targets[:, 0].max(), 1.2) and np.isclose(np.diff(np.unique(targets[:, 0]))[0], 0.02)


def test_lidar_points_carry_true_instances(two_boxes):
    scan = scan_lidars(two_boxes, LidarRig())
    xyz, instance = scan["xyz"], scan["instance_id"]
    assert set(np.unique(instance)) == {0, 1, 2}
    on_box = xyz[instance == 1]
    assert on_box[:, 0].min() >= -0.4 - 1e-4 and on_box[:, 0].max() <= -0.2 + 1e-4
    assert on_box[:, 2].max() <= 0.2 + 1e-4
    ground = xyz[instance == 0]
    assert np.allclose(ground[:, 2], 0.0, atol=1e-4)
    assert scan["lidar_id"].max() == 14 and scan["rgb"].dtype == np.uint8


def test_render_mask_depth_and_projection(two_boxes):
    camera = Camera.from_fov(160, 120, 60.0, eye=(0.0, -2.0, 1.0), target=(0.0, 0.0, 0.1))
    out = render(two_boxes, camera, RenderStyle())
    assert out["rgb"].shape == (120, 160, 3) and out["rgb"].dtype == np.uint8
    mask = out["instance"]
    assert {1, 2} <= set(np.unique(mask))
    # the box centre projects to where the mask says box 1 is
    centre = np.array([-0.3, 0.0, 0.1, 1.0])
    in_camera = camera.world_to_camera @ centre
    u, v, w = camera.k @ in_camera[:3]
    assert mask[int(v / w), int(u / w)] == 1
    assert out["depth"][int(v / w), int(u / w)] == pytest.approx(in_camera[2], abs=0.12)
    assert (out["depth"][mask == -1] == 0).all()


def test_cast_shadows_darken_the_ground_behind_a_rock():
    box = o3d.geometry.TriangleMesh.create_box(0.2, 0.2, 0.2).translate((-0.1, -0.1, 0.0))
    geometry = SceneGeometry(meshes=[(np.asarray(box.vertices), np.asarray(box.triangles), 1, np.ones(3) * 0.6)])
    camera = Camera.from_fov(200, 200, 60.0, eye=(0.0, 0.001, 2.0), target=(0.0, 0.0, 0.0))
    # light travels towards +x and down at 45 degrees: a 0.2 m shadow on the +x side
    out = render(geometry, camera, RenderStyle(sun_direction=(0.7071, 0.0, -0.7071), noise_sigma=0.0, blur_sigma_px=0.0))
    rays = camera.rays().reshape(-1, 6)
    t = out["depth"].reshape(-1) / (rays[:, 3:] @ camera.rotation[:, 2])
    points = rays[:, :3] + rays[:, 3:] * t[:, None]
    ground = out["instance"].reshape(-1) == 0
    brightness = out["rgb"].reshape(-1, 3).astype(float).mean(axis=1)
    band = ground & (np.abs(points[:, 1]) < 0.06)
    shadow = band & (points[:, 0] > 0.13) & (points[:, 0] < 0.27)
    sunlit = band & (points[:, 0] < -0.13) & (points[:, 0] > -0.27)
    assert shadow.sum() > 20 and sunlit.sum() > 20
    assert brightness[shadow].mean() < 0.7 * brightness[sunlit].mean()


def test_camera_paths():
    ring = camera_ring(36, 1.0, 3 * np.sqrt(2))
    assert len(ring) == 36 and np.allclose([c.position[2] for c in ring], 1.0)
    for camera in ring[:3]:
        forward = camera.rotation[:, 2]
        assert np.dot(forward, -camera.position / np.linalg.norm(camera.position)) > 0.99
    orbit = uav_orbit((3.0, 5.0), 4.0, 8)
    assert len(orbit) == 16 and {round(c.position[2]) for c in orbit} == {3, 5}
    walk = handheld_path(10, 3.0, np.random.default_rng(0))
    assert len(walk) == 10 and all(1.3 < c.position[2] < 1.9 for c in walk)


def test_unoccluded_pixels_count_what_a_rock_would_cover_with_nothing_in_front(two_boxes):
    """Box 2 stands behind box 1 on the camera's line of sight: its unoccluded pixels are the
    pixels it covers when rendered alone, more than its mask; box 1's equal its mask. And
    counting them leaves the photo as it is."""
    camera = Camera.from_fov(160, 120, 60.0, eye=(-1.6, -0.02, 0.25), target=(0.3, 0.0, 0.1))
    style = RenderStyle()
    plain = render(two_boxes, camera, style, np.random.default_rng(3))
    out = render(two_boxes, camera, style, np.random.default_rng(3), unoccluded=True)
    assert (out["rgb"] == plain["rgb"]).all() and (out["instance"] == plain["instance"]).all()
    mask, unoccluded = out["instance"], out["unoccluded_px"]
    alone = render(SceneGeometry(meshes=[two_boxes.meshes[1]]), camera, style)["instance"]
    assert unoccluded[2] == (alone == 2).sum()
    assert 0 < (mask == 2).sum() < 0.8 * unoccluded[2]
    assert unoccluded[1] == (mask == 1).sum()
