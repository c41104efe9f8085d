"""Complete single-particle models the seed's way (ch. 6): the rock is reconstructed on one
side, turned over, reconstructed again; the sides are stitched into one closed cloud,
meshed by screened Poisson and measured with the agg_core 3D morphology.

Stitching without object markers is robust registration (Open3D): FPFH features matched by
RANSAC for the coarse pose (the sides are turned over, so no initial guess exists), then
point-to-plane ICP on the overlap band. Each further side is registered to the growing
model. Sides with their own metric scale (markers or ball in each reconstruction) are
required: registration is rigid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from agg_core.morphology3d import Morphology3D, morphology_of_mesh, poisson_mesh

__all__ = ["ParticleModel", "ParticleModelConfig", "build_particle_model", "mutual_feature_matches", "register_side"]


@dataclass(frozen=True)
class ParticleModelConfig:
    voxel_m: float = 0.002               # registration works on clouds thinned to this
    poisson_depth: int = 8
    min_fitness: float = 0.3             # share of a side's points with a partner after ICP
    ransac_iterations: int = 100_000
    # RANSAC runs (seeds seed, seed + 1, ...), each refined by ICP; the highest ICP fitness
    # wins. A rock's sides can match a turned copy of themselves (a near-symmetric rock): one
    # run landed on such a pose for 2 of 6 sampling seeds (fitness 0.43-0.55 against 0.84,
    # volume +3 to +11%), which the ICP fitness tells apart
    registration_runs: int = 4
    seed: int = 0


@dataclass
class ParticleModel:
    ok: bool
    message: str
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), int))
    morphology: Morphology3D | None = None
    transforms: list[np.ndarray] = field(default_factory=list)      # side -> model frame
    fitness: list[float] = field(default_factory=list)
    rmse_m: list[float] = field(default_factory=list)
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _prepared(xyz: np.ndarray, voxel: float):
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, float))).voxel_down_sample(voxel)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * 3, max_nn=30))
    features = o3d.pipelines.registration.compute_fpfh_feature(
        cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * 6, max_nn=100))
    return cloud, features


def mutual_feature_matches(source_features: np.ndarray, target_features: np.ndarray) -> np.ndarray:
    """(K, 2) index pairs (source, target) that are each other's nearest neighbour in
    feature space. What Open3D's feature-matching RANSAC does with mutual_filter, computed
    here single-threaded (scipy): that call's parallel feature search crashed a process
    with SIGSEGV now and then (isl-org/Open3D#3003); the RANSAC below gets the pairs ready."""
    from scipy.spatial import cKDTree

    forward = cKDTree(target_features).query(source_features)[1]
    backward = cKDTree(source_features).query(target_features)[1]
    source_index = np.arange(len(source_features))
    mutual = backward[forward] == source_index
    return np.stack([source_index[mutual], forward[mutual]], axis=1).astype(np.int32)


def register_side(side: np.ndarray, model: np.ndarray, config: ParticleModelConfig = ParticleModelConfig()):
    """(4, 4) transform of `side` onto `model`, ICP fitness, inlier RMSE (m)."""
    registration = o3d.pipelines.registration
    source, source_features = _prepared(side, config.voxel_m)
    target, target_features = _prepared(model, config.voxel_m)
    distance = config.voxel_m * 2.5
    matches = o3d.utility.Vector2iVector(
        mutual_feature_matches(np.asarray(source_features.data).T, np.asarray(target_features.data).T))
    best = None
    for run in range(max(config.registration_runs, 1)):
        o3d.utility.random.seed(config.seed + run)
        coarse = registration.registration_ransac_based_on_correspondence(
            source, target, matches, distance, registration.TransformationEstimationPointToPoint(False), 3,
            [registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
             registration.CorrespondenceCheckerBasedOnDistance(distance)],
            registration.RANSACConvergenceCriteria(config.ransac_iterations, 0.999))
        fine = registration.registration_icp(source, target, config.voxel_m * 1.5, coarse.transformation,
                                             registration.TransformationEstimationPointToPlane(),
                                             registration.ICPConvergenceCriteria(max_iteration=60))
        if best is None or (fine.fitness, -fine.inlier_rmse) > (best.fitness, -best.inlier_rmse):
            best = fine
    return np.asarray(best.transformation), float(best.fitness), float(best.inlier_rmse)


def build_particle_model(sides: list[np.ndarray], config: ParticleModelConfig = ParticleModelConfig()) -> ParticleModel:
    """One closed, measured mesh from two or more metric side clouds (N_i, 3) in m."""
    if len(sides) < 2:
        return ParticleModel(False, f"{len(sides)} side(s): a complete model needs at least two (the rock turned over)")
    for index, side in enumerate(sides):
        if len(side) < 100 or not np.isfinite(side).all():
            return ParticleModel(False, f"side {index}: {len(side)} points (finite ones needed, at least 100)")
    model = ParticleModel(True, "", transforms=[np.eye(4)], fitness=[1.0], rmse_m=[0.0])
    merged = np.asarray(sides[0], float)
    for index, side in enumerate(sides[1:], start=1):
        transform, fitness, rmse = register_side(side, merged, config)
        model.transforms.append(transform)
        model.fitness.append(fitness)
        model.rmse_m.append(rmse)
        if fitness < config.min_fitness:
            model.ok = False
            model.message = (f"side {index} did not register to the model (ICP fitness {fitness:.2f} < "
                             f"{config.min_fitness}): too little overlap between the sides")
            return model
        moved = np.asarray(side, float) @ transform[:3, :3].T + transform[:3, 3]
        merged = np.concatenate([merged, moved])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(merged)).voxel_down_sample(config.voxel_m / 2)
    model.points = np.asarray(cloud.points)
    # an octree cube well beyond the rock (scale 1.5: Open3D's 1.1 lets elongated stitched
    # rocks touch the cube, which cuts the surface open); a deeper octree follows the
    # surface closer but can leave non-manifold edges where the sides overlap with a
    # registration residual: go coarser until the mesh is closed
    mesh = None
    for depth in range(config.poisson_depth, 4, -1):
        mesh = poisson_mesh(model.points, depth, scale=1.5)
        if mesh is not None:
            break
    if mesh is None:
        model.ok = False
        model.message = "Poisson meshing gave no closed surface (holes between the sides?)"
        return model
    model.vertices, model.faces = mesh
    model.morphology = morphology_of_mesh(*mesh)
    model.message = (f"{len(sides)} sides stitched (fitness {', '.join(f'{f:.2f}' for f in model.fitness[1:])}, "
                     f"RMSE {', '.join(f'{r * 1000:.2f} mm' for r in model.rmse_m[1:])}), closed mesh of "
                     f"{len(model.faces)} faces (Poisson depth {depth}), volume {model.morphology.volume_m3 * 1e6:.1f} cm^3")
    return model
