"""A user's photos as the frames of a camera bag (`agg bag from-images`): the files found
(a folder or a glob; JPEG, PNG, TIFF), their order (by name, numbers compared as numbers, or
by the EXIF time they were taken), a stamp per frame, and per photo its pinhole intrinsics:
from a calibration YAML in the ROS camera_info format, else from the photo's EXIF focal length
and sensor geometry (the focal-plane resolution, or the 35 mm equivalent focal length), else
none (the stockpile-photo node then scales by its calibration ball alone).

Pure code: numpy, OpenCV, Pillow for EXIF (OpenCV reads pixels but not tags) and PyYAML;
the bag itself is written by `agg_tools.cli.bag` with the message conversions of agg_ros.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from agg_core.errors import UsageError

from agg_tools.inputs import files_named, natural_key

__all__ = [
    "PHOTO_SUFFIXES",
    "PhotoFrame",
    "compressed_photo",
    "exif_gps",
    "find_photos",
    "intrinsics_from_exif",
    "order_photos",
    "plan_frames",
    "read_calibration_yaml",
    "read_photo",
]

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
#: the diagonal of a 36 x 24 mm frame: the 35 mm equivalent focal length is defined by it
FULL_FRAME_DIAGONAL_MM = float(np.hypot(36.0, 24.0))
# EXIF tags (Exif IFD 0x8769)
_EXIF_IFD = 0x8769
_FOCAL_LENGTH, _FOCAL_35MM = 0x920A, 0xA405
_FOCAL_PLANE_X, _FOCAL_PLANE_Y, _FOCAL_PLANE_UNIT = 0xA20E, 0xA20F, 0xA210
_PIXEL_X, _PIXEL_Y = 0xA002, 0xA003
_TAKEN, _TAKEN_SUBSECONDS = 0x9003, 0x9291
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}           # inch, cm, mm, um per unit


@dataclass(frozen=True)
class PhotoFrame:
    path: Path
    stamp_ns: int
    k: np.ndarray | None          # 3 x 3 pinhole matrix in pixels, or None where nothing tells it
    distortion: np.ndarray
    intrinsics_source: str        # "calibration", "exif focal plane", "exif 35 mm", or "none"


def find_photos(pattern: str) -> list[Path]:
    """The photo files of a folder (not its subfolders) or a glob; none is a UsageError."""
    photos = [p for p in files_named(pattern, PHOTO_SUFFIXES) if p.suffix.lower() in PHOTO_SUFFIXES]
    if not photos:
        raise UsageError(f"{pattern}: no photos ({', '.join(PHOTO_SUFFIXES)}) there")
    return photos


def _exif(path: Path):
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            exif = image.getexif()
            return exif, exif.get_ifd(_EXIF_IFD), image.size
    except (UnidentifiedImageError, OSError) as error:
        raise UsageError(f"{path}: not a photo Pillow can read ({error})") from None


def exif_time_ns(path: Path) -> int | None:
    """When the photo was taken (EXIF DateTimeOriginal and its sub-seconds; the camera's local
    time, taken as UTC), or None."""
    _, tags, _ = _exif(path)
    taken = tags.get(_TAKEN)
    if not taken:
        return None
    try:
        moment = datetime.datetime.strptime(str(taken).strip("\x00 "), "%Y:%m:%d %H:%M:%S")
    except ValueError:
        return None
    seconds = int(moment.replace(tzinfo=datetime.UTC).timestamp())
    fraction = str(tags.get(_TAKEN_SUBSECONDS, "")).strip("\x00 ")
    nanoseconds = int(float(f"0.{fraction}") * 1e9) if fraction.isdigit() else 0
    return seconds * 1_000_000_000 + nanoseconds


def order_photos(photos: list[Path], order: str) -> list[tuple[Path, int | None]]:
    """(photo, EXIF time or None) in `order`: "name" (natural order) or "exif-time" (every photo
    must carry its time; ties by name)."""
    named = sorted(photos, key=natural_key)
    if order == "name":
        return [(p, None) for p in named]
    if order != "exif-time":
        raise UsageError(f"unknown order {order!r} (name or exif-time)")
    timed = []
    for photo in named:
        taken = exif_time_ns(photo)
        if taken is None:
            raise UsageError(f"{photo}: no EXIF time taken (DateTimeOriginal): order by name instead (--order name)")
        timed.append((photo, taken))
    return sorted(timed, key=lambda item: item[1])


def intrinsics_from_exif(path: Path, width: int, height: int) -> tuple[np.ndarray | None, str]:
    """(K, source) from the photo's EXIF: the focal length in mm times the focal-plane
    resolution in pixels per mm (scaled where the photo was resized from the camera's
    pixel dimensions), else the 35 mm equivalent focal length against the full-frame diagonal;
    principal point at the image centre. (None, "none") without them."""
    _, tags, _ = _exif(path)

    def number(tag):
        value = tags.get(tag)
        try:
            value = float(value)
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        return value if np.isfinite(value) and value > 0 else None

    focal_mm = number(_FOCAL_LENGTH)
    plane_x, plane_y = number(_FOCAL_PLANE_X), number(_FOCAL_PLANE_Y)
    unit_mm = _UNIT_MM.get(int(tags.get(_FOCAL_PLANE_UNIT, 2) or 2))
    fx = fy = None
    source = "none"
    if focal_mm and plane_x and unit_mm:
        # the resolution is of the sensor's full pixel grid: a photo saved smaller scales it
        native_width = number(_PIXEL_X) or width
        native_height = number(_PIXEL_Y) or height
        if (native_width >= native_height) != (width >= height):     # stored turned by its orientation tag
            native_width, native_height = native_height, native_width
        fx = focal_mm * plane_x / unit_mm * width / native_width
        fy = focal_mm * (plane_y or plane_x) / unit_mm * height / native_height
        source = "exif focal plane"
    elif (focal_35 := number(_FOCAL_35MM)):
        fx = fy = focal_35 / FULL_FRAME_DIAGONAL_MM * float(np.hypot(width, height))
        source = "exif 35 mm"
    if fx is None:
        return None, source
    return np.array([[fx, 0.0, (width - 1) / 2], [0.0, fy, (height - 1) / 2], [0.0, 0.0, 1.0]]), source


def read_calibration_yaml(path: Path) -> dict:
    """A ROS camera calibration file (camera_calibration's / camera_info_manager's YAML:
    image_width, image_height, camera_matrix, distortion_model, distortion_coefficients)."""
    import yaml

    try:
        document = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise UsageError(f"{path}: no such calibration file") from None
    except yaml.YAMLError as error:
        raise UsageError(f"{path}: not YAML ({error})") from None
    try:
        k = np.asarray(document["camera_matrix"]["data"], float).reshape(3, 3)
        width, height = int(document["image_width"]), int(document["image_height"])
        distortion = np.asarray((document.get("distortion_coefficients") or {}).get("data", []), float).ravel()
    except (KeyError, TypeError, ValueError):
        raise UsageError(f"{path}: not a ROS camera_info calibration (image_width, image_height and a 3 x 3 "
                         "camera_matrix.data are needed)") from None
    if not np.isfinite(k).all() or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise UsageError(f"{path}: camera_matrix has no positive finite focal length")
    return {"k": k, "width": width, "height": height, "distortion": distortion,
            "distortion_model": str(document.get("distortion_model") or "plumb_bob")}


_GPS_IFD = 0x8825


def _degrees(value) -> float:
    degrees, minutes, seconds = (float(v) for v in value)
    return degrees + minutes / 60.0 + seconds / 3600.0


def exif_gps(path: Path) -> tuple[float, float, float] | None:
    """(latitude deg, longitude deg, altitude m or NaN) from the photo's EXIF GPS, or None
    where it has none. South and west are negative; altitude below sea level is negative."""
    exif, _, _ = _exif(path)
    gps = exif.get_ifd(_GPS_IFD)
    try:
        if 2 not in gps or 4 not in gps:
            return None
        latitude = _degrees(gps[2]) * (-1.0 if str(gps.get(1, "N")).strip("\x00 ").upper() == "S" else 1.0)
        longitude = _degrees(gps[4]) * (-1.0 if str(gps.get(3, "E")).strip("\x00 ").upper() == "W" else 1.0)
        altitude = float(gps[6]) * (-1.0 if int.from_bytes(bytes(gps.get(5, b"\x00"))[:1] or b"\x00", "little") == 1
                                    else 1.0) if 6 in gps else float("nan")
    except (TypeError, ValueError, ZeroDivisionError) as error:
        raise UsageError(f"{path}: EXIF GPS unreadable ({error})") from None
    if not (-90 <= latitude <= 90 and -180 <= longitude <= 180):
        raise UsageError(f"{path}: EXIF GPS out of range (latitude {latitude}, longitude {longitude})")
    return latitude, longitude, altitude


def compressed_photo(path: Path, rgb: np.ndarray) -> tuple[bytes, str]:
    """(bytes, CompressedImage format) of a photo as a UAV streams it: a JPEG's or PNG's own
    bytes where they decode upright to `rgb`'s size, else `rgb` re-encoded as JPEG (quality 95)."""
    import cv2

    data = path.read_bytes()
    kind = {".jpg": "jpeg", ".jpeg": "jpeg", ".png": "png"}.get(path.suffix.lower())
    if kind is not None:
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if decoded is not None and decoded.shape[:2] == rgb.shape[:2]:
            return data, kind
    ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
    if not ok:
        raise UsageError(f"{path}: could not be encoded as JPEG")
    return encoded.tobytes(), "jpeg"


