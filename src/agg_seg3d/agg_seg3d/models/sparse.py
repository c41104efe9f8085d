"""Submanifold sparse 3D convolution in plain torch: the backbone operations of PointGroup
(Graham et al.'s SSC, as in spconv/MinkowskiEngine) on the occupied voxels only.

Why by hand: spconv's CPU wheel installs here but its backward calls torch.cuda on this
CUDA build of torch without a driver, MinkowskiEngine's last release (2021) is a source build
for torch 1.x and torchsparse is not on PyPI. The operations are a few gathers and matmuls;
each gather has a backward of its own (`_Gather`), the rest is autograd's.

A `VoxelHierarchy` holds the occupied voxels of one or more clouds (a batch index per voxel)
at every level of the U-Net (level l has voxels 2^l times the base size), each level's
3x3x3 neighbour table, and the parent of every voxel one level up. The layers take
features (N_l, C) and that table.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["SparseDown", "SparseResBlock", "SparseUp", "SubMConv3d", "VoxelHierarchy", "voxelise"]

_OFFSETS_3 = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], np.int64)
_OFFSETS_2 = np.array([(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)], np.int64)


def _keys(coords: np.ndarray, extent: np.ndarray) -> np.ndarray:
    """One int64 per (batch, x, y, z) voxel; coordinates shifted to be >= 1 so that every
    neighbour offset stays inside the packed range."""
    b, x, y, z = (coords[:, i] for i in range(4))
    return ((b * extent[0] + x) * extent[1] + y) * extent[2] + z


def voxelise(xyz: np.ndarray, voxel_m: float, batch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(coords (V, 4) int64 [batch, i, j, k], point_to_voxel (N,)) of the occupied voxels."""
    grid = np.floor(np.asarray(xyz, float) / voxel_m).astype(np.int64)
    batch = np.zeros(len(grid), np.int64) if batch is None else np.asarray(batch, np.int64)
    return unique_rows(np.c_[batch, grid])


