"""The stockpile-cloud segmenters by name, with the committed weights as defaults: one place
for the node, `agg eval seg3d` and the benchmarks to build them."""

from __future__ import annotations

from pathlib import Path

from agg_core.errors import UsageError

__all__ = ["DEFAULT_MODEL", "SEGMENTERS", "default_weights", "make_segmenter"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
SEGMENTERS = ("pointgroup", "geometric")
DEFAULT_MODEL = "pointgroup"
_WEIGHT_FILES = {"pointgroup": "seg3d_pointgroup.pt"}


def default_weights(model: str) -> Path | None:
    return WEIGHTS_DIR / _WEIGHT_FILES[model] if model in _WEIGHT_FILES else None


def make_segmenter(model: str, weights: str | Path | None = None, **decoding):
    """A segmenter with `segment(xyz (N, 3) m) -> labels (N,)`; `weights` empty: the committed
    file; decoding: pointgroup decoding settings to override (None: the defaults)."""
    if model not in SEGMENTERS:
        raise UsageError(f"model {model!r}: choose {', '.join(SEGMENTERS)}")
    if model == "geometric":
        from agg_seg3d.core.geometric import GeometricSegmenter

        return GeometricSegmenter()
    path = Path(weights) if weights else default_weights(model)
    if not path.is_file():
        raise UsageError(f"model {model}: weights {path} not found (train them with `agg train seg3d`)")
    from agg_seg3d.models.pointgroup import PointGroupSegmenter

    try:
        return PointGroupSegmenter(path, **decoding)
    except ValueError as error:
        raise UsageError(f"model {model}: {error}") from None


def parse_decoding_settings(assignments: list[str], option: str = "--set") -> dict:
    """FIELD=VALUE pairs (a CLI option's) typed like PointGroupConfig's decoding fields ('none':
    an empty tuple); UsageError naming the option and the fields otherwise."""
    from dataclasses import fields

    from agg_seg3d.models.pointgroup import DECODING_FIELDS, PointGroupConfig

    types = {f.name: type(getattr(PointGroupConfig(), f.name)) for f in fields(PointGroupConfig)}
    settings = {}
    for assignment in assignments:
        name, _, text = assignment.partition("=")
        if name not in DECODING_FIELDS or not text:
            raise UsageError(f"{option} {assignment!r}: give FIELD=VALUE with FIELD one of {', '.join(DECODING_FIELDS)}")
        kind = types[name]
        try:
            if kind is tuple:
                element = type(getattr(PointGroupConfig(), name)[0]) if getattr(PointGroupConfig(), name) else float
                settings[name] = () if text == "none" else tuple(element(v) for v in text.split(","))
            else:
                settings[name] = kind(text)
        except ValueError:
            raise UsageError(f"{option} {assignment!r}: {text!r} is not a {kind.__name__}") from None
    return settings
