"""Pictures of a sweep (matplotlib, Agg): two varied values → a heat map of a metric, the
runs that fell marked ×, the other failures +, and marked points (the thesis's gains, 3.2);
one → the metric against it; Monte Carlo → a histogram of the metric and its scatter
against each drawn value. What is drawn (`drawing`: the format, the metric, the kind) is
decided, and what cannot be drawn refused, before the sweep runs; `draw` draws it after."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import did_you_mean

FAILED_MARKERS = {"fallen": ("x", "fell"), "": ("+", "failed")}

THESIS_GAINS = {
    # thesis 3.2: the pendulum control's natural frequencies f0 [Hz] (tip, angle)
    "first guess (3.2.1, D 0.7)": {"tip.f0": 0.159, "angle.f0": 1.59},
    "best simulation (3.2.2)": {"tip.f0": 0.91514, "angle.f0": 3.18310},
}
"""Drawn on a heat map whose axes are paths ending in these (`pendulum.tip.f0`, or a
block's `control.pendulum.control.tip.f0`)."""


@dataclass(frozen=True)
class Drawing:
    """What `--plot` draws, decided before any run (`drawing`)."""

    path: str
    metric: str
    kind: str
    """"map" (two varied values), "line" (one) or "monte carlo" (drawn values)."""
    marks: dict[str, dict[str, float]] = field(default_factory=dict)


def image_format(path: str) -> str:
    """The format of the image file `path` (its extension: png, svg, pdf, ...), one that
    matplotlib writes; ValueError otherwise."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    extension = os.path.splitext(path)[1][1:].lower()
    if extension not in formats:
        said = f"'.{extension}' is not an image format matplotlib writes" if extension else \
            "no extension to tell its format"
        raise ValueError(f"--plot {path}: {said}; the formats: {', '.join(sorted(formats))}")
    return extension


def drawing(sweep, path: str, metric: str | None = None,
            marks: dict[str, dict[str, float]] | None = None,
            metric_option: str = "--plot-metric") -> Drawing:
    """What `--plot path` draws of `sweep` (engine.Sweep), from what is known before its runs:
    the file's format, the metric (one of the sweep's float metrics; `metric_option` says where
    it was given) and the kind of picture, by what the sweep varies (one or two paths whose
    values are numbers, or Monte Carlo draws). ValueError saying what does not fit."""
    image_format(path)
    floats = [n for n, k in sweep.metrics.items() if k is float]
    if metric is None:
        if not floats:
            raise ValueError(f"--plot {path}: the sweep has no float metric to draw (its "
                             f"metrics: {', '.join(sweep.metrics)})")
        metric = default_metric(sweep.metrics)
    elif metric not in floats:
        raise ValueError(f"{metric_option} {metric}: not a float metric of this sweep"
                         f"{did_you_mean(metric, floats)}; its float metrics: "
                         f"{', '.join(floats) or 'none'}")
    plan = sweep.plan
    if plan.monte_carlo:
        return Drawing(path, metric, "monte carlo")
    names = plan.names
    if len(names) not in (1, 2):
        raise ValueError(f"--plot draws one or two varied values (or Monte Carlo); this sweep "
                         f"varies {len(names)}")
    for name in names:
        odd = [v for v in plan.vary[name] if not _numeric([v])]
        if odd:
            hint = f"; vary a number in it ({name}.{next(iter(odd[0]))})" if \
                isinstance(odd[0], dict) and odd[0] else ""
            raise ValueError(f"--plot: {name} takes {json.dumps(odd[0], default=str)}, not a "
                             f"number: an axis of the plot is numbers{hint}")
    if len(names) == 1:
        return Drawing(path, metric, "line")
    return Drawing(path, metric, "map", {**_thesis_marks(names), **(marks or {})})


def default_metric(kinds: dict[str, type]) -> str:
    """The tip error's RMS, else the first float metric."""
    for name in kinds:
        if name.endswith(".rms_tip_error_m"):
            return name
    return next(n for n, k in kinds.items() if k is float)


