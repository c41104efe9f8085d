"""Metric scale and ground frame of an SfM model from the seed's field markers (ch. 10):
three coloured blocks (red, blue, yellow) with a black cross on top, set around the pile
not in a line, their blue-red and blue-yellow distances measured with a tape.

Each block's cross is found in every image (colour blob -> its hull -> the dark cross
pixels inside it, so a blue block is never confused with the blue calibration ball, which
has no cross), triangulated from the SfM poses (linear DLT by consensus of view pairs,
views that disagree left out), and the scale taken from the two measured distances; their
disagreement is the scale residual. The frame: origin on the ground under the blue cross,
x towards red, z up (the side of the cameras), in metres.

Alternatives: the turntable layout (seed ch. 6: red, green, blue and yellow labels at the
four corners of the turntable, the square's side measured; every one of the six distances
gives a scale, their spread is the residual; the frame is the table's centre, x from red to
green, z up), and the 2.25 in. ball, whose image radius and SfM depth give its diameter in
model units in each view.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from agg_core.rig import MARKER_BLUE_RED_M, MARKER_HEIGHT_M

from agg_recon3d.core.sfm import SfmResult

__all__ = ["LAYOUTS", "TURNTABLE_ORDER", "MarkerConfig", "MarkerDetection", "MarkerFrame", "ball_scale",
           "detect_ball", "detect_markers", "frame_transform", "marker_frame_transform", "solve_marker_frame",
           "triangulate"]

# OpenCV HSV (H 0-180): hue intervals of the marker colours
MARKER_HUES = {"red": ((0, 8), (172, 180)), "yellow": ((18, 35),), "green": ((45, 85),), "blue": ((100, 128),)}
#: the turntable's labels, in order around its square (seed ch. 6, background markers)
TURNTABLE_ORDER = ("red", "green", "blue", "yellow")
LAYOUTS = ("field", "turntable")


@dataclass(frozen=True)
class MarkerConfig:
    layout: str = "field"                # field: three crossed blocks; turntable: four corner labels
    blue_red_m: float = MARKER_BLUE_RED_M        # field: measured distances between the cross centres
    blue_yellow_m: float = MARKER_BLUE_RED_M * np.sqrt(2)
    marker_height_m: float = MARKER_HEIGHT_M     # field: cross above the ground (block edge)
    turntable_side_m: float = 0.25       # turntable: measured side of the labels' square
    min_saturation: int = 130            # of 255
    min_value: int = 50
    dark_value: int = 80                 # cross pixels are darker than this
    min_area_px: int = 40
    min_cross_fraction: float = 0.02     # cross pixels / blob hull area
    max_reprojection_px: float = 3.0
    max_scale_residual: float = 0.02     # legs disagreeing more than this: ambiguous markers

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"marker layout {self.layout!r}: one of {', '.join(LAYOUTS)}")

    @property
    def colours(self) -> tuple[str, ...]:
        return ("blue", "red", "yellow") if self.layout == "field" else TURNTABLE_ORDER

    def distances(self) -> dict[tuple[str, str], float]:
        """The measured distances the scale comes from."""
        if self.layout == "field":
            return {("blue", "red"): self.blue_red_m, ("blue", "yellow"): self.blue_yellow_m}
        side, order = self.turntable_side_m, TURNTABLE_ORDER
        pairs = {(order[i], order[(i + 1) % 4]): side for i in range(4)}
        pairs.update({(order[0], order[2]): side * np.sqrt(2), (order[1], order[3]): side * np.sqrt(2)})
        return pairs


@dataclass
class MarkerDetection:
    colour: str
    uv: np.ndarray                       # (2,) cross centre, px
    area_px: int
    candidates: int                      # blobs of this colour with a cross (1 = unambiguous)


@dataclass
class MarkerFrame:
    """`transform` (4, 4) maps SfM coordinates to the metric marker frame (scale included)."""

    ok: bool
    message: str
    scale: float = float("nan")          # metres per SfM unit
    scale_residual: float = float("nan")  # relative disagreement of the two legs
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    markers_sfm: dict[str, np.ndarray] = field(default_factory=dict)
    views_used: dict[str, int] = field(default_factory=dict)
    reprojection_px: dict[str, float] = field(default_factory=dict)

    def apply(self, xyz: np.ndarray) -> np.ndarray:
        return np.asarray(xyz, float) @ self.transform[:3, :3].T + self.transform[:3, 3]


def _colour_mask(hsv: np.ndarray, colour: str, config: MarkerConfig) -> np.ndarray:
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    hue = np.zeros(h.shape, bool)
    for low, high in MARKER_HUES[colour]:
        hue |= (h >= low) & (h <= high)
    return hue & (s >= config.min_saturation) & (v >= config.min_value)


def detect_markers(rgb: np.ndarray, config: MarkerConfig = MarkerConfig()) -> dict[str, MarkerDetection]:
    """Field layout: the cross centre of each block colour seen in an RGB image; a colour is
    missing where no blob of it has a cross. Turntable layout: the centroid of each label
    colour's largest blob. With several candidate blobs of one colour the largest is
    returned and `candidates` says how many there were."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    if config.layout == "turntable":
        return _detect_labels(hsv, config)
    dark = hsv[..., 2] < config.dark_value
    found = {}
    for colour in config.colours:
        mask = _colour_mask(hsv, colour, config).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
        crossed = []
        for label in range(1, count):
            if stats[label, cv2.CC_STAT_AREA] < config.min_area_px:
                continue
            x, y, w, h = stats[label, :4]
            pad = 2
            x0, y0 = max(x - pad, 0), max(y - pad, 0)
            x1, y1 = min(x + w + pad, rgb.shape[1]), min(y + h + pad, rgb.shape[0])
            blob = (labels[y0:y1, x0:x1] == label).astype(np.uint8)
            contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            hull = np.zeros_like(blob)
            cv2.fillPoly(hull, [cv2.convexHull(np.vstack(contours))], 1)
            inside = hull.astype(bool) & ~blob.astype(bool) & dark[y0:y1, x0:x1]
            hull_area = int(hull.sum())
            if inside.sum() < max(3, config.min_cross_fraction * hull_area):
                continue
            vs, us = np.nonzero(inside)
            crossed.append((int(stats[label, cv2.CC_STAT_AREA]), np.array([us.mean() + x0 + 0.5, vs.mean() + y0 + 0.5])))
        if crossed:
            crossed.sort(key=lambda item: -item[0])
            found[colour] = MarkerDetection(colour, crossed[0][1], crossed[0][0], len(crossed))
    return found


