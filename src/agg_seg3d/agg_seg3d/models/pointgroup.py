"""PointGroup for stockpile clouds (seed ch. 8; Jiang et al., CVPR 2020), customised as the
seed does: coordinates only (rock colour varies too much to help), a sparse-convolution
U-Net backbone, a per-point offset towards the instance centre, breadth-first clustering
within a radius on the shifted (Q) and the original (P) coordinates, a ScoreNet (a second,
small sparse U-Net over each proposal) ranking the proposals, and 3D non-maximum
suppression.

One change from the seed: it removed PointGroup's semantic branch because its clouds held
only rocks; our scans (and users' LiDAR scans) keep the ground, so a one-logit rock/ground
branch stays. The network works on voxels (`voxel_m`); points take their voxel's label.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import numpy as np
import torch
from agg_core.cloudprep import ground_plane
from agg_core.training import float_state, half_state, read_saved_model
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from torch import nn

from agg_seg3d.models.sparse import SparseDown, SparseResBlock, SparseUp, SubMConv3d, VoxelHierarchy, voxelise

__all__ = ["PointGroupConfig", "PointGroupNet", "PointGroupSegmenter", "VoxelScene", "build_pointgroup",
           "cluster_by_radius", "cluster_by_radius_levels", "distinct_proposals", "grow_orphans", "load_pointgroup",
           "non_maximum_suppression", "outvoted_points_relabelled", "proposal_iou_targets", "save_pointgroup",
           "settle_ground_contact"]

#: settings of the network itself, kept in the weights file; the others only decode its
#: output, their defaults are the values chosen on the validation piles (docs/notebook.md)
ARCHITECTURE_FIELDS = ("voxel_m", "widths", "score_widths")
INPUT_FEATURES = 4          # 1, and where the voxel's points lie inside it (x, y, z in voxel units)


@dataclass(frozen=True)
class PointGroupConfig:
    voxel_m: float = 0.015
    widths: tuple[int, ...] = (16, 32, 48, 64, 96)     # per U-Net level (voxels 1.5, 3, 6, 12, 24 cm)
    score_widths: tuple[int, ...] = (16, 32)
    # decoding: defaults chosen on the validation piles (data/piles_val; docs/notebook.md)
    cluster_radius_m: float = 0.02                     # breadth-first clustering radius (P and Q)
    min_cluster_voxels: int = 8
    min_shifted_neighbours: int = 5                    # > 1: core points only grow Q clusters (DBSCAN)
    extra_shifted_radii_m: tuple[float, ...] = (0.015, 0.03)   # more Q proposals (ScoreNet + NMS choose)
    extra_shifted_neighbours: tuple[int, ...] = (8,)   # more Q proposals: every radius at these core sizes too
    max_original_cluster_voxels: int = 4000            # larger P clusters are many rocks joined
    foreground_threshold: float = 0.5
    score_threshold: float = 0.09
    nms_iou: float = 0.3
    duplicate_iou: float = 0.95                        # proposals this alike are scored once (speed)
    min_instance_points: int = 30
    body_radius_m: float = 0.0                         # > 0: keep each rock's largest connected part
    fill_radius_m: float = 0.04                        # > 0: unassigned rock voxels join the nearest rock (Q)
    refine_neighbours: int = 8                         # > 0: border points choose their rock (0: voxel labels)
    grow_radius_m: float = 0.03                        # > 0: left-over rock voxels grow onto touching rocks
    grow_max_gap: float = 2.0                          # ... if shifted within this many rock radii of its centre
    lift_radius_m: float = 0.02                        # > 0: points standing off the ground join the rock this near
    lift_noise_sigmas: float = 3.0                     # ... standing off = this many ground-noise sigmas above the plane
    # > 0: rock points within this many ground-noise sigmas of the plane go to the ground
    ground_band_sigmas: float = 3.0
    vote_neighbours: int = 4                           # > 0: a rock point outvoted by its nearest points takes their rock
    # > 1: rock scores and offsets averaged over this many turns of the cloud about z (chosen
    # on the validation piles). Turns of a third are not grid-aligned, so the voxels themselves
    # differ from pass to pass and each pass errs differently
    test_time_turns: int = 3


DECODING_FIELDS = tuple(f.name for f in fields(PointGroupConfig) if f.name not in ARCHITECTURE_FIELDS)


@dataclass
class VoxelScene:
    """A cloud voxelised for the network: voxel coordinates and features, the mean point
    of each voxel, and every point's voxel."""
    coords: np.ndarray            # (V, 4) batch, i, j, k
    features: np.ndarray          # (V, INPUT_FEATURES) float32
    position: np.ndarray          # (V, 3) mean of the voxel's points, m
    point_voxel: np.ndarray       # (N,) voxel of each point

    @classmethod
    def from_points(cls, xyz: np.ndarray, voxel_m: float) -> VoxelScene:
        xyz = np.asarray(xyz, np.float64)
        coords, point_voxel = voxelise(xyz, voxel_m)
        count = np.bincount(point_voxel, minlength=len(coords)).astype(np.float64)
        position = np.stack([np.bincount(point_voxel, xyz[:, axis], len(coords)) for axis in range(3)], 1) / count[:, None]
        inside = position / voxel_m - coords[:, 1:] - 0.5
        features = np.c_[np.ones(len(coords)), inside].astype(np.float32)
        return cls(coords, features, position, point_voxel)

    def voxel_labels(self, point_labels: np.ndarray) -> np.ndarray:
        """Majority point label of each voxel."""
        point_labels = np.asarray(point_labels, np.int64)
        width = int(point_labels.max()) + 1 if len(point_labels) else 1
        pairs, counts = np.unique(self.point_voxel * width + point_labels, return_counts=True)
        voxel, label = pairs // width, pairs % width
        order = np.lexsort((-counts, voxel))
        first = np.r_[True, voxel[order][1:] != voxel[order][:-1]]
        labels = np.zeros(len(self.coords), np.int64)
        labels[voxel[order][first]] = label[order][first]
        return labels


