"""The stockpile-photo segmenters by name, with the committed weights as defaults: one place
for the node, `agg eval seg2d` and the benchmarks to build them."""

from __future__ import annotations

from pathlib import Path

from agg_core.errors import UsageError

from agg_segment2d.core.instances import InstanceSegmenter

__all__ = ["DEFAULT_MODEL", "NAMED_WEIGHTS", "RUNTIMES", "SEGMENTERS", "default_weights", "make_segmenter",
           "resolve_weights"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
SEGMENTERS = ("unet", "maskrcnn", "watershed")
DEFAULT_MODEL = "unet"          # the better of the two learned models on `agg eval seg2d` (docs/results.md)
#: how the unet network runs at inference: auto = ONNX Runtime on a CPU when it is installed, else
#: torch. Here, not in models.unet, so argument parsers can offer them without importing torch.
RUNTIMES = ("auto", "torch", "onnxruntime")
_WEIGHT_FILES = {"unet": "seg2d_unet.pt", "maskrcnn": "seg2d_maskrcnn.pt"}
#: committed alternatives by name (`weights: unet_synthetic` in a graph, `--weights unet_synthetic`)
NAMED_WEIGHTS = {"unet_synthetic": "seg2d_unet_synthetic.pt"}


def default_weights(model: str) -> Path | None:
    return WEIGHTS_DIR / _WEIGHT_FILES[model] if model in _WEIGHT_FILES else None


def resolve_weights(model: str, weights: str | Path | None) -> Path | None:
    """A weights file: empty, the model's committed default; a name of NAMED_WEIGHTS, that
    committed file; else the path given."""
    if not weights:
        return default_weights(model)
    if str(weights) in NAMED_WEIGHTS:
        return WEIGHTS_DIR / NAMED_WEIGHTS[str(weights)]
    return Path(weights)


def make_segmenter(model: str, weights: str | Path | None = None, *, score_threshold: float = 0.7,
                   tile_px: int = 768, min_side_px: int | None = None, shrink_side_px: int | None = None,
                   min_score: float | None = None,
                   flip_average: bool = False, runtime: str = "auto") -> InstanceSegmenter:
    """`weights` empty: the committed file for the model; a name of NAMED_WEIGHTS: that
    committed alternative. `min_side_px` (unet): the short side
    smaller photos are enlarged to for the network, None: the weights' own setting.
    `shrink_side_px` (unet): the short side larger photos are shrunk to, None: the weights' own
    setting (1024 for the committed ones; 0: never). `min_score` (unet): rocks scored lower are
    dropped, None: the weights' own setting (0.8).
    `flip_average` (unet): the network's outputs averaged with those of the mirrored photo.
    `runtime` (unet): auto (ONNX Runtime on a CPU when installed), torch or onnxruntime."""
    if model not in SEGMENTERS:
        raise UsageError(f"model {model!r}: choose {', '.join(SEGMENTERS)}")
    if flip_average and model != "unet":
        raise UsageError(f"flip_average applies to the unet model only, not {model}")
    if runtime not in RUNTIMES:
        raise UsageError(f"runtime {runtime!r}: choose {', '.join(RUNTIMES)}")
    if min_score is not None and model != "unet":
        raise UsageError(f"min_score applies to the unet model only; {model} has score_threshold (maskrcnn) or none")
    for name, value in (("min_side_px", min_side_px), ("shrink_side_px", shrink_side_px)):
        if value is not None and model != "unet":     # refused, not silently ignored
            raise UsageError(f"{name} applies to the unet model only, not {model} (maskrcnn tiles: tile_px)")
    if min_score is not None and not 0.0 <= min_score <= 1.0:
        raise UsageError(f"min_score {min_score}: a probability, from 0 to 1")
    if runtime != "auto" and model != "unet":
        raise UsageError(f"runtime {runtime} applies to the unet model only; {model} runs on torch (leave it auto)")
    if model == "watershed":
        from agg_segment2d.core.watershed import WatershedSegmenter

        return WatershedSegmenter()
    path = resolve_weights(model, weights)
    if not path.is_file():
        raise UsageError(f"model {model}: weights {path} not found (train them with `agg train seg2d "
                         f"--architecture {model}`)")
    if model == "unet":
        from dataclasses import replace

        from agg_segment2d.models.unet import UNetSegmenter

        try:
            segmenter = UNetSegmenter(path, flip_average=flip_average, runtime=runtime)
        except ValueError as error:
            raise UsageError(f"model unet: {error}") from error
        if min_side_px is not None:
            if min_side_px < 0:
                raise UsageError(f"min_side_px {min_side_px}: 0 (never enlarge) or a pixel count")
            segmenter.config = replace(segmenter.config, min_side_px=min_side_px)
        if shrink_side_px is not None:
            if shrink_side_px < 0:
                raise UsageError(f"shrink_side_px {shrink_side_px}: 0 (never shrink) or a pixel count")
            segmenter.config = replace(segmenter.config, shrink_side_px=shrink_side_px)
        if min_score is not None:
            segmenter.config = replace(segmenter.config, min_score=min_score)
        return segmenter
    from agg_segment2d.models.segmenter import MaskRCNNSegmenter

    return MaskRCNNSegmenter(path, score_threshold=score_threshold, tile_px=tile_px)
