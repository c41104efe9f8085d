"""Stockpiles assembled by gravity in MuJoCo (seed ch. 7, "Stockpile Assembly").

Instances of library particles start on a jittered grid above the region of interest
(N_g x N_g per layer, a random number of layers in [L_min, L_max], random orientations),
fall under gravity with convex-hull colliders and settle. Two forms: "cone", a dumped pile
(the grid narrowed to the ROI centre, so rocks roll into a cone), and "layered", rocks
settling flat inside walls at the ROI edge (walls are not part of the scanned scene).
Instance pools are reused between scenes: an instance is a (particle, pose) pair.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from agg_core.errors import AggError

from agg_capture.core.particles import Particle

__all__ = ["PileConfig", "PileInstance", "PileScene", "SceneConfigError", "assemble_pile", "settle_single"]


class SceneConfigError(AggError, ValueError):
    """A scene that cannot be built: say which parameter and why."""


RELEASES = ("legacy", "clear")


@dataclass(frozen=True)
class PileConfig:
    roi_m: float = 2.0                   # edge of the square region of interest (m)
    form: str = "cone"                   # "cone" or "layered"
    grid_fraction: float | None = None   # grid size / ROI (default 0.22 cone, 0.8 layered)
    grid_n: int | None = None            # N_g; default: as many as fit without contact
    layers: tuple[int, int] = (3, 6)     # L_min, L_max
    max_instances: int | None = None     # cap on N_g^2 * L
    friction: float = 0.8                # rock-rock and rock-ground sliding friction
    timestep_s: float = 0.004
    max_sim_s: float = 8.0               # stop even if not at rest
    rest_speed_m_s: float = 0.02         # at rest when every rock is slower than this
    collider_faces: int = 500            # LOD whose convex hull collides
    max_hull_vertices: int = 48
    # where a cone pile's next wave is released. "legacy": 0.8 grid spacings above the highest
    # released rock's centre, which, when a wave is one rock, is usually the rock released 0.2 s
    # before and still falling: the height ratchets up, rocks fall from metres, a mixed pile is
    # still moving when the time runs out (every dataset made before 2026-12-23 night; kept so
    # their commands reproduce them). "clear": each rock just clear of the bounding spheres of the
    # released rocks that could touch it (horizontally within both radii), by 5% of a spacing.
    release: str = "legacy"

    def validate(self) -> None:
        if self.form not in ("cone", "layered"):
            raise SceneConfigError(f"form must be 'cone' or 'layered', got {self.form!r}")
        if not 0.2 <= self.roi_m <= 50:
            raise SceneConfigError(f"roi_m={self.roi_m} is outside 0.2-50 m")
        low, high = self.layers
        if not 1 <= low <= high <= 1000:
            raise SceneConfigError(f"layers={self.layers}: need 1 <= L_min <= L_max <= 1000")
        if self.grid_fraction is not None and not 0.05 <= self.grid_fraction <= 1.0:
            raise SceneConfigError(f"grid_fraction={self.grid_fraction} is outside 0.05-1")
        if self.grid_n is not None and not 1 <= self.grid_n <= 60:
            raise SceneConfigError(f"grid_n={self.grid_n} is outside 1-60")
        if not 0.0005 <= self.timestep_s <= 0.02:
            raise SceneConfigError(f"timestep_s={self.timestep_s} is outside 0.5-20 ms")
        if self.friction <= 0:
            raise SceneConfigError("friction must be positive")
        if self.release not in RELEASES:
            raise SceneConfigError(f"release must be one of {', '.join(RELEASES)}, got {self.release!r}")
        if not 0 < self.max_sim_s <= 600:
            raise SceneConfigError(f"max_sim_s={self.max_sim_s} is outside 0-600 s")


@dataclass(frozen=True)
class PileInstance:
    """A placed particle: world point = rotation @ particle vertex + translation (m)."""

    instance_id: int          # 1-based, unique in the scene (0 is the ground in labels)
    particle_index: int       # into PileScene.pool
    rotation: np.ndarray      # (3, 3)
    translation: np.ndarray   # (3,) m, z up, ground at z = 0, ROI centred on the origin


@dataclass
class PileScene:
    pool: list[Particle]
    instances: list[PileInstance]
    config: PileConfig
    stats: dict = field(default_factory=dict)

    def reproducible_stats(self) -> dict:
        """stats without the wall-clock time, for ground truth files that must be identical
        when regenerated from the same seed."""
        return {k: v for k, v in self.stats.items() if k != "wall_s"}

    def instance_mesh(self, index: int, faces: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World vertices (N, 3) m and faces of an instance, at the given level of detail."""
        instance = self.instances[index]
        particle = self.pool[instance.particle_index]
        vertices, triangles = particle.lod(faces) if faces else (particle.vertices, particle.faces)
        return vertices @ instance.rotation.T + instance.translation, triangles