class ScoreNet(nn.Module):
    """A small sparse U-Net over each proposal's voxels (proposal = batch index), max-pooled
    to one objectness logit per proposal."""

    def __init__(self, in_channels: int, widths: tuple[int, ...]):
        super().__init__()
        self.stem = SubMConv3d(in_channels + 3, widths[0])
        self.encoders = nn.ModuleList([SparseResBlock(w, w) for w in widths])
        self.downs = nn.ModuleList([SparseDown(widths[i], widths[i + 1]) for i in range(len(widths) - 1)])
        self.ups = nn.ModuleList([SparseUp(widths[i + 1], widths[i]) for i in range(len(widths) - 1)])
        self.decoders = nn.ModuleList([SparseResBlock(2 * widths[i], widths[i]) for i in range(len(widths) - 1)])
        self.norm = nn.BatchNorm1d(widths[0])
        self.head = nn.Linear(widths[0], 1)

    def forward(self, features: torch.Tensor, hierarchy: VoxelHierarchy, proposal: torch.Tensor, count: int):
        x = _unet(self, self.stem(features, hierarchy.neighbours[0], hierarchy.neighbours_inverse[0]), hierarchy)
        x = torch.relu(self.norm(x))
        pooled = x.new_full((count, x.shape[1]), -1e4).scatter_reduce(
            0, proposal[:, None].expand_as(x), x, reduce="amax", include_self=True)
        return self.head(pooled).squeeze(1)


def _unet(net, x: torch.Tensor, hierarchy: VoxelHierarchy) -> torch.Tensor:
    h = hierarchy
    skips = []
    for level, encoder in enumerate(net.encoders):
        x = encoder(x, h.neighbours[level], h.neighbours_inverse[level])
        if level < len(net.downs):
            skips.append(x)
            x = net.downs[level](x, h.children[level], h.children_inverse[level])
    for level in reversed(range(len(net.ups))):
        x = net.ups[level](x, h.spread_index[level], h.spread_inverse[level])
        x = net.decoders[level](torch.cat([skips[level], x], 1), h.neighbours[level], h.neighbours_inverse[level])
    return x