def _detect_labels(hsv: np.ndarray, config: MarkerConfig) -> dict[str, MarkerDetection]:
    found = {}
    for colour in config.colours:
        mask = cv2.morphologyEx(_colour_mask(hsv, colour, config).astype(np.uint8), cv2.MORPH_OPEN,
                                np.ones((3, 3), np.uint8))
        count, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
        blobs = [(int(stats[i, cv2.CC_STAT_AREA]), centroids[i]) for i in range(1, count)
                 if stats[i, cv2.CC_STAT_AREA] >= config.min_area_px]
        if blobs:
            blobs.sort(key=lambda item: -item[0])
            big = [b for b in blobs if b[0] >= 0.5 * blobs[0][0]]
            found[colour] = MarkerDetection(colour, np.asarray(blobs[0][1], float) + 0.5, blobs[0][0], len(big))
    return found


def triangulate(projections: list[np.ndarray], uvs: list[np.ndarray], max_reprojection_px: float):
    """Linear (DLT) triangulation by consensus: every pair of views proposes a point, the
    one the most views reproject within the limit wins (ties: the smaller mean residual),
    refined over those views (and the views taken again as those the refined point reprojects
    within the limit, until they settle); returns (point, mean residual px, views used) or None
    when no two views agree. A wrong blob in a few images (a yellow rock, a half-hidden marker)
    drags a least-squares point away from every view, and dropping the worst view of it
    then drops good ones (simulated orbit seed 1: 7 of 8 yellow detections within 1.5 px,
    the eighth 574 px off, and greedy dropping found no point).
    By hand: OpenCV's triangulatePoints takes two views only, and pycolmap triangulates
    its own tracks, not points detected outside its feature pipeline."""
    projections = [np.asarray(p, float) for p in projections]
    uvs = [np.asarray(uv, float) for uv in uvs]
    best = None                                   # (views, -mean residual, inlier indices, the pair's point)
    for i in range(len(projections)):
        for j in range(i + 1, len(projections)):
            point = _dlt([projections[i], projections[j]], [uvs[i], uvs[j]])
            if point is None:
                continue
            residuals = _reprojection_residuals(point, projections, uvs)
            inliers = np.flatnonzero(residuals <= max_reprojection_px)
            if len(inliers) < 2:
                continue
            key = (len(inliers), -float(residuals[inliers].mean()))
            if best is None or key > best[:2]:
                best = (*key, inliers, point)
    if best is None:
        return None
    # refined over its views, which are then taken again as those the refined point reprojects
    # within the limit, until they settle. The linear refinement minimises an algebraic error,
    # not pixels: over 24 views of an orbit it moved a marker 2.7-3.5 px off some of them, and
    # requiring every first inlier to stay within the limit threw the marker (and the metric
    # scale) away; a refinement keeping fewer than 2 views keeps the pair's point
    inliers, point = best[2], best[3]
    for _ in range(10):
        refined = _dlt([projections[k] for k in inliers], [uvs[k] for k in inliers])
        if refined is None:
            break
        kept = np.flatnonzero(_reprojection_residuals(refined, projections, uvs) <= max_reprojection_px)
        if len(kept) < 2:
            break
        point, settled, inliers = refined, np.array_equal(kept, inliers), kept
        if settled:
            break
    residuals = _reprojection_residuals(point, projections, uvs)
    inliers = np.flatnonzero(residuals <= max_reprojection_px)
    return point, float(residuals[inliers].mean()), len(inliers)