_WAVE_PERIOD_S = 0.2


def _slope_deg(instances: list[PileInstance]) -> float:
    """Mean flank angle: pile height over the radius holding 90% of the rocks (degrees)."""
    if len(instances) < 2:
        return 0.0
    centres = np.array([i.translation for i in instances])
    radius = float(np.percentile(np.linalg.norm(centres[:, :2] - np.median(centres[:, :2], axis=0), axis=1), 90))
    return float(np.degrees(np.arctan2(centres[:, 2].max(), max(radius, 1e-6))))


def _pile_top(data: mujoco.MjData, bodies: list[int]) -> float:
    """Height (m) of the highest released rock's centre."""
    return float(max((data.xpos[b][2] for b in bodies), default=0.0))


def _clear_release_height(model: mujoco.MjModel, data: mujoco.MjData, released: list[int], geom: int,
                          xy: np.ndarray, margin_m: float) -> float:
    """Height (m) at which the geom `geom`, placed at `xy`, clears the bounding spheres of the
    `released` geoms that could touch it (horizontally within both radii) and the ground."""
    radius = float(model.geom_rbound[geom])
    height = radius
    if released:
        centres = data.geom_xpos[released]
        radii = model.geom_rbound[released]
        near = np.linalg.norm(centres[:, :2] - xy, axis=1) < radii + radius
        if near.any():
            height = max(height, float((centres[near, 2] + radii[near]).max()) + radius)
    return height + margin_m


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()


def _format(values: np.ndarray) -> str:
    return " ".join(f"{v:.6g}" for v in values.reshape(-1))


def _model_xml(pool: list[Particle], used: list[int], starts: list[tuple[int, np.ndarray, np.ndarray]],
               config: PileConfig) -> str:
    assets, bodies = [], []
    for index in used:
        vertices, _ = pool[index].lod(config.collider_faces)
        assets.append(f'<mesh name="p{index}" vertex="{_format(vertices)}" maxhullvert="{config.max_hull_vertices}"/>')
    for number, (index, rotation, position) in enumerate(starts):
        from scipy.spatial.transform import Rotation
        w_last = Rotation.from_matrix(rotation).as_quat()  # x, y, z, w
        quat = np.array([w_last[3], *w_last[:3]])
        density = pool[index].specific_gravity * 1000.0
        bodies.append(f'<body name="r{number}" pos="{_format(position)}" quat="{_format(quat)}"><freejoint/>'
                      f'<geom type="mesh" mesh="p{index}" density="{density:.6g}"/></body>')
    walls = ""
    if config.form == "layered":
        half, height = config.roi_m / 2, config.roi_m
        for name, pos, size in (("wx0", (half + 0.05, 0, height / 2), (0.05, half + 0.1, height / 2)),
                                ("wx1", (-half - 0.05, 0, height / 2), (0.05, half + 0.1, height / 2)),
                                ("wy0", (0, half + 0.05, height / 2), (half + 0.1, 0.05, height / 2)),
                                ("wy1", (0, -half - 0.05, height / 2), (half + 0.1, 0.05, height / 2))):
            walls += f'<geom name="{name}" type="box" pos="{_format(np.array(pos))}" size="{_format(np.array(size))}"/>'
    return f"""<mujoco model="pile">
  <option timestep="{config.timestep_s}" integrator="implicitfast" solver="CG" iterations="50" cone="pyramidal"/>
  <default><geom condim="3" friction="{config.friction} 0.005 0.0001" solref="0.01 1"/>
    <joint damping="0.002"/></default>
  <asset>{''.join(assets)}</asset>
  <worldbody><geom name="ground" type="plane" size="{config.roi_m * 3} {config.roi_m * 3} 0.1"/>{walls}
    {''.join(bodies)}
  </worldbody>
</mujoco>"""