class PointGroupNet(nn.Module):
    def __init__(self, config: PointGroupConfig):
        super().__init__()
        widths = config.widths
        self.config = config
        self.stem = SubMConv3d(INPUT_FEATURES, widths[0])
        self.encoders = nn.ModuleList([SparseResBlock(w, w) for w in widths])
        self.downs = nn.ModuleList([SparseDown(widths[i], widths[i + 1]) for i in range(len(widths) - 1)])
        self.ups = nn.ModuleList([SparseUp(widths[i + 1], widths[i]) for i in range(len(widths) - 1)])
        self.decoders = nn.ModuleList([SparseResBlock(2 * widths[i], widths[i]) for i in range(len(widths) - 1)])
        self.norm = nn.BatchNorm1d(widths[0])
        self.foreground = nn.Sequential(nn.Linear(widths[0], widths[0]), nn.BatchNorm1d(widths[0]), nn.ReLU(),
                                        nn.Linear(widths[0], 1))
        self.offset = nn.Sequential(nn.Linear(widths[0], widths[0]), nn.BatchNorm1d(widths[0]), nn.ReLU(),
                                    nn.Linear(widths[0], 3))
        self.score_net = ScoreNet(widths[0], config.score_widths)

    def forward(self, features: torch.Tensor, hierarchy: VoxelHierarchy):
        """(voxel features, rock logit (V,), offset to the instance centre (V, 3) in m)."""
        x = _unet(self, self.stem(features, hierarchy.neighbours[0], hierarchy.neighbours_inverse[0]), hierarchy)
        x = torch.relu(self.norm(x))
        return x, self.foreground(x).squeeze(1), self.offset(x)

    def score(self, voxel_features: torch.Tensor, scene: VoxelScene, proposals: list[np.ndarray]) -> torch.Tensor:
        """Objectness logit of each proposal (an array of voxel indices)."""
        members = np.concatenate(proposals)
        proposal = np.repeat(np.arange(len(proposals)), [len(p) for p in proposals])
        coords = np.c_[proposal, scene.coords[members, 1:]]
        centres = np.stack([scene.position[p].mean(axis=0) for p in proposals])
        relative = (scene.position[members] - centres[proposal]) / 0.1
        hierarchy = VoxelHierarchy(coords, len(self.config.score_widths))
        features = torch.cat([voxel_features[torch.from_numpy(members)],
                              torch.from_numpy(relative.astype(np.float32)).to(voxel_features.device)], 1)
        return self.score_net(features, hierarchy, torch.from_numpy(proposal).to(voxel_features.device), len(proposals))


def build_pointgroup(config: PointGroupConfig = PointGroupConfig(), *, seed: int = 0) -> PointGroupNet:
    torch.manual_seed(seed)
    return PointGroupNet(config)


def hierarchy_for(scene: VoxelScene, config: PointGroupConfig) -> VoxelHierarchy:
    return VoxelHierarchy(scene.coords, len(config.widths))


def cluster_by_radius(points: np.ndarray, radius: float, min_size: int, max_size: int | None = None, *,
                      min_neighbours: int = 1) -> list[np.ndarray]:
    """Breadth-first clustering: the connected components of the graph joining points closer
    than `radius` (PointGroup's BFS), kept when min_size..max_size long. With
    `min_neighbours` > 1 only points with that many neighbours within the radius grow a
    cluster (DBSCAN's core points; the rest join their nearest core point or none): in a
    pile the shifted points of touching rocks are joined by thin bridges of badly shifted
    ones, which a plain BFS follows. scipy's KD-tree and connected components do the work."""
    return cluster_by_radius_levels(points, radius, min_size, max_size, neighbour_levels=(min_neighbours,))


