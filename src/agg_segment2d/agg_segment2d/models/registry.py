"""The stockpile-photo segmenters by name, with the committed weights as defaults: one place
for the node, `agg eval seg2d` and the benchmarks to build them."""

from __future__ import annotations

from pathlib import Path

from agg_core.errors import UsageError

from agg_segment2d.core.instances import InstanceSegmenter

__all__ = ["DEFAULT_MODEL", "SEGMENTERS", "default_weights", "make_segmenter"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
SEGMENTERS = ("unet", "maskrcnn", "watershed")
DEFAULT_MODEL = "unet"          # the better of the two learned models on `agg eval seg2d` (README)
_WEIGHT_FILES = {"unet": "seg2d_unet.pt", "maskrcnn": "seg2d_maskrcnn.pt"}


def default_weights(model: str) -> Path | None:
    return WEIGHTS_DIR / _WEIGHT_FILES[model] if model in _WEIGHT_FILES else None


def make_segmenter(model: str, weights: str | Path | None = None, *, score_threshold: float = 0.7,
                   tile_px: int = 768) -> InstanceSegmenter:
    """`weights` empty: the committed file for the model."""
    if model not in SEGMENTERS:
        raise UsageError(f"model {model!r}: choose {', '.join(SEGMENTERS)}")
    if model == "watershed":
        from agg_segment2d.core.watershed import WatershedSegmenter

        return WatershedSegmenter()
    path = Path(weights) if weights else default_weights(model)
    if not path.is_file():
        raise UsageError(f"model {model}: weights {path} not found (train them with `agg train seg2d "
                         f"--architecture {model}`)")
    if model == "unet":
        from agg_segment2d.models.unet import UNetSegmenter

        return UNetSegmenter(path)
    from agg_segment2d.models.segmenter import MaskRCNNSegmenter

    return MaskRCNNSegmenter(path, score_threshold=score_threshold, tile_px=tile_px)
