"""Pictures of a sweep (matplotlib, Agg): two varied values → a heat map of a metric, the
runs that fell marked ×, the other failures +, and marked points (the thesis's gains, 3.2);
one → the metric against it; Monte Carlo → a histogram of the metric and its scatter
against each drawn value. A path varied with one value is a constant (said in the title), not
an axis; an axis takes numbers, plain or with a unit as the runs read them (`2kHz`, `5ms`:
units.py), drawn in Hz or s. A sweep file's cases are each a line of its own colour (a
legend), a heat map of its own (one colour scale), or a colour in the histogram and scatter.
What is drawn (`drawing`: the format, the metric, the kind, the axes) is decided, and what
cannot be drawn refused, before the sweep runs; `draw` draws it after."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import did_you_mean
from ..units import parse_duration, parse_hertz
from .plan import spacing

FAILED_MARKERS = {"fallen": ("x", "fell"), "": ("+", "failed")}

THESIS_GAINS = {
    # thesis 3.2: the pendulum control's natural frequencies f0 [Hz] (tip, angle)
    "first guess (3.2.1, D 0.7)": {"tip.f0": 0.159, "angle.f0": 1.59},
    "best simulation (3.2.2)": {"tip.f0": 0.91514, "angle.f0": 3.18310},
}
"""Drawn on a heat map whose axes are paths ending in these (`pendulum.tip.f0`, or a
block's `control.pendulum.control.tip.f0`)."""


@dataclass(frozen=True)
class Axis:
    """A varied path as an axis: its values as numbers in one unit."""

    name: str
    unit: str
    """"Hz" or "s" when a value has a unit (`2kHz` is 2000 Hz, `5ms` 0.005 s; a plain number
    is in the param's unit), else ""."""
    numbers: dict = field(default_factory=dict)
    """A run's value as its column holds it (results.cell) → its number on the axis."""
    scale: str = "linear"

    @property
    def values(self) -> list[float]:
        return sorted(set(self.numbers.values()))

    @property
    def label(self) -> str:
        return f"{self.name} [{self.unit}]" if self.unit else self.name

    def of(self, row: dict) -> float:
        return self.numbers[row[self.name]]


@dataclass(frozen=True)
class Drawing:
    """What `--plot` draws, decided before any run (`drawing`)."""

    path: str
    metric: str
    kind: str
    """"map" (two varied values), "line" (one) or "monte carlo" (drawn values)."""
    marks: dict[str, dict[str, float]] = field(default_factory=dict)
    """The marks drawn (on a map: each gives both axes' values)."""
    axes: tuple[Axis, ...] = ()
    warnings: tuple[str, ...] = ()
    """What of the marks is not drawn, or lies outside the map (the axes extend
    to show it)."""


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
            metric_option: str = "--plot-metric", marks_option: str = "plot: marks") -> Drawing:
    """What `--plot path` draws of `sweep` (engine.Sweep), from what is known before its runs:
    the file's format, the metric (one of the sweep's float metrics; `metric_option` says where
    it was given) and the kind of picture, by what the sweep varies (one or two paths with more
    than one value, each a number, or Monte Carlo draws); the `marks` (`marks_option` says
    where they were given) not drawn or outside the axes are its warnings. ValueError saying
    what does not fit."""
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
        return Drawing(path, metric, "monte carlo", warnings=_not_on_a_map(marks, marks_option,
                                                                            "monte carlo"))
    names = [n for n in plan.names if len(plan.vary[n]) > 1]
    if len(names) not in (1, 2):
        constants = [n for n in plan.names if n not in names]
        said = f" ({', '.join(constants)}: one value, a constant)" if constants else ""
        raise ValueError(f"--plot draws one or two varied values (or Monte Carlo); this sweep "
                         f"varies {len(names)}{said}")
    axes = tuple(_axis(name, plan.vary[name], sweep.schema.field(name).type) for name in names)
    if len(axes) == 1:
        return Drawing(path, metric, "line", axes=axes,
                       warnings=_not_on_a_map(marks, marks_option, "line"))
    placed, _ = _placed(_thesis_marks(names), axes, "")   # (not asked for: nothing said)
    mine, warnings = _placed(marks or {}, axes, marks_option)
    return Drawing(path, metric, "map", {**placed, **mine}, axes, warnings)


def _axis(name: str, values: list, kind) -> Axis:
    """The axis of the path `name` varied over `values` (its column of type `kind`);
    ValueError for a value that is no number, or values of two units."""
    from .results import cell

    numbers, units = {}, {}
    for value in values:
        number, unit = _number(value)
        if number is None:
            hint = f"; vary a number in it ({name}.{next(iter(value))})" if \
                isinstance(value, dict) and value else ""
            raise ValueError(f"--plot: {name} takes {json.dumps(value, default=str)}, not a "
                             f"number: an axis of the plot is numbers (2, 2Hz, 5ms){hint}")
        numbers[cell(value, kind)] = number
        if unit:
            units.setdefault(unit, value)
    if len(units) > 1:
        raise ValueError(f"--plot: {name} takes {units['Hz']} (a frequency) and {units['s']} "
                         f"(a time): an axis has one unit")
    unit = next(iter(units), "")
    scale = spacing(sorted(numbers.values())) if unit else spacing(values)
    return Axis(name, unit, numbers, scale)


