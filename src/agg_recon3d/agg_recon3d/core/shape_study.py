"""The seed's comparison of 2D and 3D particle shape (ch. 6.3) over a particle library: for
every rock its 3D indices (3D FER = c/a of the minimum-volume box, c/b, b/a, Wadell's
sphericity) and the 2D indices (2D FER = L max / L min, circularity 4 pi A / P^2) of its
silhouette from several views, as the seed's turntable rig sees it (the rock resting on its
shortest axis, a camera 30 to 45 degrees above the table, a view every 30 degrees of
turn), plus the view straight down that a conveyor or table camera has; then the
per-rock mean, range and coefficient of variation of the 2D indices, and how well they stand
for the 3D ones over the library (correlations, the share of rocks whose mean 2D FER lies
between c/b and b/a, a least-squares factor from 2D FER to 3D FER).

Silhouettes are orthographic (a camera far from the rock, as the seed's 30 cm turntable seen
from a tripod nearly is), cast with Open3D's raycasting; the 2D indices are
agg_core.morphology2d's, the 3D ones agg_core.morphology3d's. Pure: numpy in, numbers out."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import open3d as o3d
from agg_core.errors import AggError
from agg_core.morphology2d import morphology_of_mask
from agg_core.morphology3d import Morphology3D, minimum_volume_box, morphology_of_mesh

__all__ = ["ParticleShapes", "StudyConfig", "StudyError", "StudySummary", "resting_pose", "silhouette",
           "study_particle", "summarise_study", "view_directions"]


class StudyError(AggError, ValueError):
    """A study that cannot run (no particles, a view set with no view)."""


@dataclass(frozen=True)
class StudyConfig:
    side_views: int = 12               # views around the rock, the seed's turntable turned 30 degrees each
    elevation_deg: float = 35.0        # the seed's camera: 30 to 45 degrees above the table
    top_view: bool = True              # and the view straight down (a conveyor or table camera)
    pixels: int = 256                  # silhouette pixels across the rock's longest dimension

    def __post_init__(self) -> None:
        if self.side_views < 0 or (self.side_views == 0 and not self.top_view):
            raise StudyError(f"side_views {self.side_views}, top_view {self.top_view}: no view to measure")
        if not 0.0 <= self.elevation_deg < 90.0:
            raise StudyError(f"elevation_deg {self.elevation_deg}: from 0 (level with the table) to below 90")
        if self.pixels < 32:
            raise StudyError(f"pixels {self.pixels}: at least 32 across the rock")


@dataclass
class ParticleShapes:
    """One rock: its 3D indices and its 2D indices per view (side views first, then the top)."""

    particle_id: str
    category: str
    shortest_m: float
    intermediate_m: float
    longest_m: float
    fer_3d: float                       # c / a
    elongation_3d: float                # c / b
    flatness_3d: float                  # b / a
    sphericity_3d: float
    fer_2d: list[float] = field(default_factory=list)
    circularity_2d: list[float] = field(default_factory=list)
    views: list[str] = field(default_factory=list)

    def _side(self, values: list[float]) -> np.ndarray:
        return np.array([v for v, name in zip(values, self.views) if name != "top"], float)

    def _stats(self, values: list[float], prefix: str) -> dict:
        sides = self._side(values) if any(name != "top" for name in self.views) else np.array(values, float)
        mean = float(sides.mean())
        return {f"{prefix}_mean": mean, f"{prefix}_min": float(sides.min()), f"{prefix}_max": float(sides.max()),
                f"{prefix}_cov": float(sides.std() / mean) if mean > 0 else float("nan")}

    def fer_2d_stats(self) -> dict:
        """Mean, min, max and CoV of the side views' 2D FER (of every view when there is only the top)."""
        return self._stats(self.fer_2d, "fer_2d")

    def circularity_2d_stats(self) -> dict:
        return self._stats(self.circularity_2d, "circularity_2d")

    def top(self, values: list[float]) -> float:
        return float(values[self.views.index("top")]) if "top" in self.views else float("nan")

    def row(self) -> dict:
        """The flat per-rock row of the study's table, CSV and JSON."""
        row = {k: v for k, v in asdict(self).items() if k not in ("fer_2d", "circularity_2d", "views")}
        row.update(self.fer_2d_stats())
        row.update(self.circularity_2d_stats())
        row["fer_2d_top"] = self.top(self.fer_2d)
        row["circularity_2d_top"] = self.top(self.circularity_2d)
        return row