def cluster_by_radius_levels(points: np.ndarray, radius: float, min_size: int, max_size: int | None = None, *,
                             neighbour_levels: tuple[int, ...] = (1,)) -> list[np.ndarray]:
    """`cluster_by_radius` at several core sizes, the clusters of all in one list: the
    radius graph (the costly part in the dense shifted space) is built once."""
    if len(points) < max(min_size, 1):
        return []
    tree = cKDTree(points)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    neighbours = 1 + np.bincount(pairs.ravel(), minlength=len(points))      # itself included
    clusters = []
    for min_neighbours in dict.fromkeys(neighbour_levels):
        is_core = neighbours >= min_neighbours
        core = np.nonzero(is_core)[0]
        if len(core) == 0:
            continue
        index = np.full(len(points), -1)
        index[core] = np.arange(len(core))
        linked = pairs[is_core[pairs[:, 0]] & is_core[pairs[:, 1]]]
        graph = coo_matrix((np.ones(len(linked), np.int8), (index[linked[:, 0]], index[linked[:, 1]])),
                           shape=(len(core), len(core)))
        count, core_component = connected_components(graph, directed=False)
        component = np.full(len(points), -1)
        component[core] = core_component
        if len(core) < len(points):
            rest = np.nonzero(~is_core)[0]
            distance, nearest = cKDTree(points[core]).query(points[rest], distance_upper_bound=radius)
            reached = np.isfinite(distance)
            component[rest[reached]] = core_component[nearest[reached]]
        members = np.nonzero(component >= 0)[0]
        order = members[np.argsort(component[members], kind="stable")]
        groups = np.split(order, np.cumsum(np.bincount(component[members], minlength=count))[:-1])
        clusters += [g for g in groups if len(g) >= min_size and (max_size is None or len(g) <= max_size)]
    return clusters


def propose(position: np.ndarray, offset: np.ndarray, rock: np.ndarray, config: PointGroupConfig) -> list[np.ndarray]:
    """Proposals (voxel index arrays) from the rock voxels clustered on Q = P + offset and on P."""
    candidates = np.nonzero(rock)[0]
    shifted = []
    levels = (config.min_shifted_neighbours, *config.extra_shifted_neighbours)
    for radius in (config.cluster_radius_m, *config.extra_shifted_radii_m):
        shifted += cluster_by_radius_levels(position[candidates] + offset[candidates], radius,
                                            config.min_cluster_voxels, neighbour_levels=levels)
    original = cluster_by_radius(position[candidates], config.cluster_radius_m, config.min_cluster_voxels,
                                 config.max_original_cluster_voxels)
    return [candidates[g] for g in shifted + original]


def _incidence(proposals: list[np.ndarray], voxels: int) -> csr_matrix:
    rows = np.repeat(np.arange(len(proposals)), [len(p) for p in proposals])
    return csr_matrix((np.ones(len(rows), np.float32), (rows, np.concatenate(proposals))), shape=(len(proposals), voxels))


def proposal_iou_targets(proposals: list[np.ndarray], voxel_instance: np.ndarray) -> np.ndarray:
    """Each proposal's voxel IoU with the ground-truth instance it overlaps most."""
    if not proposals:
        return np.zeros(0)
    ids, truth = np.unique(voxel_instance, return_inverse=True)
    truth_matrix = csr_matrix((np.ones(len(truth), np.float32), (truth, np.arange(len(truth)))),
                              shape=(len(ids), len(truth)))
    truth_matrix = truth_matrix[ids > 0]
    if truth_matrix.shape[0] == 0:
        return np.zeros(len(proposals))
    incidence = _incidence(proposals, len(voxel_instance))
    intersection = (incidence @ truth_matrix.T).toarray()
    sizes = np.asarray(incidence.sum(axis=1)).ravel()[:, None]
    truth_sizes = np.asarray(truth_matrix.sum(axis=1)).ravel()[None, :]
    return (intersection / np.maximum(sizes + truth_sizes - intersection, 1)).max(axis=1)