def _number(value) -> tuple[float | None, str]:
    """A varied value as (number, unit) as units.py reads it: a number (unit ""), a
    frequency in Hz (`2kHz`: 2000), a time in s (`5ms`: 0.005); (None, "") for others."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value), ""
    if not isinstance(value, str):
        return None, ""
    try:
        hertz = parse_hertz(value)         # a number for Hz or kHz, else the text itself
    except ValueError:                     # a duration, or an unknown unit
        try:
            return parse_duration(value), "s"
        except ValueError:
            return None, ""
    return (float(hertz), "Hz") if isinstance(hertz, (int, float)) else (None, "")


def _placed(marks: dict, axes: tuple[Axis, Axis], option: str):
    """The marks a heat map with `axes` draws (each gives both axes' values, > 0 on a log
    axis), and a warning for each of the others and each outside the map."""
    placed, warnings = {}, []
    for label, point in marks.items():
        missing = [a.name for a in axes if a.name not in point]
        bad = [a.name for a in axes if a.name in point and a.scale == "log" and
               not point[a.name] > 0]
        if missing or bad:
            why = f"gives no {' and no '.join(missing)} (an axis)" if missing else \
                f"{bad[0]} {point[bad[0]]:g} is not > 0 (a log axis)"
            warnings.append(f"{option} '{label}' {why}: not drawn")
            continue
        placed[label] = point
        for axis in axes:
            edges = _edges(axis.values, axis.scale)
            if not edges[0] <= point[axis.name] <= edges[-1]:
                warnings.append(f"{option} '{label}' at {axis.name} {point[axis.name]:g} "
                                f"lies outside the map ({axis.label} {edges[0]:.3g} to "
                                f"{edges[-1]:.3g}, the cells of the swept values): the axes "
                                f"extend to show it")
    return placed, tuple(warnings)


def _not_on_a_map(marks, option: str, kind: str) -> tuple[str, ...]:
    if not marks:
        return ()
    labels = ", ".join(map(repr, marks))
    return (f"{option} {labels}: marks are drawn on a heat map (two varied values), this "
            f"plot is a {kind}: not drawn"),


def default_metric(kinds: dict[str, type]) -> str:
    """The tip error's RMS, else the first float metric."""
    for name in kinds:
        if name.endswith(".rms_tip_error_m"):
            return name
    return next(n for n, k in kinds.items() if k is float)


def draw(picture: Drawing, table, sweep) -> None:
    """Draw the results `table` (pyarrow) of `sweep` as `picture` says."""
    import matplotlib.pyplot as plt

    drawn = figure(picture, table, sweep)
    drawn.savefig(picture.path, dpi=120, bbox_inches="tight")
    plt.close(drawn)


def figure(picture: Drawing, table, sweep):
    """The matplotlib Figure of the results `table` (pyarrow) of `sweep` as `picture` says
    (`draw` saves it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table.to_pylist()
    for row in rows:
        row["case"] = row.get("case") or ""
    plan = sweep.plan
    if picture.kind == "monte carlo":
        drawn = _monte_carlo(plt, rows, plan, picture.metric)
    elif picture.kind == "map":
        drawn = _heat_map(plt, rows, plan, picture)
    else:
        drawn = _line(plt, rows, plan, picture)
    constants = [f"{n} = {_text(plan.vary[n][0])}" for n in plan.names
                 if not plan.monte_carlo and len(plan.vary[n]) == 1]
    if constants:
        drawn.suptitle(", ".join(constants), fontsize=9)
    return drawn


def _text(value) -> str:
    return value if isinstance(value, str) else f"{value:g}" if isinstance(value, float) \
        else json.dumps(value, default=str)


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


def _cases(plan) -> list[str]:
    return list(plan.cases) or [""]


def _heat_map(plt, rows, plan, picture):
    """One map per case, on one colour scale."""
    metric, (x, y) = picture.metric, picture.axes
    xs, ys = x.values, y.values
    cases = _cases(plan)
    figure, panels = plt.subplots(1, len(cases), figsize=(7 + 5 * (len(cases) - 1), 5.5),
                                  squeeze=False, sharex=True, sharey=True)
    ok = [r[metric] for r in rows if _ok(r, metric)]
    low, high = (min(ok), max(ok)) if ok else (None, None)
    for axes, case in zip(panels[0], cases):
        mine = [r for r in rows if r["case"] == case]
        grid = np.full((len(ys), len(xs)), np.nan)
        failed = {}
        for row in mine:
            i, j = ys.index(y.of(row)), xs.index(x.of(row))
            if _ok(row, metric):
                grid[i, j] = row[metric]
            else:
                marker = FAILED_MARKERS.get(row["status"], FAILED_MARKERS[""])
                failed.setdefault(marker, []).append((x.of(row), y.of(row)))
        mesh = axes.pcolormesh(_edges(xs, x.scale), _edges(ys, y.scale), grid, cmap="viridis",
                               shading="flat", vmin=low, vmax=high)
        for (marker, label), points in failed.items():
            px, py = zip(*points)
            axes.scatter(px, py, marker=marker, c="red", s=60, label=label, zorder=3)
        for k, (label, point) in enumerate(picture.marks.items()):
            axes.scatter([point[x.name]], [point[y.name]], marker="o*"[k % 2], s=120,
                         facecolors="white", edgecolors="black", label=label, zorder=4)
        axes.set_xscale(x.scale)
        axes.set_yscale(y.scale)
        for axis, values in ((axes.xaxis, xs), (axes.yaxis, ys)):   # the grid's own values
            axis.set_ticks(values, [f"{v:.3g}" for v in values])
            axis.set_ticks([], minor=True)
        axes.set_xlabel(x.label)
        axes.set_ylabel(y.label)
        said = f"{case}: " if case else ""
        axes.set_title(f"{said}{metric} ({sum(_ok(r, metric) for r in mine)} of {len(mine)} "
                       f"runs ok)")
        if failed or picture.marks:
            axes.legend(loc="best", fontsize=8)
    axes.set_xlim(*_limits(x, [p[x.name] for p in picture.marks.values()]))
    axes.set_ylim(*_limits(y, [p[y.name] for p in picture.marks.values()]))
    figure.colorbar(mesh, ax=list(panels[0]), label=metric)
    return figure


def _limits(axis: Axis, marks: list[float]) -> tuple[float, float]:
    """The map's edges, widened (by a twentieth) to show the marks outside them."""
    edges = _edges(axis.values, axis.scale)
    low, high = min([edges[0], *marks]), max([edges[-1], *marks])
    if (low, high) == (edges[0], edges[-1]):
        return low, high
    if axis.scale == "log":
        margin = (high / low) ** 0.05
        return low / margin, high * margin
    margin = (high - low) * 0.05
    return low - margin, high + margin


