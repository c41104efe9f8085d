"""Simulated rigs as the messages a real rig would publish (Image + CameraInfo with
consistent stamps and frame ids, PointCloud2 per LiDAR and merged), with their ground
truth. One implementation behind both the sim_rig node and `agg sim bags`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from agg_core.rig import STOCKPILE_BALL_DIAMETER_M
from agg_ros.convert import CameraIntrinsics, intrinsics_to_camera_info, make_header, numpy_to_image, pack_rgb

from agg_capture.core.conveyor import VIEW_AXES, ConveyorRig, image_rock
from agg_capture.core.datasets import make_pile, orbit_capture, pile_cameras, pile_markers, pile_truth, render_pile_views
from agg_capture.core.particles import generate_library
from agg_capture.core.sensors import LIDAR_FACES, Camera, LidarRig, geometry_from_pile, scan_lidars

__all__ = ["RIGS", "RigRecording", "camera_pose_message", "lidar_frame", "lidar_scan_messages", "rig_recording"]

START_NS = 1_700_000_000_000_000_000


@dataclass
class RigRecording:
    """Messages in publication order: (topic, stamp_ns, message); types per topic; truth."""

    topics: dict[str, str] = field(default_factory=dict)
    messages: list[tuple[str, int, object]] = field(default_factory=list)
    truth: dict = field(default_factory=dict)
    # true surfaces to store beside the truth (agg_core.truth): vertices, faces, rock faces
    surfaces: tuple | None = None

    def add(self, topic: str, type_name: str, stamp_ns: int, message) -> None:
        self.topics.setdefault(topic, type_name)
        self.messages.append((topic, stamp_ns, message))


def _camera_messages(recording: RigRecording, base: str, camera: Camera, rgb: np.ndarray, stamp: int) -> None:
    """<base>/image_raw and <base>/camera_info, frame <base>_optical (OpenCV axes)."""
    header = make_header(f"{base}_optical", stamp)
    recording.add(f"{base}/image_raw", "sensor_msgs/msg/Image", stamp, numpy_to_image(rgb, "rgb8", header))
    intrinsics = CameraIntrinsics(camera.width, camera.height, camera.k, np.zeros(5), "plumb_bob")
    recording.add(f"{base}/camera_info", "sensor_msgs/msg/CameraInfo", stamp,
                  intrinsics_to_camera_info(intrinsics, header))


def camera_pose_message(camera: Camera, header):
    """tf2_msgs/TFMessage: map -> the camera's optical frame (header.frame_id) at header.stamp."""
    from agg_ros.tf import static_transforms_message, transform_stamped

    camera_to_world = np.linalg.inv(np.asarray(camera.world_to_camera, dtype=np.float64))
    stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
    return static_transforms_message([transform_stamped("map", header.frame_id, camera_to_world, stamp)])


def _camera_truth(camera: Camera) -> dict:
    return {"name": camera.name, "k": camera.k.tolist(), "world_to_camera": camera.world_to_camera.tolist(),
            "width": camera.width, "height": camera.height}


def conveyor(seed: int, *, rocks: int = 2, width: int = 480, height: int = 360) -> RigRecording:
    """Per rock: the calibration triplet (ball alone), then three re-orientations; a triplet
    every 0.5 s, the three views of a triplet stamped alike."""
    recording = RigRecording(truth={"rig": "conveyor", "seed": seed, "frame": "belt", "view_axes": VIEW_AXES,
                                    "triplets": []})
    rig = ConveyorRig(width=width, height=height)
    stamp = START_NS
    for number, particle in enumerate(generate_library({"RR3": rocks}, seed=seed)):
        session = image_rock(particle, rig, np.random.default_rng([seed, number]))
        for triplet in [session.calibration, *session.triplets]:
            for camera, rgb in zip(session.cameras, triplet.rgb):
                _camera_messages(recording, f"conveyor/{camera.name}", camera, rgb, stamp)
            recording.truth["triplets"].append({
                "stamp_ns": stamp, "kind": triplet.kind, "particle_id": session.particle_id,
                "orientation": triplet.orientation_index, "light": triplet.light,
                "volume_m3": session.volume_m3, "mass_kg": session.mass_kg, "ball_diameter_m": session.ball_diameter_m,
                "morphology": particle.morphology.as_dict(), "cameras": [_camera_truth(c) for c in session.cameras]})
            stamp += 500_000_000   # a triplet every 0.5 s
    return recording


def stockpile_photos(seed: int, *, path: str = "handheld", width: int = 640, height: int = 480,
                     count: int = 6) -> RigRecording:
    """`count` photos along the path (evenly picked), small enough for a bundled bag."""
    base = "uav/camera" if path == "uav" else "camera"
    scene = make_pile(seed, mix="RR3+RR4", pool_size=12, rocks=100)
    rng = np.random.default_rng([seed, 3])
    cameras = pile_cameras(path, rng, width=width, height=height)
    cameras = [cameras[i] for i in np.linspace(0, len(cameras) - 1, min(count, len(cameras))).round().astype(int)]
    # single photos: the ball on the face each photo shows; a UAV orbit is one static scene
    outputs = render_pile_views(scene, cameras, rng, ball_in_view=path != "uav")
    markers = pile_markers(scene)
    recording = RigRecording(truth={"rig": path, "seed": seed, "frame": "map", "pile": scene.reproducible_stats(),
                                    "instances": pile_truth(scene), "images": [],
                                    "calibration_ball": {"diameter_m": STOCKPILE_BALL_DIAMETER_M, "label": 1000},
                                    "marker_blocks": {"edge_m": markers.size_m, "top_centres_m": markers.marker_points.tolist(),
                                                      "labels": [1001, 1002, 1003]}})
    for index, (camera, output) in enumerate(zip(cameras, outputs)):
        stamp = START_NS + index * 1_000_000_000
        _camera_messages(recording, base, camera, output["rgb"], stamp)
        recording.truth["images"].append({"stamp_ns": stamp, "camera": _camera_truth(camera),
                                          "visible_instances": sorted(int(v) for v in np.unique(output["instance"]) if v > 0)})
    return recording


