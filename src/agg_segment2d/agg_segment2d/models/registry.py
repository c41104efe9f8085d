"""The stockpile-photo segmenters by name, with the committed weights as defaults: one place
for the node, `agg eval seg2d` and the benchmarks to build them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path

from agg_core.errors import UsageError

from agg_segment2d.core.instances import InstanceSegmenter

__all__ = ["DEFAULT_MODEL", "MODELS", "NAMED_WEIGHTS", "RUNTIMES", "SEGMENTERS", "MaskRCNNOptions", "UNetOptions",
           "WatershedOptions", "default_weights", "make_segmenter", "resolve_weights"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
DEFAULT_MODEL = "unet"          # the better of the two learned models on `agg eval seg2d` (docs/results.md)
#: how the unet network runs at inference: auto = ONNX Runtime on a CPU when it is installed, else
#: torch. Here, not in models.unet, so argument parsers can offer them without importing torch.
RUNTIMES = ("auto", "torch", "onnxruntime")
_WEIGHT_FILES = {"unet": "seg2d_unet.pt", "maskrcnn": "seg2d_maskrcnn.pt"}
#: committed alternatives by name (`weights: unet_synthetic` in a graph, `--weights unet_synthetic`)
NAMED_WEIGHTS = {"unet_synthetic": "seg2d_unet_synthetic.pt", "unet_synthetic_belt": "seg2d_unet_synthetic_belt.pt"}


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


@dataclass(frozen=True)
class UNetOptions:
    """What a user may set on the U-Net (None: the weights' own setting)."""
    min_side_px: int | None = None       # photos with a shorter side are enlarged to it (0: never)
    shrink_side_px: int | None = None    # photos with a longer short side are shrunk to it (0: never)
    min_score: float | None = None       # rocks with a lower mean foreground probability are dropped
    seed_h: float | None = None          # the decoding's seed prominence
    grow_px: int | None = None         # rocks grown by this many photo pixels after decoding (0: not)
    convex_fill: bool | None = None      # rocks filled out to their convex hulls over the background
    boundary_weight: float | None = None  # the split between touching rocks also follows the boundary
    merge_below_boundary: float | None = None  # touching rocks with a weaker boundary between are one (0: never)
    smooth_px: float | None = None       # outlines smoothed by a Gaussian of this sigma (0: not)
    flip_average: bool = False           # average with the mirrored photo's outputs (a second pass)
    runtime: str = "auto"                # auto: ONNX Runtime on a CPU when installed, else torch

    def __post_init__(self) -> None:
        for name in ("min_side_px", "shrink_side_px"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"{name} {value}: 0 (never) or a pixel count")
        if self.min_score is not None and not 0.0 <= self.min_score <= 1.0:
            raise ValueError(f"min_score {self.min_score}: a probability, from 0 to 1")
        if self.grow_px is not None and not 0 <= self.grow_px <= 20:
            raise ValueError(f"grow_px {self.grow_px}: 0 (as decoded) to 20 photo pixels")
        if self.boundary_weight is not None and not 0.0 <= self.boundary_weight <= 10.0:
            raise ValueError(f"boundary_weight {self.boundary_weight}: 0 (the distance alone) to 10")
        if self.merge_below_boundary is not None and not 0.0 <= self.merge_below_boundary < 1.0:
            raise ValueError(f"merge_below_boundary {self.merge_below_boundary}: a probability, 0 (never) to below 1")
        if self.smooth_px is not None and not 0.0 <= self.smooth_px <= 10.0:
            raise ValueError(f"smooth_px {self.smooth_px}: 0 (as decoded) to 10 photo pixels")
        if self.seed_h is not None and not 0 < self.seed_h < 1:
            raise ValueError(f"seed_h {self.seed_h}: between 0 and 1 (the distance is normalised to 1)")
        if self.runtime not in RUNTIMES:
            raise ValueError(f"runtime {self.runtime!r}: choose {', '.join(RUNTIMES)}")


@dataclass(frozen=True)
class MaskRCNNOptions:
    """What a user may set on the seed's Mask R-CNN (None: its defaults)."""
    score_threshold: float | None = None  # confidence kept (None: the seed's 0.7)
    tile_px: int | None = None            # larger photos are segmented in overlapping tiles (None: 768)

    def __post_init__(self) -> None:
        if self.score_threshold is not None and not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f"score_threshold {self.score_threshold}: a probability, from 0 to 1")
        if self.tile_px is not None and self.tile_px < 64:
            raise ValueError(f"tile_px {self.tile_px}: at least 64")