def resting_pose(vertices: np.ndarray) -> np.ndarray:
    """Vertices turned so the rock lies as it settles on a table: the minimum-volume box's
    shortest axis (a) vertical, the longest (c) along x, centred at the box centre (the seed:
    "a particle is most likely to settle along its shortest principal axis due to gravity")."""
    box = minimum_volume_box(vertices)
    shortest, longest = box.axes[0], box.axes[2]
    rotation = np.stack([longest, np.cross(shortest, longest), shortest])      # rows: new x, y, z in old axes
    return (np.asarray(vertices, float) - box.center) @ rotation.T


def view_directions(config: StudyConfig) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, direction from the camera to the rock, image up) for every view."""
    views = []
    elevation = np.radians(config.elevation_deg)
    for k in range(config.side_views):
        azimuth = 2 * np.pi * k / config.side_views
        towards = -np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
        views.append((f"side_{round(np.degrees(azimuth)):03d}", towards, np.array([0.0, 0.0, 1.0])))
    if config.top_view:
        views.append(("top", np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])))
    return views


def silhouette(scene: o3d.t.geometry.RaycastingScene, vertices: np.ndarray, towards: np.ndarray, up: np.ndarray,
               pixels: int) -> tuple[np.ndarray, float]:
    """(mask, m per pixel): the rock's orthographic silhouette seen along `towards`, `pixels`
    across its longest dimension plus a 2-pixel margin (a ray per pixel centre)."""
    towards = towards / np.linalg.norm(towards)
    right = np.cross(towards, up)
    right /= np.linalg.norm(right)
    image_up = np.cross(right, towards)
    u, v = vertices @ right, vertices @ image_up
    step = float(np.ptp(vertices, axis=0).max()) / pixels
    width = int(np.ceil(np.ptp(u) / step)) + 4
    height = int(np.ceil(np.ptp(v) / step)) + 4
    column = u.min() + (np.arange(width) - 1.5) * step
    row = v.max() - (np.arange(height) - 1.5) * step              # image rows go down
    grid_u, grid_v = np.meshgrid(column, row)
    behind = float(np.abs(vertices @ towards).max()) + step
    origins = grid_u[..., None] * right + grid_v[..., None] * image_up - behind * towards
    rays = np.concatenate([origins, np.broadcast_to(towards, origins.shape)], axis=-1).astype(np.float32)
    hits = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    return np.isfinite(hits), step


def study_particle(particle_id: str, category: str, vertices: np.ndarray, faces: np.ndarray,
                   config: StudyConfig = StudyConfig(), morphology: Morphology3D | None = None) -> ParticleShapes:
    """One rock's 3D indices (`morphology` as stored with the library, else measured on the
    mesh) and its silhouettes' 2D indices from every view of `config`."""
    morphology = morphology or morphology_of_mesh(vertices, faces)
    a, b, c = (morphology.shortest_dimension_m, morphology.intermediate_dimension_m, morphology.longest_dimension_m)
    resting = resting_pose(vertices)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(resting.astype(np.float32)), o3d.core.Tensor(np.asarray(faces, np.uint32)))
    shapes = ParticleShapes(particle_id, category, a, b, c, c / a, c / b, b / a, morphology.sphericity)
    for name, towards, up in view_directions(config):
        mask, step = silhouette(scene, resting, towards, up, config.pixels)
        view = morphology_of_mask(mask, step)
        shapes.fer_2d.append(float(view.flat_elongated_ratio))
        shapes.circularity_2d.append(float(view.circularity))
        shapes.views.append(name)
    return shapes


