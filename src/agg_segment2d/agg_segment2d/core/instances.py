"""Instance segmentation of stockpile photos: the interface every segmenter implements
(the watershed baseline now; the learned models behind the same interface)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["InstanceSegmenter", "Instances"]


@dataclass
class Instances:
    labels: np.ndarray           # (H, W) int32: 0 no instance, 1..N
    scores: np.ndarray           # (N,) confidence of instance i + 1

    @property
    def count(self) -> int:
        return len(self.scores)

    def masks(self) -> list[np.ndarray]:
        return [self.labels == i for i in range(1, self.count + 1)]


class InstanceSegmenter(Protocol):
    name: str

    def segment(self, rgb: np.ndarray) -> Instances:
        """Instances of an (H, W, 3) uint8 RGB image."""