@dataclass(frozen=True)
class WatershedOptions:
    """The classical baseline has nothing to set."""


def _build_unet(path: Path, options: UNetOptions) -> InstanceSegmenter:
    from agg_segment2d.models.unet import UNetSegmenter

    try:
        segmenter = UNetSegmenter(path, flip_average=options.flip_average, runtime=options.runtime)
    except ValueError as error:
        raise UsageError(f"model unet: {error}") from error
    decoding = ("min_side_px", "shrink_side_px", "min_score", "seed_h", "grow_px", "convex_fill", "boundary_weight",
                "merge_below_boundary", "smooth_px")
    overrides = {name: getattr(options, name) for name in decoding if getattr(options, name) is not None}
    segmenter.config = replace(segmenter.config, **overrides)
    return segmenter


def _build_maskrcnn(path: Path, options: MaskRCNNOptions) -> InstanceSegmenter:
    from agg_segment2d.models.segmenter import MaskRCNNSegmenter

    given = {name: getattr(options, name) for name in ("score_threshold", "tile_px") if getattr(options, name) is not None}
    return MaskRCNNSegmenter(path, **given)


def _build_watershed(path: Path | None, options: WatershedOptions) -> InstanceSegmenter:
    from agg_segment2d.core.watershed import WatershedSegmenter

    return WatershedSegmenter()


@dataclass(frozen=True)
class ModelEntry:
    options: type
    build: Callable[[Path | None, object], InstanceSegmenter]


#: every segmenter by name: the options it takes (their own dataclass, validated there) and how
#: it is built from its weights (as torchvision builds its models from named entries)
MODELS = {"unet": ModelEntry(UNetOptions, _build_unet), "maskrcnn": ModelEntry(MaskRCNNOptions, _build_maskrcnn),
          "watershed": ModelEntry(WatershedOptions, _build_watershed)}
SEGMENTERS = tuple(MODELS)
#: settings every model accepts at these values: no mirrored pass, the model's own runtime
_NEUTRAL = {"flip_average": False, "runtime": "auto"}


def make_segmenter(model: str, weights: str | Path | None = None, **options) -> InstanceSegmenter:
    """The segmenter `model` with `weights` (empty: the committed file; a name of
    NAMED_WEIGHTS: that committed alternative; else a path) and its options (MODELS[model]'s
    dataclass; None: unset). An option the model does not have is refused, naming the models
    that have it, not silently ignored."""
    if model not in MODELS:
        raise UsageError(f"model {model!r}: choose {', '.join(SEGMENTERS)}")
    entry = MODELS[model]
    own = {f.name for f in fields(entry.options)}
    for name, value in options.items():
        if name not in own and value is not None and _NEUTRAL.get(name, object()) != value:
            owners = [m for m, e in MODELS.items() if name in {f.name for f in fields(e.options)}]
            if not owners:
                raise UsageError(f"{name}: no segmenter has this setting")
            raise UsageError(f"{name} applies to the {' and '.join(owners)} model only, not {model}")
    try:
        settings = entry.options(**{name: value for name, value in options.items() if name in own and value is not None})
    except ValueError as error:
        raise UsageError(f"model {model}: {error}") from None
    path = resolve_weights(model, weights) if model in _WEIGHT_FILES else None
    if path is not None and not path.is_file():
        raise UsageError(f"model {model}: weights {path} not found (train them with `agg train seg2d "
                         f"--architecture {model}`)")
    return entry.build(path, settings)