def _dlt(projections: list[np.ndarray], uvs: list[np.ndarray]) -> np.ndarray | None:
    rows = []
    for p, (u, v) in zip(projections, uvs):
        rows.append(u * p[2] - p[0])
        rows.append(v * p[2] - p[1])
    _, _, vt = np.linalg.svd(np.asarray(rows))
    if abs(vt[-1, 3]) < 1e-12:                    # a point at infinity: parallel rays
        return None
    return vt[-1, :3] / vt[-1, 3]


def _reprojection_residuals(point: np.ndarray, projections: list[np.ndarray], uvs: list[np.ndarray]) -> np.ndarray:
    """Pixel distance per view; infinite where the point lies behind the camera."""
    residuals = []
    for p, uv in zip(projections, uvs):
        x = p @ np.append(point, 1.0)
        residuals.append(np.linalg.norm(x[:2] / x[2] - uv) if x[2] > 0 else np.inf)
    return np.asarray(residuals)


def frame_transform(origin, towards_x, plane_points, above, scale: float, height_m: float) -> np.ndarray:
    """(4, 4) map into a marker frame: origin `height_m` under `origin` along the normal of
    the plane through `plane_points`, z that normal on the side of the `above` points (the
    cameras), x towards `towards_x`, lengths times `scale`."""
    origin, towards_x = np.asarray(origin, float), np.asarray(towards_x, float)
    plane = np.asarray(plane_points, float)
    _, _, vt = np.linalg.svd(plane - plane.mean(axis=0))
    z = vt[-1]
    if np.mean((np.atleast_2d(above) - origin) @ z) < 0:      # up is where the cameras are
        z = -z
    direction = towards_x - origin
    x = direction - (direction @ z) * z
    x /= np.linalg.norm(x)
    rotation = np.stack([x, np.cross(z, x), z])               # rows: marker axes in input coordinates
    transform = np.eye(4)
    transform[:3, :3] = scale * rotation
    transform[:3, 3] = -scale * rotation @ origin + np.array([0, 0, height_m])
    return transform


def marker_frame_transform(blue, red, yellow, above, scale: float, marker_height_m: float) -> np.ndarray:
    """The field frame: origin on the ground under the blue cross, x towards red, z up."""
    return frame_transform(blue, red, [blue, red, yellow], above, scale, marker_height_m)