def unique_rows(coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(coords, axis=0, return_inverse=True) of integer (N, 4) rows, the same rows
    in the same (lexicographic) order, by packing each row into one int64 first: unique over
    rows sorts them as opaque bytes and took a sixth of a pile's segmentation."""
    coords = np.asarray(coords, np.int64)
    if not len(coords):
        return coords.reshape(0, coords.shape[1] if coords.ndim == 2 else 4), np.zeros(0, np.int64)
    shifted = coords - coords.min(axis=0)          # a pile spans far fewer than 2^15 voxels a side
    extent = shifted.max(axis=0) + 1
    keys = shifted[:, 0]
    for axis in range(1, coords.shape[1]):
        keys = keys * extent[axis] + shifted[:, axis]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return coords[first], inverse.reshape(-1)


class VoxelHierarchy:
    """Neighbour tables and parent links of a voxel set at `levels` resolutions."""

    def __init__(self, coords: np.ndarray, levels: int):
        coords = np.asarray(coords, np.int64)
        self.coords: list[np.ndarray] = []
        self.neighbours: list[torch.Tensor] = []       # (N_l, 27), N_l where the neighbour is empty
        self.parent: list[torch.Tensor] = []           # (N_l,) index into level l+1
        self.child_slot: list[torch.Tensor] = []       # (N_l,) which of the 8 children of its parent
        self.children: list[torch.Tensor] = []         # (N_{l+1}, 8), N_l where the child is empty
        # the inverse tables of those gathers (see _Gather)
        self.neighbours_inverse: list[torch.Tensor] = []
        self.children_inverse: list[torch.Tensor] = []
        self.spread_index: list[torch.Tensor] = []
        self.spread_inverse: list[torch.Tensor] = []
        level_coords = coords
        for level in range(levels):
            self.coords.append(level_coords)
            neighbours = _lookup(level_coords, level_coords, _OFFSETS_3)
            self.neighbours.append(torch.from_numpy(neighbours))
            # j reads i through offset k exactly when i reads j through the opposite offset
            opposite = neighbours[:, ::-1]
            slots = np.arange(27)
            self.neighbours_inverse.append(torch.from_numpy(
                np.where(opposite < len(level_coords), opposite * 27 + slots, len(level_coords) * 27)))
            if level == levels - 1:
                break
            coarse_xyz = np.floor_divide(level_coords[:, 1:], 2)
            coarse, parent = unique_rows(np.c_[level_coords[:, :1], coarse_xyz])
            slot_xyz = level_coords[:, 1:] - 2 * coarse_xyz
            slot = slot_xyz[:, 0] * 4 + slot_xyz[:, 1] * 2 + slot_xyz[:, 2]
            children = np.full((len(coarse), 8), len(level_coords), np.int64)
            children[parent, slot] = np.arange(len(level_coords))
            self.parent.append(torch.from_numpy(parent))
            self.child_slot.append(torch.from_numpy(slot))
            self.children.append(torch.from_numpy(children))
            self.children_inverse.append(torch.from_numpy((parent * 8 + slot)[:, None]))
            self.spread_index.append(torch.from_numpy((parent * 8 + slot)[:, None]))
            self.spread_inverse.append(torch.from_numpy(children.reshape(-1, 1)))
            level_coords = coarse

    @property
    def levels(self) -> int:
        return len(self.coords)

    def size(self, level: int) -> int:
        return len(self.coords[level])


def _lookup(queries: np.ndarray, table: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """For each query voxel and offset, the index of `query + offset` in `table` (len(table) if
    absent), by binary search in the sorted packed keys."""
    low = np.minimum(queries.min(axis=0), table.min(axis=0))
    shift = np.r_[0, 1 - low[1:] + 1]
    extent = np.maximum(queries.max(axis=0), table.max(axis=0)) + shift + 2
    extent = extent[1:]
    table_keys = _keys(table + shift, extent)
    order = np.argsort(table_keys, kind="stable")
    sorted_keys = table_keys[order]
    result = np.empty((len(queries), len(offsets)), np.int64)
    for index, offset in enumerate(offsets):
        keys = _keys(queries + shift + np.r_[0, offset], extent)
        position = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
        found = sorted_keys[position] == keys
        result[:, index] = np.where(found, order[position], len(table))
    return result


class _Gather(torch.autograd.Function):
    """features[index] (index == len(features): zeros), whose backward is a gather too.

    autograd's own backward of an index is a scatter-add (index_put with accumulate), which
    took 60% of a training step on the CPU; every gather here has a known inverse table
    (`inverse[j, k]`: the flat output row that read row j through its k-th slot, or the
    sentinel R*K), so the gradient is gathered and summed instead."""

    @staticmethod
    def forward(ctx, features, index, inverse):
        ctx.save_for_backward(inverse)
        ctx.output_rows = index.numel()
        padded = torch.cat([features, features.new_zeros(1, features.shape[1])])
        return padded[index]

    @staticmethod
    def backward(ctx, grad):
        (inverse,) = ctx.saved_tensors
        flat = grad.reshape(ctx.output_rows, -1)
        padded = torch.cat([flat, flat.new_zeros(1, flat.shape[1])])
        return padded[inverse].sum(1), None, None


def _gather_rows(features: torch.Tensor, index: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
    return _Gather.apply(features, index, inverse)


class SubMConv3d(nn.Module):
    """3x3x3 submanifold convolution: outputs only at occupied voxels, inputs only from them."""

    def __init__(self, in_channels: int, out_channels: int, bias: bool = False):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(27 * in_channels, out_channels))
        nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))
        self.bias = nn.Parameter(torch.zeros(out_channels)) if bias else None

    def forward(self, features: torch.Tensor, neighbours: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
        gathered = _gather_rows(features, neighbours, inverse).reshape(len(features), -1)
        out = gathered @ self.weight
        return out if self.bias is None else out + self.bias


class SparseResBlock(nn.Module):
    """BN-ReLU-SubMConv twice with an identity (or 1x1) shortcut, as in PointGroup's backbone."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.norm1 = nn.BatchNorm1d(in_channels)
        self.conv1 = SubMConv3d(in_channels, out_channels)
        self.norm2 = nn.BatchNorm1d(out_channels)
        self.conv2 = SubMConv3d(out_channels, out_channels)
        self.shortcut = nn.Identity() if in_channels == out_channels else nn.Linear(in_channels, out_channels, bias=False)

    def forward(self, features: torch.Tensor, neighbours: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
        out = self.conv1(torch.relu(self.norm1(features)), neighbours, inverse)
        out = self.conv2(torch.relu(self.norm2(out)), neighbours, inverse)
        return out + self.shortcut(features)


class SparseDown(nn.Module):
    """2x2x2 stride-2 convolution from level l to l+1 (BN-ReLU first)."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.norm = nn.BatchNorm1d(in_channels)
        self.weight = nn.Parameter(torch.empty(8 * in_channels, out_channels))
        nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))

    def forward(self, features: torch.Tensor, children: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
        features = torch.relu(self.norm(features))
        return _gather_rows(features, children, inverse).reshape(len(children), -1) @ self.weight


class SparseUp(nn.Module):
    """Transposed 2x2x2 convolution from level l+1 back onto the voxels of level l."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.out_channels = out_channels
        self.norm = nn.BatchNorm1d(in_channels)
        self.weight = nn.Parameter(torch.empty(in_channels, 8 * out_channels))
        nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))

    def forward(self, features: torch.Tensor, index: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
        """index, inverse: the hierarchy's spread_index / spread_inverse of that level."""
        spread = (torch.relu(self.norm(features)) @ self.weight).reshape(len(features) * 8, self.out_channels)
        return _gather_rows(spread, index, inverse).reshape(len(index), self.out_channels)
