"""Gradation reports as pictures and a page: per metric the histogram and the cumulative
percent-passing curve (the seed's figure of both against ground truth, ch. 5 and 10),
written as PNG and gathered in one self-contained HTML file with a summary table and any
pictures (overlays) given. Pure: takes arrays, no ROS."""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agg_core.units import INCH_M, POUND_KG

__all__ = ["Curve", "figure_png", "img_html", "plot_curve", "plot_spec", "spec_html", "write_report"]

#: how each metric is shown: axis label, factor from SI, unit (metric units; US customary on request)
_DISPLAY = {"equivalent_diameter_m": ("ESD", 1000.0, "mm"), "feret_max_m": ("L max", 1000.0, "mm"),
            "feret_min_m": ("L min", 1000.0, "mm"), "mass_kg": ("mass", 1.0, "kg"),
            "volume_m3": ("volume", 1e6, "cm$^3$"), "flat_elongated_ratio": ("FER", 1.0, "-")}


@dataclass
class Curve:
    """One gradation: what a GradationReport carries, plus optional true values."""

    size_metric: str
    size_unit: str
    weighting: str
    bin_edges: np.ndarray
    counts: np.ndarray
    percent_passing: np.ndarray
    sample_size: int
    rejected: int = 0
    filters: list[str] = field(default_factory=list)
    sample_id: str = ""
    truth: np.ndarray | None = None             # true sizes (same unit), for the truth curve
    truth_weights: np.ndarray | None = None     # mass weighting of the truth curve
    d_percents: tuple[float, ...] = ()          # D-values read on the rocks' own curve (the message's)
    d_values: tuple[float, ...] = ()


def _display(metric: str, inches: bool) -> tuple[str, float, str]:
    """Axis label, factor from SI and unit; `inches`: US customary (in., lb, in.^3)."""
    label, factor, unit = _DISPLAY.get(metric, (metric, 1.0, ""))
    if inches and unit == "mm":
        return label, 1.0 / INCH_M, "in."
    if inches and unit == "kg":
        return label, 1.0 / POUND_KG, "lb"
    if inches and unit == "cm$^3$":
        return label, 1.0 / INCH_M**3, "in.$^3$"
    return label, factor, unit


def figure_png(figure, path: Path | None) -> bytes:
    """A finished figure as PNG bytes (written to `path` too when given); the figure closed."""
    import matplotlib.pyplot as plt

    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    data = buffer.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data


def _truth_passing(curve: Curve) -> np.ndarray:
    values = np.asarray(curve.truth, float)
    weights = np.ones_like(values) if curve.truth_weights is None else np.asarray(curve.truth_weights, float)
    total = weights.sum()
    return np.array([100 * weights[values < edge].sum() / total if total > 0 else 0.0 for edge in curve.bin_edges[1:]])


def plot_curve(curve: Curve, path: Path | None = None, *, inches: bool = False, title: str = "") -> bytes:
    """PNG of the histogram (bars, left axis) and percent passing (line, right axis) on a
    log size axis; the truth's curve dashed when given. Returns the PNG bytes (and writes
    them to `path`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label, factor, unit = _display(curve.size_metric, inches)
    edges = np.asarray(curve.bin_edges, float) * factor
    used = np.flatnonzero(np.asarray(curve.counts) > 0)
    figure, counts_axis = plt.subplots(figsize=(7, 4.2), dpi=110)
    counts_axis.bar(edges[:-1], curve.counts, width=np.diff(edges), align="edge", color="#9ab", edgecolor="#567",
                    label="count")
    counts_axis.set_xscale("log")
    counts_axis.set_xlabel(f"{label} ({unit})" if unit and unit != "-" else label)
    counts_axis.set_ylabel("particles per bin")
    passing_axis = counts_axis.twinx()
    passing_axis.plot(edges[1:], curve.percent_passing, color="#c33", lw=2,
                      label=f"measured, % passing by {curve.weighting}")
    if curve.truth is not None and len(curve.truth):
        passing_axis.plot(edges[1:], _truth_passing(curve), color="#222", lw=1.5, ls="--", label="ground truth")
    passing_axis.set_ylim(0, 100)
    passing_axis.set_ylabel("percent passing (%)")
    if len(used):
        low, high = edges[max(0, used[0] - 2)], edges[min(len(edges) - 1, used[-1] + 3)]
        counts_axis.set_xlim(low, high)
    passing_axis.legend(loc="upper left", fontsize=8)
    counts_axis.set_title(title or f"{label}: {curve.sample_size} particles"
                          + (f", {curve.rejected} left out" if curve.rejected else ""), fontsize=10)
    return figure_png(figure, path)


def _size_at(curve: Curve, percent: float, factor: float) -> str:
    """D at `percent` passing: read on the rocks' own cumulative curve where the message
    carries it; for older reports without it, the upper edge of the first bin at which
    `percent` passes, marked as a bin reading."""
    if not curve.sample_size:
        return "-"
    if percent in tuple(curve.d_percents):
        value = curve.d_values[list(curve.d_percents).index(percent)]
        return f"{value * factor:.3g}" if np.isfinite(value) else "-"
    above = np.flatnonzero(np.asarray(curve.percent_passing, float) >= percent)
    return f"&le;{curve.bin_edges[above[0] + 1] * factor:.3g} (bin)" if len(above) else "-"


def img_html(png: bytes, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def plot_spec(verdict, values_si, weights_kg=None, path: Path | None = None, *, title: str = "") -> bytes:
    """PNG of a spec's band (its control points' limits, shaded) on the percent-passing axis,
    with the sample's own cumulative curve of the spec's measure and each D with its 95%
    interval. Sizes in the spec's unit, log axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = verdict.spec
    values = np.asarray(values_si, float)
    weights = np.ones_like(values) if weights_kg is None or spec.basis == "count" else np.asarray(weights_kg, float)
    keep = np.isfinite(values) & (values > 0) & np.isfinite(weights) & (weights > 0)
    values, weights = values[keep], weights[keep]
    figure, axis = plt.subplots(figsize=(7, 4.2), dpi=110)
    percents = [p.point.percent for p in verdict.points]
    lows = [spec.to_unit(p.point.low_si) for p in verdict.points]
    highs = [spec.to_unit(p.point.high_si) for p in verdict.points]
    axis.fill_betweenx(percents, lows, highs, color="#cde", alpha=0.8, label=f"{spec.name} band")
    axis.plot(lows, percents, color="#579", lw=1)
    axis.plot(highs, percents, color="#579", lw=1)
    if len(values):
        order = np.argsort(values)
        passing = 100.0 * (np.cumsum(weights[order]) - weights[order] / 2) / weights.sum()
        axis.plot([spec.to_unit(v) for v in values[order]], passing, color="#c33", lw=2,
                  label=f"sample ({len(values)} rocks), % by {spec.basis}")
    for p in verdict.points:
        if np.isfinite(p.value_si):
            axis.errorbar([spec.to_unit(p.value_si)], [p.point.percent],
                          xerr=[[spec.to_unit(p.value_si - p.low_ci_si)], [spec.to_unit(p.high_ci_si - p.value_si)]],
                          fmt="o", color={"pass": "#282", "fail": "#c22"}.get(p.status, "#b80"), capsize=3)
    axis.set_xscale("log")
    # plain numbers on the log axis (3, 4, 6, 10 in.), not powers of ten
    from matplotlib.ticker import FormatStrFormatter

    axis.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    axis.xaxis.set_minor_formatter(FormatStrFormatter("%g"))
    axis.set_ylim(0, 102)
    axis.set_xlabel(f"{spec.measure.replace('_', ' ')} ({spec.unit})")
    axis.set_ylabel(f"percent passing by {spec.basis} (%)")
    axis.legend(loc="lower right", fontsize=8)
    axis.set_title(title or f"{spec.standard}: {spec.name}, {verdict.status}", fontsize=10)
    return figure_png(figure, path)