def solve_marker_frame(sfm: SfmResult, detections: dict[str, dict[str, MarkerDetection]],
                       config: MarkerConfig = MarkerConfig()) -> MarkerFrame:
    """`detections`: image name -> detect_markers() of that image."""
    frame = MarkerFrame(False, "")
    for colour in config.colours:
        seen = [(name, d[colour]) for name, d in detections.items() if colour in d and name in sfm.rotations]
        if len(seen) < 2:
            frame.message = f"{colour} marker found in {len(seen)} registered images (2 needed): no metric scale"
            return frame
        solved = triangulate([sfm.projection(n) for n, _ in seen], [d.uv for _, d in seen], config.max_reprojection_px)
        if solved is None:
            frame.message = (f"{colour} marker detections disagree between images (no 2 within "
                             f"{config.max_reprojection_px} px): ambiguous or moved marker, no metric scale")
            return frame
        frame.markers_sfm[colour], frame.reprojection_px[colour], frame.views_used[colour] = solved
    points = frame.markers_sfm
    centred = np.array(list(points.values())) - np.mean(list(points.values()), axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[1] < 1e-3 * singular[0]:
        frame.message = "the markers are (nearly) collinear: the ground frame is undefined"
        return frame
    leg_scales = np.array([measured / np.linalg.norm(points[a] - points[b])
                           for (a, b), measured in config.distances().items()])
    frame.scale = float(leg_scales.mean())
    frame.scale_residual = float(np.ptp(leg_scales) / frame.scale)
    cameras = np.array([sfm.centre(n) for n in sfm.registered])
    if config.layout == "field":
        frame.transform = marker_frame_transform(points["blue"], points["red"], points["yellow"], cameras, frame.scale,
                                                 config.marker_height_m)
    else:      # the turntable's centre, x from red towards green, z up from the table
        corners = [points[c] for c in TURNTABLE_ORDER]
        centre = np.mean(corners, axis=0)
        frame.transform = frame_transform(centre, centre + points["green"] - points["red"], corners, cameras,
                                          frame.scale, 0.0)
    if frame.scale_residual > config.max_scale_residual:
        frame.message = (f"marker legs disagree by {frame.scale_residual:.1%} (> {config.max_scale_residual:.0%}): "
                         "measured distances wrong or a marker misdetected; no metric scale")
        return frame
    frame.ok = True
    frame.message = (f"scale {frame.scale:.5f} m/unit from {len(points)} markers, the measured distances agree "
                     f"within {frame.scale_residual:.2%}")
    return frame


def detect_ball(rgb: np.ndarray, config: MarkerConfig = MarkerConfig(), *, min_circularity: float = 0.85):
    """The blue ball's image centre and radius (px): the roundest blue blob (circularity >= 0.85;
    the square blue block is about 0.79), or None. Not agg_segment2d's find_ball: its diameter
    (enclosing circle + 1 px, blobs grown into the shaded side) suits photos where the ball is
    tens of pixels across; on 10-20 px balls in orbit views it put the scale 11.7% off
    (tests/test_multiview.py), this one within the test's 5%."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = _colour_mask(hsv, "blue", config).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    best = None
    for contour in contours:
        area = cv2.contourArea(contour)
        perimeter = cv2.arcLength(contour, True)
        if area < config.min_area_px or perimeter == 0:
            continue
        circularity = 4 * np.pi * area / perimeter**2
        if circularity >= min_circularity and (best is None or area > best[2]):
            # the enclosing circle, not the area: the ball's shaded side falls below the colour
            # thresholds, which shrinks its area but rarely its widest extent
            (u, v), radius = cv2.minEnclosingCircle(contour)
            best = (np.array([u, v]), float(radius), area)
    return None if best is None else best[:2]


def ball_scale(sfm: SfmResult, balls: dict[str, tuple[np.ndarray, float]], diameter_m: float,
               max_reprojection_px: float = 3.0) -> tuple[float, float, int] | None:
    """(metres per SfM unit, relative spread over views, views) from the ball's centre
    triangulated and its radius in each view (diameter_sfm = 2 r_px z / f)."""
    names = [n for n in balls if n in sfm.rotations]
    solved = triangulate([sfm.projection(n) for n in names], [balls[n][0] for n in names], max_reprojection_px)
    if solved is None:
        return None
    centre, _, _ = solved
    diameters = []
    for name in names:
        depth = (sfm.rotations[name] @ centre + sfm.translations[name])[2]
        diameters.append(2 * balls[name][1] * depth / sfm.intrinsics[name][0, 0])
    scales = diameter_m / np.asarray(diameters)
    return float(np.median(scales)), float(np.std(scales) / np.median(scales)), len(names)