@dataclass(frozen=True)
class StudySummary:
    particles: int
    views: int
    fer_3d_mean: float
    fer_2d_mean: float                    # of the rocks' mean side-view 2D FER
    fer_3d_above_2d_share: float          # rocks whose 3D FER exceeds their mean 2D FER
    fer_pearson: float                    # mean 2D FER against 3D FER
    fer_spearman: float
    fer_top_pearson: float                # the top view's 2D FER against 3D FER
    fer_2d_in_envelope_share: float       # mean 2D FER between c/b and b/a (the seed's fig. 6-8)
    fer_2d_max_within_10pct_share: float  # the best view's 2D FER within 10% of 3D FER
    fer_factor: float                     # least squares, through the origin: 3D FER ~ factor x mean 2D FER
    fer_factor_rms_error: float           # of 3D FER predicted by the factor
    sphericity_mean: float
    circularity_mean: float
    sphericity_above_circularity_share: float
    roundness_pearson: float              # mean circularity against sphericity
    roundness_spearman: float
    fer_cov_mean: float                   # mean CoV of 2D FER over views
    circularity_cov_mean: float
    fer_cov_trend_spearman: float         # CoV of 2D FER against 3D FER (seed: it grows with 3D FER)
    circularity_cov_trend_spearman: float  # CoV of circularity against sphericity (seed: it falls)

    def as_dict(self) -> dict:
        return asdict(self)


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.corrcoef(x, y)[0, 1]) if len(x) > 2 and np.ptp(x) > 0 and np.ptp(y) > 0 else float("nan")


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    import scipy.stats

    return float(scipy.stats.spearmanr(x, y).statistic) if len(x) > 2 and np.ptp(x) > 0 and np.ptp(y) > 0 else float("nan")


def summarise_study(shapes: list[ParticleShapes]) -> StudySummary:
    """The library-wide comparison (the seed's section 6.3 findings, as numbers)."""
    if not shapes:
        raise StudyError("no particles to summarise")
    rows = [s.row() for s in shapes]
    column = lambda name: np.array([r[name] for r in rows], float)      # noqa: E731
    fer3, fer2, top = column("fer_3d"), column("fer_2d_mean"), column("fer_2d_top")
    elongation, flatness = column("elongation_3d"), column("flatness_3d")
    sphericity, circularity = column("sphericity_3d"), column("circularity_2d_mean")
    low, high = np.minimum(elongation, flatness), np.maximum(elongation, flatness)
    factor = float(fer2 @ fer3 / (fer2 @ fer2))
    finite_top = np.isfinite(top)
    return StudySummary(
        particles=len(shapes), views=len(shapes[0].views),
        fer_3d_mean=float(fer3.mean()), fer_2d_mean=float(fer2.mean()),
        fer_3d_above_2d_share=float(np.mean(fer3 > fer2)),
        fer_pearson=_pearson(fer2, fer3), fer_spearman=_spearman(fer2, fer3),
        fer_top_pearson=_pearson(top[finite_top], fer3[finite_top]) if finite_top.any() else float("nan"),
        fer_2d_in_envelope_share=float(np.mean((fer2 >= low) & (fer2 <= high))),
        fer_2d_max_within_10pct_share=float(np.mean(np.abs(column("fer_2d_max") / fer3 - 1) <= 0.10)),
        fer_factor=factor, fer_factor_rms_error=float(np.sqrt(np.mean((factor * fer2 - fer3) ** 2))),
        sphericity_mean=float(sphericity.mean()), circularity_mean=float(circularity.mean()),
        sphericity_above_circularity_share=float(np.mean(sphericity > circularity)),
        roundness_pearson=_pearson(circularity, sphericity), roundness_spearman=_spearman(circularity, sphericity),
        fer_cov_mean=float(column("fer_2d_cov").mean()), circularity_cov_mean=float(column("circularity_2d_cov").mean()),
        fer_cov_trend_spearman=_spearman(fer3, column("fer_2d_cov")),
        circularity_cov_trend_spearman=_spearman(sphericity, column("circularity_2d_cov")))


def _sorted_by(shapes: list[ParticleShapes], key: str) -> list[dict]:
    return sorted((s.row() for s in shapes), key=lambda r: r[key])