def draw(picture: Drawing, table, sweep) -> None:
    """Draw the results `table` (pyarrow) of `sweep` as `picture` says."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table.to_pylist()
    if picture.kind == "monte carlo":
        figure = _monte_carlo(plt, rows, sweep.plan, picture.metric)
    elif picture.kind == "map":
        figure = _heat_map(plt, rows, sweep.plan, picture.metric, picture.marks)
    else:
        figure = _line(plt, rows, sweep.plan, picture.metric)
    figure.savefig(picture.path, dpi=120, bbox_inches="tight")
    plt.close(figure)


def plot(table, sweep, path: str, metric: str | None = None,
         marks: dict[str, dict[str, float]] | None = None) -> str:
    """Draw the results `table` (pyarrow) of `sweep` into `path`; returns the metric drawn."""
    picture = drawing(sweep, path, metric, marks)
    draw(picture, table, sweep)
    return picture.metric


def _thesis_marks(names):
    marks = {}
    for label, point in THESIS_GAINS.items():
        where = {}
        for name in names:
            for suffix, value in point.items():
                if name == suffix or name.endswith("." + suffix):
                    where[name] = value
        if len(where) == 2:
            marks[label] = where
    return marks


def _ok(row, metric):
    value = row.get(metric)
    return row["status"] == "ok" and value is not None and math.isfinite(value)


def _edges(values, scale):
    """Cell edges around sorted centres (geometric midpoints on a log axis)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] * 0.9, v[0] * 1.1]) if scale == "log" else \
            np.array([v[0] - 0.5, v[0] + 0.5])
    if scale == "log":
        mid = np.sqrt(v[1:] * v[:-1])
        return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _numeric(values):
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _heat_map(plt, rows, plan, metric, marks):
    x_name, y_name = plan.names
    xs, ys = sorted(set(plan.vary[x_name])), sorted(set(plan.vary[y_name]))  # numbers: drawing
    grid = np.full((len(ys), len(xs)), np.nan)
    figure, axes = plt.subplots(figsize=(7, 5.5))
    failed = {}
    for row in rows:
        i, j = ys.index(row[y_name]), xs.index(row[x_name])
        if _ok(row, metric):
            grid[i, j] = row[metric]
        else:
            marker = FAILED_MARKERS.get(row["status"], FAILED_MARKERS[""])
            failed.setdefault(marker, []).append((row[x_name], row[y_name]))
    mesh = axes.pcolormesh(_edges(xs, plan.scale(x_name)), _edges(ys, plan.scale(y_name)),
                           grid, cmap="viridis", shading="flat")
    figure.colorbar(mesh, ax=axes, label=metric)
    for (marker, label), points in failed.items():
        px, py = zip(*points)
        axes.scatter(px, py, marker=marker, c="red", s=60, label=label, zorder=3)
    for k, (label, point) in enumerate(marks.items()):
        if x_name in point and y_name in point:
            axes.scatter([point[x_name]], [point[y_name]], marker="o*"[k % 2], s=120,
                         facecolors="white", edgecolors="black", label=label, zorder=4)
    axes.set_xscale(plan.scale(x_name))
    axes.set_yscale(plan.scale(y_name))
    for axis, values in ((axes.xaxis, xs), (axes.yaxis, ys)):   # the grid's own values
        axis.set_ticks(values, [f"{v:.3g}" for v in values])
        axis.set_ticks([], minor=True)
    axes.set_xlabel(x_name)
    axes.set_ylabel(y_name)
    axes.set_title(f"{metric} ({sum(map(lambda r: _ok(r, metric), rows))} of {len(rows)} "
                   f"runs ok)")
    if failed or marks:
        axes.legend(loc="best", fontsize=8)
    return figure


def _line(plt, rows, plan, metric):
    (name,) = plan.names
    figure, axes = plt.subplots(figsize=(7, 4.5))
    ok = sorted((r[name], r[metric]) for r in rows if _ok(r, metric))
    if ok:
        axes.plot(*zip(*ok), "o-", label="ok")
    for row in rows:
        if not _ok(row, metric):
            axes.axvline(row[name], color="red", alpha=0.4, ls=":")
    axes.set_xscale(plan.scale(name))
    axes.set_xlabel(name)
    axes.set_ylabel(metric)
    axes.set_title(f"{metric}; red: failed runs ({row_status(rows)})")
    return figure


def row_status(rows) -> str:
    counts = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))


def _monte_carlo(plt, rows, plan, metric):
    drawn = [n for n, s in plan.vary.items() if not isinstance(s, list)]
    ok = [r for r in rows if _ok(r, metric)]
    figure, panels = plt.subplots(1, 1 + len(drawn), figsize=(5 * (1 + len(drawn)), 4),
                                  squeeze=False)
    panels = panels[0]
    panels[0].hist([r[metric] for r in ok], bins=max(5, int(math.sqrt(len(ok)) or 1)))
    panels[0].set_xlabel(metric)
    panels[0].set_ylabel("runs")
    panels[0].set_title(f"{len(ok)} of {len(rows)} runs ok ({row_status(rows)})")
    for axes, name in zip(panels[1:], drawn):
        axes.scatter([r[name] for r in ok], [r[metric] for r in ok], s=12, label="ok")
        bad = [r for r in rows if not _ok(r, metric)]
        if bad:
            axes.scatter([r[name] for r in bad],
                         [np.nanmax([r[metric] for r in ok]) if ok else 0.0] * len(bad),
                         marker="x", c="red", label="failed (at the top)")
            axes.legend(fontsize=8)
        axes.set_xlabel(f"{name} ({plan.vary[name]})")
        axes.set_ylabel(metric)
    return figure
