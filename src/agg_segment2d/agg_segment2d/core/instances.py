"""Instance segmentation of stockpile photos: the interface every segmenter implements
(the watershed baseline now; the learned models behind the same interface)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

__all__ = ["BALL", "ROCK", "InstanceSegmenter", "Instances"]

ROCK, BALL = 1, 2


@dataclass
class Instances:
    labels: np.ndarray           # (H, W) int32: 0 no instance, 1..N
    scores: np.ndarray           # (N,) confidence of instance i + 1
    classes: np.ndarray = field(default=None)   # (N,) 1 rock, 2 calibration ball; None: all rocks

    def __post_init__(self):
        if self.classes is None:
            self.classes = np.ones(len(self.scores), np.int64)

    @property
    def count(self) -> int:
        return len(self.scores)

    def select(self, wanted: np.ndarray) -> Instances:
        """The instances where `wanted` (N,) bool is true, renumbered 1..M in their order."""
        keep = np.flatnonzero(np.asarray(wanted, bool))
        lookup = np.zeros(self.count + 1, np.int32)
        lookup[keep + 1] = np.arange(1, len(keep) + 1)
        return Instances(lookup[self.labels], self.scores[keep], self.classes[keep])

    def of_class(self, wanted: int) -> Instances:
        """The instances of one class, renumbered 1..M in their order."""
        return self.select(self.classes == wanted)

    def rocks(self) -> Instances:
        return self.of_class(ROCK)

    def masks(self) -> list[np.ndarray]:
        return [self.labels == i for i in range(1, self.count + 1)]


class InstanceSegmenter(Protocol):
    name: str

    def segment(self, rgb: np.ndarray) -> Instances:
        """Instances of an (H, W, 3) uint8 RGB image."""