def spec_html(verdict, best: str, png: bytes) -> str:
    """A spec verdict as a table: per control point D and its 95% interval against the limits."""
    spec = verdict.spec
    rows = "".join(
        f"<tr><td>D{p.point.percent:g}</td><td>{spec.to_unit(p.point.low_si):.3g} - {spec.to_unit(p.point.high_si):.3g}</td>"
        f"<td>{spec.to_unit(p.value_si):.3g}</td><td>{spec.to_unit(p.low_ci_si):.3g} - {spec.to_unit(p.high_ci_si):.3g}</td>"
        f"<td>{p.status}</td></tr>" for p in verdict.points)
    return (f"<h2>{html.escape(spec.standard)}: {html.escape(spec.name)}: <b>{verdict.status.upper()}</b></h2>"
            f"<p>{verdict.sample_size} rocks counted (percent by {spec.basis}); best-matching class: "
            f"{html.escape(best)}. A control point passes when the 95% bootstrap interval of its D lies within "
            "the limits, fails when it lies outside them, and is undecided when the sample is too small to tell."
            f"</p><table><tr><th>point</th><th>limits ({spec.unit})</th><th>measured</th><th>95% interval</th>"
            f"<th>verdict</th></tr>{rows}</table><figure>{img_html(png, spec.name)}</figure>")


def write_report(out: Path, title: str, curves: list[Curve], *, pictures: dict[str, bytes] | None = None,
                 inches: bool = False, notes: list[str] = (), sections: list[str] = ()) -> Path:
    """PNG per curve and `index.html` (everything embedded) under `out`; returns the page."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, figures = [], []
    for curve in curves:
        label, factor, unit = _display(curve.size_metric, inches)
        name = f"{curve.sample_id.replace('/', '_') or 'sample'}_{curve.size_metric}.png"
        png = plot_curve(curve, out / name, inches=inches)
        figures.append(f"<figure>{img_html(png, name)}<figcaption>{html.escape(name)}</figcaption></figure>")
        d10, d50, d90 = (_size_at(curve, percent, factor) for percent in (10, 50, 90))
        rows.append(f"<tr><td>{html.escape(curve.sample_id)}</td><td>{html.escape(label)} ({unit})</td>"
                    f"<td>{curve.weighting}</td><td>{curve.sample_size}</td><td>{curve.rejected}</td>"
                    f"<td>{d10}</td><td>{d50}</td><td>{d90}</td>"
                    f"<td>{html.escape(', '.join(curve.filters))}</td></tr>")
    pictures_html = "".join(f"<figure>{img_html(png, name)}<figcaption>{html.escape(name)}</figcaption></figure>"
                            for name, png in (pictures or {}).items())
    for name, png in (pictures or {}).items():
        (out / name).write_bytes(png)
    notes_html = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    page = out / "index.html"
    page.write_text(f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;
padding:3px 8px}}figure{{display:inline-block;margin:8px}}img{{max-width:760px}}</style></head><body>
<h1>{html.escape(title)}</h1><ul>{notes_html}</ul>
{''.join(sections)}
<h2>Gradations</h2><p>D-values are read on the rocks' own cumulative curve (log size between rocks).</p>
<table><tr><th>sample</th><th>metric</th><th>weighting</th><th>particles</th><th>left out</th>
<th>D10</th><th>D50</th><th>D90</th><th>filters</th></tr>{''.join(rows)}</table>
{''.join(figures)}<h2>Pictures</h2>{pictures_html or '<p>none</p>'}</body></html>
""")
    return page