def _proposal_overlap(proposals: list[np.ndarray], voxels: int) -> np.ndarray:
    incidence = _incidence(proposals, voxels)
    intersection = (incidence @ incidence.T).toarray()
    sizes = np.diag(intersection)
    return intersection / np.maximum(sizes[:, None] + sizes[None, :] - intersection, 1)


def distinct_proposals(proposals: list[np.ndarray], voxels: int, iou: float) -> list[np.ndarray]:
    """The proposals less alike than `iou` to an earlier one: the radii and core sizes often
    find the same rock; scoring each copy would double the ScoreNet's work for nothing."""
    if len(proposals) < 2 or iou >= 1:
        return proposals
    overlap = _proposal_overlap(proposals, voxels)
    kept: list[int] = []
    for index in range(len(proposals)):
        if not kept or overlap[index, kept].max() < iou:
            kept.append(index)
    return [proposals[i] for i in kept]


def non_maximum_suppression(proposals: list[np.ndarray], scores: np.ndarray, voxels: int, iou: float) -> list[int]:
    """Greedy 3D NMS on voxel-set IoU: highest score first, drop proposals overlapping a kept one."""
    if not proposals:
        return []
    overlap = _proposal_overlap(proposals, voxels)
    kept: list[int] = []
    suppressed = np.zeros(len(proposals), bool)
    for index in np.argsort(-scores, kind="stable"):
        if suppressed[index]:
            continue
        kept.append(int(index))
        suppressed |= overlap[index] > iou
    return kept