def _index_figure(rows: list[dict], three_d: str, two_d: str, label_3d: str, label_2d: str, title: str):
    """The seed's fig. 6-7: the 3D index per rock (sorted), the mean 2D index over the views
    with its range, and below the 2D index's coefficient of variation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(1, len(rows) + 1)
    mean = np.array([r[f"{two_d}_mean"] for r in rows])
    low, high = mean - [r[f"{two_d}_min"] for r in rows], np.array([r[f"{two_d}_max"] for r in rows]) - mean
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    top.plot(x, [r[three_d] for r in rows], "o-", color="tab:red", markersize=4, label=label_3d)
    top.errorbar(x, mean, yerr=[low, high], fmt="s", color="tab:blue", markersize=3, capsize=2, elinewidth=0.8,
                 label=f"{label_2d}, mean of the views (bars: min to max)")
    top.set_ylabel("index")
    top.set_title(title)
    top.legend(fontsize=8)
    bottom.bar(x, [100 * r[f"{two_d}_cov"] for r in rows], color="tab:gray")
    bottom.set_ylabel(f"CoV of {label_2d} (%)")
    bottom.set_xlabel(f"rock, sorted by {label_3d}")
    return figure


def _ratio_figure(rows: list[dict]):
    """The seed's fig. 6-8: the mean 2D FER against c/a, c/b and b/a, rocks sorted by 3D FER."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(1, len(rows) + 1)
    figure, axes = plt.subplots(figsize=(9, 4))
    for key, style, label in (("fer_3d", "o-", "c/a (3D FER)"), ("elongation_3d", "^--", "c/b"),
                              ("flatness_3d", "v--", "b/a"), ("fer_2d_mean", "s-", "mean 2D FER")):
        axes.plot(x, [r[key] for r in rows], style, markersize=3.5, linewidth=1, label=label)
    axes.set_xlabel("rock, sorted by 3D FER")
    axes.set_ylabel("ratio")
    axes.set_title("Mean 2D FER and the ratios of the 3D principal dimensions")
    axes.legend(fontsize=8)
    return figure


def _scatter_figure(rows: list[dict], summary: StudySummary):
    """Each rock's 2D index against its 3D one, with the 1:1 line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 4.2))
    pairs = ((left, "fer_2d_mean", "fer_3d", "mean 2D FER", "3D FER", summary.fer_pearson),
             (right, "circularity_2d_mean", "sphericity_3d", "mean 2D circularity", "3D sphericity",
              summary.roundness_pearson))
    for axes, x_key, y_key, x_label, y_label, r in pairs:
        x, y = [row[x_key] for row in rows], [row[y_key] for row in rows]
        axes.scatter(x, y, s=12)
        limits = [min(min(x), min(y)) * 0.95, max(max(x), max(y)) * 1.05]
        axes.plot(limits, limits, "k:", linewidth=1, label="1:1")
        axes.set_xlabel(x_label)
        axes.set_ylabel(y_label)
        axes.set_title(f"Pearson r = {r:.2f}")
        axes.legend(fontsize=8)
    return figure


#: the per-rock table's columns: (row key, heading, format)
TABLE_COLUMNS = (("particle_id", "rock", "{}"), ("category", "category", "{}"),
                 ("shortest_m", "a (mm)", "mm"), ("intermediate_m", "b (mm)", "mm"), ("longest_m", "c (mm)", "mm"),
                 ("fer_3d", "3D FER c/a", "{:.2f}"), ("elongation_3d", "c/b", "{:.2f}"), ("flatness_3d", "b/a", "{:.2f}"),
                 ("fer_2d_mean", "2D FER mean", "{:.2f}"), ("fer_2d_min", "min", "{:.2f}"),
                 ("fer_2d_max", "max", "{:.2f}"), ("fer_2d_cov", "CoV", "pct"), ("fer_2d_top", "2D FER top", "{:.2f}"),
                 ("sphericity_3d", "sphericity", "{:.3f}"), ("circularity_2d_mean", "circularity mean", "{:.3f}"),
                 ("circularity_2d_min", "min", "{:.3f}"), ("circularity_2d_max", "max", "{:.3f}"),
                 ("circularity_2d_cov", "CoV", "pct"), ("circularity_2d_top", "circularity top", "{:.3f}"))


def _cell(value, style: str) -> str:
    if style == "mm":
        return f"{1000 * value:.1f}"
    if style == "pct":
        return f"{100 * value:.1f}%"
    return style.format(value)


def summary_lines(summary: StudySummary, config: StudyConfig) -> list[str]:
    """The study's findings in words, each with its number (printed and on the page)."""
    s = summary
    views = f"{config.side_views} views {config.elevation_deg:g} degrees above the table" + (
        " and one from the top" if config.top_view else "")
    return [
        f"{s.particles} rocks, each resting on its shortest axis, seen in {views} "
        f"({config.pixels} px across the longest dimension; means and CoV over the side views)",
        f"3D FER mean {s.fer_3d_mean:.2f}, mean 2D FER {s.fer_2d_mean:.2f}: 3D FER above the mean 2D FER for "
        f"{100 * s.fer_3d_above_2d_share:.0f}% of the rocks",
        f"mean 2D FER against 3D FER: Pearson r {s.fer_pearson:.2f}, Spearman {s.fer_spearman:.2f}; the top view's "
        f"2D FER: Pearson r {s.fer_top_pearson:.2f}",
        f"mean 2D FER between c/b and b/a (the seed's fig. 6-8 envelope): {100 * s.fer_2d_in_envelope_share:.0f}% "
        f"of the rocks; the best view's 2D FER within 10% of 3D FER: {100 * s.fer_2d_max_within_10pct_share:.0f}%",
        f"3D FER ~ {s.fer_factor:.2f} x mean 2D FER (least squares through the origin; RMS error "
        f"{s.fer_factor_rms_error:.2f})",
        f"sphericity mean {s.sphericity_mean:.3f}, mean circularity {s.circularity_mean:.3f}: sphericity above it for "
        f"{100 * s.sphericity_above_circularity_share:.0f}% of the rocks; Pearson r {s.roundness_pearson:.2f}, "
        f"Spearman {s.roundness_spearman:.2f}",
        f"CoV over the views: 2D FER {100 * s.fer_cov_mean:.1f}%, circularity {100 * s.circularity_cov_mean:.1f}%; "
        f"Spearman of the 2D FER CoV with 3D FER {s.fer_cov_trend_spearman:+.2f}, of the circularity CoV with "
        f"sphericity {s.circularity_cov_trend_spearman:+.2f}",
    ]