def uav_orbit_recording(seed: int, *, images: int = 24, width: int = 1024, height: int = 768) -> RigRecording:
    """A UAV orbiting an RR3 pile at two heights, JPEG-compressed images as a UAV streams them
    (<base>/image_raw/compressed) with camera_info, one image a second; the truth holds the
    capture's parameters, and the true surfaces (every rock in its final pose, the markers,
    the ground) go beside it as a mesh (agg_core.truth)."""
    from agg_ros.convert import rgb_to_compressed_image

    capture_args = {"seed": seed, "images": images, "width": width, "height": height, "mix": "RR3", "rocks": 100}
    capture = orbit_capture(**capture_args)
    base = "uav/camera"
    recording = RigRecording(truth={"rig": "uav", "frame": "map", "capture": capture_args, **capture.truth(),
                                    "images": []}, surfaces=capture.surface_with_rocks())
    for index, (camera, output) in enumerate(zip(capture.cameras, capture.renders)):
        stamp = START_NS + index * 1_000_000_000
        header = make_header(f"{base}_optical", stamp)
        # the UAV's GNSS/INS: the camera's pose in map at the image's stamp, as a drone publishes it
        recording.add("/tf", "tf2_msgs/msg/TFMessage", stamp, camera_pose_message(camera, header))
        recording.add(f"{base}/image_raw/compressed", "sensor_msgs/msg/CompressedImage", stamp,
                      rgb_to_compressed_image(output["rgb"], header, quality=95))
        intrinsics = CameraIntrinsics(camera.width, camera.height, camera.k, np.zeros(5), "plumb_bob")
        recording.add(f"{base}/camera_info", "sensor_msgs/msg/CameraInfo", stamp,
                      intrinsics_to_camera_info(intrinsics, header))
        recording.truth["images"].append({"stamp_ns": stamp, "camera": camera.name,
                                          "visible_instances": sorted(int(v) for v in np.unique(output["instance"]) if v > 0)})
    return recording


def lidar_stockpile(seed: int, *, roi_m: float = 1.0) -> RigRecording:
    pool = generate_library({"RR3": 12}, seed=seed)
    from agg_capture.core.stockpile import PileConfig, assemble_pile
    scene = assemble_pile(pool, PileConfig(roi_m=roi_m, layers=(6, 6), grid_n=2, grid_fraction=0.5),
                          np.random.default_rng([seed, 1]))
    rig = LidarRig(roi_m=roi_m)
    scan = scan_lidars(geometry_from_pile(scene, faces=LIDAR_FACES), rig, np.random.default_rng(seed), range_noise_m=0.002)
    recording = RigRecording(truth={"rig": "lidar", "seed": seed, "frame": "map", "pile": scene.reproducible_stats(),
                                    "lidar_positions_m": rig.positions().tolist(), "instances": pile_truth(scene)})
    lidar_scan_messages(recording, scan["xyz"], pack_rgb(scan["rgb"]), scan["lidar_id"], scan["instance_id"],
                        rig.sensor_poses(), START_NS)
    return recording


def lidar_frame(lidar: int) -> str:
    return f"lidar_{lidar:02d}"


def lidar_scan_messages(recording: RigRecording, xyz: np.ndarray, packed_rgb: np.ndarray, lidar_id: np.ndarray,
                        instance: np.ndarray, poses: np.ndarray, stamp: int) -> None:
    """A multi-LiDAR scan as the rig publishes it: /tf_static with every scanner's pose in
    map, each scanner's cloud in its own frame (lidar/lNN/points, frame lidar_NN), and the
    rig's merged cloud in map with the per-point truth (lidar, instance)."""
    from agg_core.frames import transform_points
    from agg_ros.convert import xyz_to_pointcloud2
    from agg_ros.tf import static_transforms_message, transform_stamped

    recording.add("/tf_static", "tf2_msgs/msg/TFMessage", stamp, static_transforms_message(
        transform_stamped("map", lidar_frame(i), pose, stamp) for i, pose in enumerate(poses)))
    for lidar, pose in enumerate(poses):
        keep = lidar_id == lidar
        in_sensor = transform_points(np.linalg.inv(pose), xyz[keep]).astype(np.float32)
        cloud = xyz_to_pointcloud2(in_sensor, make_header(lidar_frame(lidar), stamp), rgb=packed_rgb[keep],
                                   instance=instance[keep])
        recording.add(f"lidar/l{lidar:02d}/points", "sensor_msgs/msg/PointCloud2", stamp, cloud)
    merged = xyz_to_pointcloud2(xyz, make_header("map", stamp), rgb=packed_rgb,
                                lidar=lidar_id.astype(np.uint16), instance=instance)
    recording.add("lidar/merged/points", "sensor_msgs/msg/PointCloud2", stamp, merged)


RIGS = {
    "conveyor": conveyor,
    "stockpile": lambda seed, **kw: stockpile_photos(seed, path="handheld", **kw),
    "uav": uav_orbit_recording,
    "lidar": lidar_stockpile,
}


def rig_recording(kind: str, seed: int, **options) -> RigRecording:
    if kind not in RIGS:
        raise ValueError(f"unknown rig {kind!r} (known: {', '.join(RIGS)})")
    return RIGS[kind](seed, **options)
