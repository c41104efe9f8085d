"""Keyframes of an image stream for SfM: sharp images that moved enough since the last kept
one (seed ch. 6: overlapping, sharp photos taken walking around the object).

Sharpness is the variance of the Laplacian (OpenCV) relative to the median of the frames
kept so far, so it adapts to the scene's texture; motion is the median optical-flow
displacement (OpenCV pyramidal Lucas-Kanade on corners) over the image width.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["KeyframeConfig", "KeyframeSelector", "sharpness"]

WORK_WIDTH = 320          # images are compared at this width (speed)


@dataclass(frozen=True)
class KeyframeConfig:
    min_sharpness_ratio: float = 0.5     # of the median sharpness of the frames kept so far
    min_motion: float = 0.02             # median displacement / width since the last keyframe
    max_keyframes: int = 100


def _work_grey(rgb: np.ndarray) -> np.ndarray:
    scale = WORK_WIDTH / rgb.shape[1]
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    return cv2.resize(grey, (WORK_WIDTH, max(1, round(rgb.shape[0] * scale))), interpolation=cv2.INTER_AREA)


def sharpness(grey: np.ndarray) -> float:
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


class KeyframeSelector:
    def __init__(self, config: KeyframeConfig = KeyframeConfig()):
        self.config = config
        self.sharpness: list[float] = []
        self.last: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.sharpness)

    def offer(self, rgb: np.ndarray) -> tuple[bool, str]:
        """(kept, why not) for the next image of the stream."""
        if self.count >= self.config.max_keyframes:
            return False, f"{self.config.max_keyframes} keyframes already (max_keyframes)"
        grey = _work_grey(rgb)
        sharp = sharpness(grey)
        median = float(np.median(self.sharpness)) if self.sharpness else 0.0
        if self.count >= 3 and sharp < self.config.min_sharpness_ratio * median:
            return False, f"blurred (sharpness {sharp:.0f} < {self.config.min_sharpness_ratio} x median {median:.0f})"
        if self.last is not None and self.last.shape == grey.shape:
            motion = self._motion(self.last, grey)
            if motion is not None and motion < self.config.min_motion:
                return False, f"too little motion since the last keyframe ({motion:.3f} < {self.config.min_motion} of the width)"
        self.sharpness.append(sharp)
        self.last = grey
        return True, ""

    @staticmethod
    def _motion(previous: np.ndarray, current: np.ndarray) -> float | None:
        corners = cv2.goodFeaturesToTrack(previous, maxCorners=200, qualityLevel=0.01, minDistance=8)
        if corners is None or len(corners) < 10:
            return None                   # nothing to track: cannot tell, keep the frame
        moved, status, _ = cv2.calcOpticalFlowPyrLK(previous, current, corners, None)
        tracked = status.ravel() == 1
        if tracked.sum() < 0.3 * len(corners):
            return None                   # lost track: a large motion
        shift = np.linalg.norm((moved - corners).reshape(-1, 2)[tracked], axis=1)
        return float(np.median(shift)) / previous.shape[1]