def read_photo(path: Path) -> np.ndarray:
    """RGB uint8, turned upright by its EXIF orientation (OpenCV's reader does that); 16-bit
    and grey TIFFs come out as 8-bit RGB."""
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise UsageError(f"{path}: not a photo OpenCV can read")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def plan_frames(photos: list[tuple[Path, int | None]], *, start_ns: int, period_s: float,
                calibration: dict | None, sizes: dict[Path, tuple[int, int]]) -> list[PhotoFrame]:
    """Stamps and intrinsics of each photo. Stamps: the EXIF times where ordered by them (moved
    so the first is `start_ns`, kept apart by at least a millisecond), else `period_s` apart.
    A calibration must be for the photos' size: a photo of another size is a UsageError."""
    if period_s <= 0:
        raise UsageError(f"--period {period_s}: seconds between frames, above 0")
    frames = []
    first_taken = next((taken for _, taken in photos if taken is not None), None)
    previous = None
    for index, (path, taken) in enumerate(photos):
        stamp = start_ns + (taken - first_taken if taken is not None else round(index * period_s * 1e9))
        if previous is not None and stamp <= previous:
            stamp = previous + 1_000_000
        previous = stamp
        height, width = sizes[path]
        if calibration is not None:
            if (width, height) != (calibration["width"], calibration["height"]):
                raise UsageError(f"{path}: {width} x {height} px, but the calibration is for "
                                 f"{calibration['width']} x {calibration['height']}")
            k, distortion, source = calibration["k"], calibration["distortion"], "calibration"
        else:
            k, source = intrinsics_from_exif(path, width, height)
            distortion = np.zeros(5)
        frames.append(PhotoFrame(path, int(stamp), k, distortion, source))
    return frames