class PointGroupSegmenter:
    """`segment(xyz) -> labels` (0 ground or unassigned, 1..N rocks), the interface of the
    geometric baseline; `instances(xyz)` also gives the scores."""

    name = "pointgroup"

    def __init__(self, weights, *, device: str | None = None, **decoding):
        """decoding: PointGroupConfig decoding fields to override (None: keep)."""
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.model, config, self.metadata = load_pointgroup(weights, device=self.device)
        unknown = set(decoding) - set(DECODING_FIELDS)
        if unknown:
            raise ValueError(f"not decoding settings: {', '.join(sorted(unknown))} (choose {', '.join(DECODING_FIELDS)})")
        self.config = replace(config, **{k: v for k, v in decoding.items() if v is not None})
        if not 1 <= self.config.test_time_turns <= 8:
            raise ValueError(f"test_time_turns {self.config.test_time_turns}: must lie in 1..8")
        self.model.config = self.config

    @torch.inference_mode()
    def instances(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(per-point labels, score of each label 1..N)."""
        config = self.config
        xyz = np.asarray(xyz, np.float64)
        labels = np.zeros(len(xyz), np.int64)
        if len(xyz) < config.min_instance_points:
            return labels, np.zeros(0)
        scene = VoxelScene.from_points(xyz, config.voxel_m)
        features, rock_probability, offset_np = self._network_outputs(xyz, scene)
        rock = rock_probability > config.foreground_threshold
        proposals = distinct_proposals(propose(scene.position, offset_np, rock, config), len(scene.coords),
                                       config.duplicate_iou)
        if not proposals:
            return labels, np.zeros(0)
        scores = torch.sigmoid(self.model.score(features, scene, proposals)).cpu().numpy()
        kept = [i for i in non_maximum_suppression(proposals, scores, len(scene.coords), config.nms_iou)
                if scores[i] >= config.score_threshold]
        voxel_label = np.zeros(len(scene.coords), np.int64)
        kept_scores = []
        points_per_voxel = np.bincount(scene.point_voxel, minlength=len(scene.coords))
        for index in kept:        # highest score first: a voxel keeps the best proposal holding it
            free = proposals[index][voxel_label[proposals[index]] == 0]
            if config.body_radius_m > 0 and len(free) > 1:
                # stray voxels (badly shifted ones clustered with another rock's centre) would
                # stretch the rock's box; its body is the largest connected part
                parts = cluster_by_radius(scene.position[free], config.body_radius_m, 1)
                free = free[max(parts, key=len)] if parts else free
            if points_per_voxel[free].sum() < config.min_instance_points:
                continue
            kept_scores.append(scores[index])
            voxel_label[free] = len(kept_scores)
        if config.fill_radius_m > 0 and kept_scores:
            # rock voxels no kept proposal holds join the rock whose shifted voxels are
            # nearest to their own shifted position, when one is that close
            shifted = scene.position + offset_np
            assigned, orphans = np.nonzero(voxel_label > 0)[0], np.nonzero(rock & (voxel_label == 0))[0]
            if len(orphans):
                distance, nearest = cKDTree(shifted[assigned]).query(shifted[orphans],
                                                                     distance_upper_bound=config.fill_radius_m)
                close = np.isfinite(distance)
                voxel_label[orphans[close]] = voxel_label[assigned[nearest[close]]]
        if config.grow_radius_m > 0 and kept_scores:
            voxel_label = grow_orphans(scene.position, scene.position + offset_np, rock, voxel_label,
                                       config.grow_radius_m, config.grow_max_gap)
        labels = voxel_label[scene.point_voxel]
        if config.refine_neighbours > 0 and kept_scores:
            labels = _refine_points(xyz, labels, scene, voxel_label, offset_np, config.refine_neighbours)
        if (config.lift_radius_m > 0 or config.ground_band_sigmas > 0) and kept_scores:
            labels = settle_ground_contact(xyz, labels, ~rock[scene.point_voxel], config.lift_radius_m,
                                           config.lift_noise_sigmas, band_sigmas=config.ground_band_sigmas)
        if config.vote_neighbours > 0 and kept_scores:
            labels = outvoted_points_relabelled(xyz, labels, config.vote_neighbours)
        return labels, np.asarray(kept_scores, np.float64)

    def segment(self, xyz: np.ndarray) -> np.ndarray:
        return self.instances(xyz)[0]

    def _network_outputs(self, xyz: np.ndarray, scene: VoxelScene) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
        """(voxel features for the ScoreNet, rock probability (V,), offset (V, 3) m) of the
        scene; with test_time_turns > 1 the probability and offsets are averaged over the cloud
        turned about the vertical (the convolutions are not rotation invariant, so each turn
        errs differently; quarter turns map the voxel grid onto itself), each turn's offsets
        turned back and carried to the scene's voxels through the points."""
        config = self.config
        features, rock_logit, offset = self.model(torch.from_numpy(scene.features).to(self.device),
                                                  hierarchy_for(scene, config))
        probability = torch.sigmoid(rock_logit).double().cpu().numpy()
        offset_np = offset.double().cpu().numpy()
        turns = int(config.test_time_turns)
        if turns == 1:
            return features, probability, offset_np
        count = np.bincount(scene.point_voxel, minlength=len(scene.coords)).astype(np.float64)
        for turn in range(1, turns):
            angle = 2 * np.pi * turn / turns
            c, s = np.cos(angle), np.sin(angle)
            rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            turned = VoxelScene.from_points(xyz @ rotation.T, config.voxel_m)
            _, turned_logit, turned_offset = self.model(torch.from_numpy(turned.features).to(self.device),
                                                        hierarchy_for(turned, config))
            point_probability = torch.sigmoid(turned_logit).double().cpu().numpy()[turned.point_voxel]
            point_offset = turned_offset.double().cpu().numpy()[turned.point_voxel] @ rotation   # turned back
            probability += np.bincount(scene.point_voxel, point_probability, len(count)) / count
            offset_np += np.stack([np.bincount(scene.point_voxel, point_offset[:, axis], len(count))
                                   for axis in range(3)], 1) / count[:, None]
        return features, probability / turns, offset_np / turns


def grow_orphans(position: np.ndarray, shifted: np.ndarray, rock: np.ndarray, voxel_label: np.ndarray,
                 radius: float, max_gap: float, neighbours: int = 8, rounds: int = 20) -> np.ndarray:
    """Region growing of the rocks onto the rock voxels no proposal kept (a large rock's far
    parts, whose offsets fall short of its centre): an orphan touching labelled voxels
    (within `radius`, original coordinates) joins, among their rocks, the one whose shifted
    centre is nearest to its own shifted position in units of that rock's radius (RMS
    distance of its voxels from their mean), if within `max_gap` radii; repeated while the
    rocks grow."""
    voxel_label = voxel_label.copy()
    count = int(voxel_label.max()) + 1
    members = np.maximum(np.bincount(voxel_label, minlength=count), 1)[:, None]
    centres = np.stack([np.bincount(voxel_label, shifted[:, a], count) for a in range(3)], 1) / members
    means = np.stack([np.bincount(voxel_label, position[:, a], count) for a in range(3)], 1) / members
    spread = np.sqrt(np.bincount(voxel_label, ((position - means[voxel_label]) ** 2).sum(1), count) / members[:, 0])
    spread = np.maximum(spread, 1e-3)
    for _ in range(rounds):
        assigned, orphans = np.nonzero(voxel_label > 0)[0], np.nonzero(rock & (voxel_label == 0))[0]
        if not len(orphans) or not len(assigned):
            break
        k = min(neighbours, len(assigned))
        distance, nearest = cKDTree(position[assigned]).query(position[orphans], k=k, distance_upper_bound=radius)
        distance, nearest = distance.reshape(len(orphans), k), nearest.reshape(len(orphans), k)
        reached = np.isfinite(distance)
        candidates = np.where(reached, voxel_label[assigned[np.minimum(nearest, len(assigned) - 1)]], 0)
        gap = np.linalg.norm(shifted[orphans][:, None, :] - centres[candidates], axis=2) / spread[candidates]
        gap[~reached] = np.inf
        best = np.argmin(gap, axis=1)
        joins = gap[np.arange(len(orphans)), best] < max_gap
        if not joins.any():
            break
        voxel_label[orphans[joins]] = candidates[np.arange(len(orphans)), best][joins]
    return voxel_label


def settle_ground_contact(xyz: np.ndarray, labels: np.ndarray, ground: np.ndarray, radius: float,
                          sigmas: float, *, band_sigmas: float = 0.0) -> np.ndarray:
    """Points at the ground contact labelled by their height, not by their voxel. The lowest
    voxel layer holds the ground and the bottoms of the rocks standing on it: a voxel given to
    the ground takes the rock's bottom, one given to the rock takes ground points round it,
    and either way the rock's box is off at its bottom (the side the boxes miss most). The
    ground plane is fitted to the ground voxels' points, its noise is the plane inliers'
    robust spread; `radius` > 0: points of ground voxels standing `sigmas` noise above the
    plane join the nearest rock point within `radius`; `band_sigmas` > 0: rock points within
    that many noise of the plane go to the ground. Nothing changes where the ground plane is
    not under the cloud (a cloud whose ground was removed: the plane is then a rock face)."""
    candidates = np.nonzero(ground & (labels == 0))[0]
    rocks = np.nonzero(labels > 0)[0]
    if len(candidates) < 3 or not len(rocks):
        return labels
    reach = radius if radius > 0 else 0.02          # the plane's inlier band: the lift's default radius
    found = ground_plane(xyz[candidates], reach / 2)
    if found is None:
        return labels
    normal, d, _ = found
    height = xyz @ normal + d
    near_plane = np.abs(height[candidates]) < reach / 2
    if not near_plane.any() or np.mean(height < -reach / 2) > 0.1:
        return labels
    spread = 1.4826 * np.median(np.abs(height[candidates][near_plane] - np.median(height[candidates][near_plane])))
    settled = labels.copy()
    if radius > 0:
        off = candidates[height[candidates] > max(sigmas * spread, 1e-3)]   # 1 mm: a noiseless (simulated) ground
        if len(off):
            distance, nearest = cKDTree(xyz[rocks]).query(xyz[off], distance_upper_bound=radius)
            close = np.isfinite(distance)
            settled[off[close]] = labels[rocks[nearest[close]]]
    if band_sigmas > 0:
        settled[rocks[np.abs(height[rocks]) < max(band_sigmas * spread, 1e-3)]] = 0
    return settled


def outvoted_points_relabelled(xyz: np.ndarray, labels: np.ndarray, neighbours: int) -> np.ndarray:
    """A rock point whose own rock is outvoted among itself and its `neighbours` nearest
    points by another rock takes that rock (one pass, every point voting with the labels as
    they were). Border assignment leaves a few points of a rock inside its neighbour (two,
    typically), and each stretches the neighbour's box; ground points (0) are never taken
    from nor given."""
    rocks = np.nonzero(labels > 0)[0]
    if not len(rocks) or len(xyz) <= neighbours:
        return labels
    _, nearest = cKDTree(xyz).query(xyz[rocks], k=neighbours + 1)      # itself first
    votes = labels[nearest]
    own = (votes == labels[rocks][:, None]).sum(axis=1)
    best, best_count = np.zeros(len(rocks), np.int64), np.zeros(len(rocks), np.int64)
    for column in range(votes.shape[1]):
        candidate = votes[:, column]
        count = (votes == candidate[:, None]).sum(axis=1)
        better = (candidate > 0) & (count > best_count)
        best[better], best_count[better] = candidate[better], count[better]
    relabelled = labels.copy()
    outvoted = best_count > own
    relabelled[rocks[outvoted]] = best[outvoted]
    return relabelled


def _refine_points(xyz: np.ndarray, labels: np.ndarray, scene: VoxelScene, voxel_label: np.ndarray,
                   offset: np.ndarray, neighbours: int) -> np.ndarray:
    """Points rather than voxels at the rocks' borders: each point's offset interpolated
    (inverse distance) from its nearest voxels, and the point given to the rock, among those
    voxels' rocks, whose shifted centre is nearest to it shifted. A voxel straddling two
    rocks no longer gives both halves to one."""
    k = min(neighbours, len(scene.coords))
    distance, nearest = cKDTree(scene.position).query(xyz, k=k)
    distance, nearest = distance.reshape(len(xyz), k), nearest.reshape(len(xyz), k)
    weight = 1.0 / np.maximum(distance, 1e-4)
    weight /= weight.sum(axis=1, keepdims=True)
    shifted_points = xyz + np.einsum("nk,nkc->nc", weight, offset[nearest])
    count = int(voxel_label.max()) + 1
    shifted = scene.position + offset
    members = np.bincount(voxel_label, minlength=count)
    centres = np.stack([np.bincount(voxel_label, shifted[:, a], count) for a in range(3)], 1) / np.maximum(members, 1)[:, None]
    candidates = voxel_label[nearest]
    gap = np.linalg.norm(shifted_points[:, None, :] - centres[candidates], axis=2)
    gap[candidates == 0] = np.inf
    best = candidates[np.arange(len(xyz)), np.argmin(gap, axis=1)]
    refined = labels.copy()
    movable = (labels > 0) & np.isfinite(gap.min(axis=1))
    refined[movable] = best[movable]
    return refined


def save_pointgroup(path, model: PointGroupNet, config: PointGroupConfig, metadata: dict | None = None) -> None:
    state = half_state(model.state_dict())
    torch.save({"architecture": "pointgroup", "config": asdict(config), "state_dict": state,
                "metadata": metadata or {}}, path)


def load_pointgroup(path, *, device: str = "cpu") -> tuple[PointGroupNet, PointGroupConfig, dict]:
    """The network and its config: architecture from the file, decoding from the defaults."""
    checkpoint = read_saved_model(path, "pointgroup", device=device)
    settings = checkpoint["config"]
    config = PointGroupConfig(voxel_m=float(settings["voxel_m"]), widths=tuple(settings["widths"]),
                              score_widths=tuple(settings["score_widths"]))
    model = build_pointgroup(config)
    model.load_state_dict(float_state(checkpoint["state_dict"]))
    return model.to(device).eval(), config, checkpoint.get("metadata", {})