def write_study_report(out, shapes: list[ParticleShapes], summary: StudySummary, config: StudyConfig,
                       *, title: str = "2D and 3D particle shape") -> dict[str, object]:
    """index.html (self-contained), the figures as PNG, rocks.csv and study.json under `out`;
    returns the paths written by name."""
    import csv
    import html
    from pathlib import Path

    from agg_core.jsonio import dump_json
    from agg_core.report import figure_png, img_html

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    by_fer, by_sphericity = _sorted_by(shapes, "fer_3d"), _sorted_by(shapes, "sphericity_3d")
    figures = {
        "fer_2d_3d.png": _index_figure(by_fer, "fer_3d", "fer_2d", "3D FER", "2D FER",
                                       "3D FER and 2D FER from the views (seed fig. 6-7a)"),
        "roundness_2d_3d.png": _index_figure(by_sphericity, "sphericity_3d", "circularity_2d", "3D sphericity",
                                             "2D circularity", "3D sphericity and 2D circularity (seed fig. 6-7b)"),
        "fer_ratios.png": _ratio_figure(by_fer),
        "scatter.png": _scatter_figure(by_fer, summary),
    }
    pngs = {name: figure_png(figure, out / name) for name, figure in figures.items()}
    rows = [s.row() for s in shapes]
    with open(out / "rocks.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    dump_json(out / "study.json", {"config": asdict(config), "summary": summary.as_dict(),
                                   "rocks": [{**s.row(), "views": s.views, "fer_2d": s.fer_2d,
                                              "circularity_2d": s.circularity_2d} for s in shapes]})
    head = "".join(f"<th>{html.escape(heading)}</th>" for _, heading, _ in TABLE_COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(row[key], style))}</td>" for key, _, style in TABLE_COLUMNS)
                   + "</tr>" for row in by_fer)
    findings = "".join(f"<li>{html.escape(line)}</li>" for line in summary_lines(summary, config))
    pictures = "".join(f"<figure>{img_html(png, name)}<figcaption>{html.escape(name)}</figcaption></figure>"
                       for name, png in pngs.items())
    page = out / "index.html"
    page.write_text(f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse;font-size:90%}}td,th{{border:1px solid
#bbb;padding:2px 6px;text-align:right}}figure{{display:inline-block;margin:8px}}img{{max-width:900px}}</style></head>
<body><h1>{html.escape(title)}</h1><p>The seed's comparison of multi-view 2D and 3D shape (ch. 6.3): 2D FER =
L max / L min of a view's silhouette, circularity = 4&pi;A/P&sup2;; 3D FER = c/a of the minimum-volume box,
sphericity = (36&pi;V&sup2;)<sup>1/3</sup>/S.</p><ul>{findings}</ul>{pictures}
<h2>Rocks</h2><p>Sorted by 3D FER; 2D means, ranges and CoV over the side views; "top": the view straight down.</p>
<table><tr>{head}</tr>{body}</table></body></html>
""")
    return {"page": page, "csv": out / "rocks.csv", "json": out / "study.json", **{n: out / n for n in pngs}}
