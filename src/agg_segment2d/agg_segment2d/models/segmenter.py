"""Mask R-CNN behind the instance-segmenter interface, with tiling: an image larger than a
tile is cut into overlapping tiles, each segmented, and the instances merged (a rock seen
in two tiles is kept once, the higher-scoring copy; a copy cut by a tile edge loses to
one that is not)."""

from __future__ import annotations

import numpy as np
import torch

from agg_segment2d.core.instances import Instances
from agg_segment2d.models.maskrcnn import load_model

__all__ = ["MaskRCNNSegmenter", "tile_origins"]


def tile_origins(length: int, tile: int, overlap: int) -> list[int]:
    if length <= tile:
        return [0]
    step = max(1, tile - overlap)
    origins = list(range(0, length - tile + 1, step))
    if origins[-1] != length - tile:
        origins.append(length - tile)
    return origins


class MaskRCNNSegmenter:
    name = "maskrcnn"

    def __init__(self, weights, *, score_threshold: float = 0.7, tile_px: int = 768, overlap_px: int = 128,
                 mask_threshold: float = 0.5, merge_iou: float = 0.5, device: str | None = None):
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.model, self.config, self.metadata = load_model(weights, device=self.device)
        self.score_threshold, self.tile_px, self.overlap_px = score_threshold, tile_px, overlap_px
        self.mask_threshold, self.merge_iou = mask_threshold, merge_iou

    @torch.no_grad()
    def segment(self, rgb: np.ndarray) -> Instances:
        height, width = rgb.shape[:2]
        candidates = []      # (score, cut by a tile edge, full-size mask, class)
        for y in tile_origins(height, self.tile_px, self.overlap_px):
            for x in tile_origins(width, self.tile_px, self.overlap_px):
                tile = rgb[y:y + self.tile_px, x:x + self.tile_px]
                tensor = torch.from_numpy(np.ascontiguousarray(tile).transpose(2, 0, 1)).float().div(255).to(self.device)
                output = self.model([tensor])[0]
                keep = output["scores"] >= self.score_threshold
                for score, mask, kind in zip(output["scores"][keep].cpu().numpy(), output["masks"][keep, 0].cpu().numpy(),
                                             output["labels"][keep].cpu().numpy()):
                    binary = mask >= self.mask_threshold
                    if not binary.any():
                        continue
                    ys, xs = np.nonzero(binary)
                    th, tw = tile.shape[:2]
                    cut = ((xs.min() == 0 and x > 0) or (ys.min() == 0 and y > 0) or
                           (xs.max() == tw - 1 and x + tw < width) or (ys.max() == th - 1 and y + th < height))
                    full = np.zeros((height, width), bool)
                    full[y:y + th, x:x + tw] = binary
                    candidates.append((float(score), bool(cut), full, int(kind)))
        # whole before cut, then by score; a candidate overlapping a kept one is a duplicate
        candidates.sort(key=lambda c: (c[1], -c[0]))
        labels = np.zeros((height, width), np.int32)
        scores, classes = [], []
        for score, _cut, mask, kind in candidates:
            overlap = np.logical_and(mask, labels > 0).sum()
            if overlap > self.merge_iou * mask.sum():
                continue
            labels[mask & (labels == 0)] = len(scores) + 1
            scores.append(score)
            classes.append(kind)
        return Instances(labels, np.asarray(scores, float), np.asarray(classes, np.int64))