def assemble_pile(pool: list[Particle], config: PileConfig, rng: np.random.Generator) -> PileScene:
    """Drop instances of `pool` particles and let them settle; the scene with final poses."""
    config.validate()
    if not pool:
        raise SceneConfigError("the particle pool is empty")
    extents = np.array([np.ptp(p.vertices, axis=0).max() for p in pool])
    spacing = float(extents.max()) * 1.05
    fraction = config.grid_fraction if config.grid_fraction is not None else (0.22 if config.form == "cone" else 0.8)
    span = config.roi_m * fraction
    grid_n = config.grid_n or max(1, int(span // spacing))
    if grid_n > 1 and span / (grid_n - 1) < spacing * 0.999 and config.grid_n:
        raise SceneConfigError(f"grid_n={grid_n} rocks of up to {extents.max():.2f} m do not fit without contact "
                               f"in {span:.2f} m (grid_fraction x roi_m); lower grid_n or raise grid_fraction")
    layers = int(rng.integers(config.layers[0], config.layers[1] + 1))
    offsets = (np.arange(grid_n) - (grid_n - 1) / 2) * (span / max(grid_n - 1, 1) if grid_n > 1 else 0)
    starts = []
    for layer in range(layers):
        for x in offsets:
            for y in offsets:
                if config.max_instances is not None and len(starts) >= config.max_instances:
                    break
                index = int(rng.integers(len(pool)))
                jitter = rng.uniform(-0.1, 0.1, size=2) * spacing
                position = np.array([x + jitter[0], y + jitter[1], spacing * (0.6 + layer)])
                starts.append((index, _random_rotation(rng), position))
    used = sorted({s[0] for s in starts})
    if config.form == "cone":
        # Dumped pile: rocks arrive in waves of one grid layer, each released just above
        # the pile's current top from a narrow spout (a loader bucket or conveyor head),
        # which builds a cone of about 25 degrees instead of a flat mound. Waiting rocks
        # float out of the way with gravity compensated.
        parked = [(index, rotation, np.array([config.roi_m * 4 + 2 * spacing * n, 0.0, 10.0]))
                  for n, (index, rotation, _) in enumerate(starts)]
        model = mujoco.MjModel.from_xml_string(_model_xml(pool, used, parked, config))
    else:
        model = mujoco.MjModel.from_xml_string(_model_xml(pool, used, starts, config))
    data = mujoco.MjData(model)
    started = time.monotonic()
    steps_per_check = max(1, int(0.1 / config.timestep_s))
    per_wave = grid_n * grid_n
    released = len(starts) if config.form != "cone" else 0
    body_of = [model.body(f"r{n}").id for n in range(len(starts))]
    geom_of = [n + 1 + (4 if config.form == "layered" else 0) for n in range(len(starts))]  # after the ground (and walls)
    if config.form == "cone":
        model.body_gravcomp[body_of] = 1.0
    next_wave_s = 0.0
    max_speed = float("inf")
    time_limit = config.max_sim_s + (len(starts) / per_wave) * _WAVE_PERIOD_S
    while data.time < time_limit:
        if released < len(starts) and data.time >= next_wave_s:
            top = _pile_top(data, body_of[:released])
            for n in range(released, min(released + per_wave, len(starts))):
                _, rotation, position = starts[n]
                address = model.jnt_qposadr[model.body_jntadr[body_of[n]]]
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, rotation.reshape(-1))
                if config.release == "clear":
                    # the wave's earlier rocks count too: they are placed before this one
                    mujoco.mj_kinematics(model, data)
                    height = _clear_release_height(model, data, geom_of[:n], geom_of[n], position[:2], spacing * 0.05)
                else:
                    height = top + spacing * 0.8
                data.qpos[address:address + 3] = [position[0], position[1], height]
                data.qpos[address + 3:address + 7] = quat
                data.qvel[model.jnt_dofadr[model.body_jntadr[body_of[n]]]:][:6] = 0.0
                model.body_gravcomp[body_of[n]] = 0.0
            released = min(released + per_wave, len(starts))
            next_wave_s = data.time + _WAVE_PERIOD_S
        mujoco.mj_step(model, data, nstep=steps_per_check)
        moving = data.qvel.reshape(-1, 6)[:released, :3]
        max_speed = float(np.linalg.norm(moving, axis=1).max()) if released else 0.0
        if released == len(starts) and data.time > next_wave_s and max_speed < config.rest_speed_m_s:
            break
    wall_s = time.monotonic() - started
    instances = []
    for number, (index, _, _) in enumerate(starts):
        rotation, translation = _instance_pose(model, data, geom_of[number])
        instances.append(PileInstance(number + 1, index, rotation, translation))
    heights = np.array([i.translation[2] for i in instances])
    in_roi = np.array([np.all(np.abs(i.translation[:2]) <= config.roi_m / 2) for i in instances])
    stats = {"instances": len(instances), "grid_n": grid_n, "layers": layers, "sim_s": float(data.time),
             "wall_s": wall_s, "max_speed_m_s": max_speed, "at_rest": max_speed < config.rest_speed_m_s,
             "max_penetration_m": float(max(0.0, -min((c.dist for c in data.contact[: data.ncon]), default=0.0))),
             "pile_height_m": float(heights.max()) if len(heights) else 0.0, "in_roi": int(in_roi.sum()),
             "slope_deg": _slope_deg(instances)}
    return PileScene(pool=pool, instances=instances, config=config, stats=stats)


def settle_single(particle: Particle, rotation: np.ndarray, *, friction: float = 0.8, timestep_s: float = 0.004,
                  max_sim_s: float = 3.0, rest_speed_m_s: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Drop one rock in the given orientation onto the ground (a belt) until it rests on a
    stable face; returns its final (rotation (3, 3), translation (3,)) in metres."""
    config = PileConfig(form="cone", friction=friction, timestep_s=timestep_s)
    height = float(np.ptp(particle.vertices, axis=0).max()) * 0.6 + 0.005
    model = mujoco.MjModel.from_xml_string(_model_xml([particle], [0], [(0, rotation, np.array([0, 0, height]))], config))
    data = mujoco.MjData(model)
    while data.time < max_sim_s:
        mujoco.mj_step(model, data, nstep=25)
        if data.time > 0.3 and np.linalg.norm(data.qvel[:3]) < rest_speed_m_s and np.linalg.norm(data.qvel[3:]) < 0.05:
            break
    return _instance_pose(model, data, geom=1)


def _instance_pose(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """World pose of the original (library) mesh frame of a geom's particle."""
    mesh_id = model.geom_dataid[geom]
    # MuJoCo re-centres a mesh at its centre of mass and aligns it with its inertia
    # axes: v_geom = R_mesh^T (v - p_mesh). World: R_geom v_geom + p_geom.
    r_mesh = np.zeros(9)
    mujoco.mju_quat2Mat(r_mesh, model.mesh_quat[mesh_id])
    rotation = data.geom_xmat[geom].reshape(3, 3) @ r_mesh.reshape(3, 3).T
    translation = data.geom_xpos[geom] - rotation @ model.mesh_pos[mesh_id]
    return rotation, translation
