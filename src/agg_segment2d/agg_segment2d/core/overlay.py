"""Overlays for viewing segmentations: outlines drawn over the image."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["draw_outlines", "label_text"]


def draw_outlines(rgb: np.ndarray, masks: list[tuple[np.ndarray, tuple[int, int, int]]], *, thickness: int = 2) -> np.ndarray:
    """A copy of `rgb` with each (mask, colour) outlined."""
    out = np.ascontiguousarray(rgb).copy()
    for mask, colour in masks:
        if mask is None or not np.any(mask):
            continue
        contours, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, colour, thickness, lineType=cv2.LINE_AA)
    return out


def label_text(rgb: np.ndarray, lines: list[str], *, origin: tuple[int, int] = (8, 8), scale: float = 0.5) -> np.ndarray:
    """Lines of text, white on a dark band, at the top left (in place and returned)."""
    height = int(22 * scale / 0.5)
    for index, line in enumerate(lines):
        y = origin[1] + (index + 1) * height
        (w, h), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        cv2.rectangle(rgb, (origin[0] - 3, y - h - 5), (origin[0] + w + 3, y + 5), (20, 20, 20), -1)
        cv2.putText(rgb, line, (origin[0], y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return rgb