def _line(plt, rows, plan, picture):
    """The metric against the axis: a line per case (a legend of the cases)."""
    metric, (axis,) = picture.metric, picture.axes
    figure, axes = plt.subplots(figsize=(7, 4.5))
    cases = _cases(plan)
    for k, case in enumerate(cases):
        mine = [r for r in rows if r["case"] == case]
        colour = f"C{k}"
        ok = sorted((axis.of(r), r[metric]) for r in mine if _ok(r, metric))
        if ok:
            axes.plot(*zip(*ok), "o-", color=colour, label=case or "ok")
        for row in mine:
            if not _ok(row, metric):
                axes.axvline(axis.of(row), color=colour if case else "red", alpha=0.4, ls=":")
    axes.set_xscale(axis.scale)
    axes.set_xlabel(axis.label)
    axes.set_ylabel(metric)
    failed = "dotted: failed runs, in their case's colour" if plan.cases else "red: failed runs"
    axes.set_title(f"{metric}; {failed} ({row_status(rows)})")
    if plan.cases:
        axes.legend(title="case", fontsize=8)
    return figure


def row_status(rows) -> str:
    counts = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))


def _monte_carlo(plt, rows, plan, metric):
    """A histogram of the metric and its scatter against each drawn value: a colour per case
    (a legend of the cases)."""
    drawn = [n for n, s in plan.vary.items() if not isinstance(s, list)]
    ok = [r for r in rows if _ok(r, metric)]
    figure, panels = plt.subplots(1, 1 + len(drawn), figsize=(5 * (1 + len(drawn)), 4),
                                  squeeze=False)
    panels = panels[0]
    cases = _cases(plan)
    bins = np.histogram_bin_edges([r[metric] for r in ok] or [0.0],
                                  bins=max(5, int(math.sqrt(len(ok)) or 1)))
    top = np.nanmax([r[metric] for r in ok]) if ok else 0.0
    for k, case in enumerate(cases):
        mine = [r for r in ok if r["case"] == case]
        panels[0].hist([r[metric] for r in mine], bins=bins, color=f"C{k}",
                       alpha=0.5 if plan.cases else 1.0, label=case or None)
        for axes, name in zip(panels[1:], drawn):
            axes.scatter([r[name] for r in mine], [r[metric] for r in mine], s=12,
                         color=f"C{k}", label=case or "ok")
            bad = [r for r in rows if r["case"] == case and not _ok(r, metric)]
            if bad:
                axes.scatter([r[name] for r in bad], [top] * len(bad), marker="x",
                             c="red" if not case else f"C{k}",
                             label=f"{case + ': ' if case else ''}failed (at the top)")
    panels[0].set_xlabel(metric)
    panels[0].set_ylabel("runs")
    panels[0].set_title(f"{len(ok)} of {len(rows)} runs ok ({row_status(rows)})")
    if plan.cases:
        panels[0].legend(title="case", fontsize=8)
    for axes, name in zip(panels[1:], drawn):
        if plan.cases or any(not _ok(r, metric) for r in rows):
            axes.legend(fontsize=8)
        axes.set_xlabel(f"{name} ({plan.vary[name]})")
        axes.set_ylabel(metric)
    return figure
