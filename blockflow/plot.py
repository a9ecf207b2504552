"""Figures of a run (`blockflow plot`, `blockflow run --plots DIR`), drawn with matplotlib.

The data a figure is drawn from (`RunData`, the shape `blockflow.record.read` returns):
`frames`, one pandas DataFrame per time domain with a column `t` (seconds since the run's
start) and one column per signal component (`block.port` for a scalar, `block.port.NAME`
or `block.port.0`, `.1` … for a vector's components); `units` by column; `levels`, the
safety level changes as (t, level name). `from_result` makes it from a finished in-process
run, `read` from a recording file.

A figure (`spec.PlotSpec`, a graph's `plots:` section) has one subplot per group: signals
over time (setpoints dashed, actual values solid; time in s, units on the axis, the safety
levels as shaded, named spans) or (x, y) paths in the plane with a world's walls and boxes.
A signal is written `block.port` (all its components), `block.port[i]` or `block.port.NAME`;
`check` holds every reference of a graph's figures to the built graph (FILE:LINE:COL).

matplotlib is imported only when a figure is drawn, without pyplot (no backend, no screen:
`Figure.savefig` renders with Agg).
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass, field

import numpy as np

FORMATS = ("png", "svg", "pdf")
_INDEXED = re.compile(r"^(?P<base>.+)\[(?P<index>\d+)\]$")


@dataclass
class RunData:
    """A run's recorded signals as tables (see the module docstring)."""

    frames: dict
    """Time domain → pandas.DataFrame with `t` [s] and a column per signal component."""
    units: dict[str, str] = field(default_factory=dict)
    levels: list[tuple[float, str]] = field(default_factory=list)
    """The safety level changes: (t [s], the level entered), the start level at the start."""
    events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)


# ---- references --------------------------------------------------------------------------

def parse(reference: str) -> tuple[str, int | None]:
    """'plant.pose[1]' → ('plant.pose', 1); 'rod.phi' → ('rod.phi', None)."""
    match = _INDEXED.match(reference.strip())
    if match:
        return match.group("base"), int(match.group("index"))
    return reference.strip(), None


def group_references(group) -> list[tuple[str, tuple]]:
    """(reference, its key path inside the group) for every signal a group draws."""
    found = [(ref, (key, i)) for key in ("signals", "setpoints")
             for i, ref in enumerate(getattr(group, key))]
    found += [(ref, ("paths", i, k)) for i, pair in enumerate(group.paths)
              for k, ref in enumerate(pair)]
    return found


def signal_of(graph, reference: str) -> tuple[object, int | None]:
    """The graph's output Signal a reference draws and the component index (None: all);
    KeyError with the reason when there is none."""
    base, index = parse(reference)
    try:
        return graph.signal(base), index
    except KeyError as error:
        head, _, name = base.rpartition(".")
        try:
            signal = graph.signal(head) if head.count(".") >= 1 else None
        except KeyError:
            signal = None
        if signal is None:
            raise KeyError(error.args[0]) from None
        raise KeyError(f"'{head}' names no component '{name}' (write {head}[i])") from None


def recorded(graph, plots: dict) -> list[str]:
    """The 'block.port' signals the figures draw (to record for them)."""
    names = []
    for plot in plots.values():
        for group in plot.groups:
            for reference, _ in group_references(group):
                name = _port_of(graph, reference)
                if name not in names:
                    names.append(name)
    return names


def path_partners(graph, plots: dict) -> list[tuple[str, str]]:
    """The 'block.port' signals of each path's x and y (recorded at one rate: a path draws
    y over x at the same ticks)."""
    return [(_port_of(graph, x), _port_of(graph, y)) for plot in plots.values()
            for group in plot.groups for x, y in group.paths]


def _port_of(graph, reference: str) -> str:
    """The 'block.port' a reference draws (KeyError when there is none)."""
    name = parse(reference)[0]
    try:
        graph.signal(name)
    except KeyError as error:     # block.port.COMPONENT: the port's signal
        port = name.rpartition(".")[0]
        try:
            graph.signal(port)
        except KeyError:
            raise KeyError(f"{reference}: {error.args[0]}") from None
        name = port
    return name


_FILE_NAME = re.compile(r"[\w.-]+")


def name_problem(name: str) -> str | None:
    """Why a figure's name cannot be its file's name (DIR/NAME.EXT), None when it can: a
    plain file name of letters, digits, '_', '-' and '.', not '.' or '..'."""
    if not _FILE_NAME.fullmatch(name) or name in (".", ".."):
        return (f"plot {name!r}: a figure's name is its file's name (NAME.png in the --plots "
                f"folder): letters, digits, '_', '-' and '.', not '.' or '..'")
    return None


def check(graph, problems) -> None:
    """Every figure's name is a plain file name, every signal of the graph's `plots:` names
    an output (and an existing component), a path's x and y are single components of one
    time domain, a world file reads: else FILE:LINE:COL."""
    loaded = graph.loaded
    for name, plot in loaded.spec.plots.items():
        reason = name_problem(name)
        if reason is not None:
            problems.add(loaded.doc.key_mark(("plots", name)), reason)
        for g, group in enumerate(plot.groups):
            where = ("plots", name, "groups", g)
            domains: dict[tuple, str] = {}       # a path's (i, k) → the domain of its signal
            for reference, path in group_references(group):
                mark = loaded.doc.mark(where + path)
                if graph.safety is None and reference.startswith("safety."):
                    continue              # built without its safety system
                try:
                    signal, index = signal_of(graph, reference)
                except KeyError as error:
                    reason = str(error.args[0]).removeprefix(f"'{parse(reference)[0]}': ")
                    problems.add(mark, f"plot '{name}': '{reference}': {reason}")
                    continue
                shape = signal.shape
                if index is not None and (len(shape) != 1 or index >= shape[0]):
                    problems.add(mark, f"plot '{name}': '{reference}': no component {index} "
                                       f"(the signal has {_shape_text(shape)})")
                elif path[0] == "paths" and index is None and shape != ():
                    problems.add(mark, f"plot '{name}': '{reference}': a path's x and y are "
                                       f"single components (write {reference}[i]; the signal "
                                       f"has {_shape_text(shape)})")
                elif path[0] == "paths":
                    domains[path[1:]] = graph.domain_of.get(signal.name.rpartition(".")[0], "")
            for i, (x_ref, y_ref) in enumerate(group.paths):
                x, y = domains.get((i, 0)), domains.get((i, 1))
                if x is not None and y is not None and x != y:
                    problems.add(loaded.doc.mark(where + ("paths", i)),
                                 f"plot '{name}': path ({x_ref}, {y_ref}): x and y are "
                                 f"recorded in different time domains ({x}, {y}): a path "
                                 f"draws y over x at the same ticks")
            if group.world is not None:
                _check_world(group.world, loaded.doc.mark(where + ("world",)), name, problems)


def _check_world(path: str, mark, name: str, problems) -> None:
    from .errors import ConfigError
    from .sim.world import World

    if not os.path.isfile(path):
        problems.add(mark, f"plot '{name}': world file not found: {path}")
        return
    try:
        World.from_file(path)
    except ConfigError as error:
        problems.extend(error)


def _shape_text(shape) -> str:
    return "a scalar" if shape == () else f"shape {tuple(shape)}"


# ---- the data of a run ---------------------------------------------------------------------

def from_result(result, only=None) -> RunData:
    """The adapter from a finished in-process run (`run.Result`): its recorded signals (or
    those named in `only`), one frame per time domain, component columns, the ports' units,
    the safety level changes."""
    import pandas as pd

    graph = result.graph
    recorders = {name: rec for name, rec in result.recorders.items()
                 if only is None or name in only}
    origin = min((int(rec.times[0]) for rec in recorders.values() if rec.count), default=0)
    tables: dict[str, dict] = {}
    units: dict[str, str] = {}
    for reference, recorder in recorders.items():
        times, values = result.signal(reference)
        block, _, port = recorder.signal.name.rpartition(".")
        domain = graph.domain_of.get(block, "")
        # one table per (domain, every), named as the recording names its frames: the
        # signals of a domain decimated alike are sampled at the same ticks, others are not
        # (@10 and @11 can have as many rows, at other times)
        every = recorder.group.every
        key = domain if every == 1 else f"{domain}-every{every}"
        stamps = (recorder.times[:recorder.count] - origin) * 1e-9
        table = tables.setdefault(key, {"t": stamps})
        if not np.array_equal(table["t"], stamps):      # (not sampled alike after all)
            table = tables.setdefault(f"{key}:{reference}", {"t": stamps})
        names = _components(reference, recorder.shape, _port(graph, block, port))
        for (column, unit), series in zip(names, values.reshape(len(times), len(names)).T):
            table[column] = series
            if unit:
                units[column] = unit
    levels = []
    if graph.safety is not None:            # the start level, then every change
        log = graph.safety.log
        levels = [(0.0, log[0].source if log else graph.safety.level.label)]
        levels += [(max(0.0, change.t - origin * 1e-9), change.target) for change in log]
    frames = {name: pd.DataFrame(columns) for name, columns in tables.items()}
    return RunData(frames, units, levels, meta={"graph": os.path.abspath(graph.loaded.path)})


def _port(graph, block: str, port: str):
    instance = graph.blocks.get(block)
    try:
        outputs = type(instance).ports(instance.p)[1]
    except Exception:                  # the safety system: no declared ports
        return None
    return next((spec for spec in outputs if spec.name == port), None)


def _components(reference: str, shape: tuple, spec) -> list[tuple[str, str]]:
    """(column, unit) per component: `reference` for a scalar, `reference.NAME` (a port's
    `components`, when it names them) or `reference.i`; a port unit 'm, m, rad' is split."""
    unit = getattr(spec, "unit", "") or ""
    if shape == ():
        return [(reference, unit)]
    count = int(np.prod(shape))
    names = list(getattr(spec, "components", None) or range(count))
    parts = [part.strip() for part in unit.split(",")]
    units = parts if len(parts) == count else [unit if "," not in unit else ""] * count
    return [(f"{reference}.{name}", u) for name, u in zip(names, units)]


def read(path: str) -> RunData:
    """A recording file: what `blockflow.record.read` reads (issue 12's recording), else
    the `.npz` of `blockflow run -o` (no units, domains or levels in it)."""
    if path.endswith(".npz"):
        return read_npz(path)
    try:
        from .record import read as read_recording
    except ImportError:
        raise ValueError(f"{path}: cannot read this recording (a .npz from 'blockflow run -o', "
                         f"or a graph file to run)") from None
    return read_recording(path)


def read_npz(path: str) -> RunData:
    """`blockflow run -o rec.npz`: arrays NAME and NAME:t [ns]; one frame per distinct time
    array (the domains are not stored), components as NAME.0, NAME.1 …"""
    import pandas as pd

    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    names = [name for name in arrays if not name.endswith(":t")]
    origin = min((int(arrays[f"{n}:t"][0]) for n in names if len(arrays[f"{n}:t"])), default=0)
    tables: list[tuple[np.ndarray, dict]] = []
    for name in names:
        times = arrays[f"{name}:t"]
        table = next((columns for t, columns in tables if np.array_equal(t, times)), None)
        if table is None:
            table = {"t": (times - origin) * 1e-9}
            tables.append((times, table))
        values = arrays[name]
        names = _components(name, values.shape[1:], None)
        for (column, _), series in zip(names, values.reshape(len(times), len(names)).T):
            table[column] = series
    frames = {f"domain {i + 1}": pd.DataFrame(columns) for i, (_, columns) in enumerate(tables)}
    return RunData(frames, meta={"file": path})


def signal_aliases(loaded, plots: dict) -> dict[str, list[str]]:
    """A figure's signal → the other names the top file has for the same output: the leaf
    block's (`sub.n.y`) and the subsystems' outputs that expose it (`sub.out`), so that a
    recording holding it under one of them draws it (a signal is recorded once)."""
    exposed: dict[str, list[str]] = {}         # leaf output → the subsystem outputs of it
    for sub, scope in loaded.scope.subsystems.items():
        for port in scope.spec.outputs:
            leaf = _leaf(loaded, f"{sub}.{port}")
            if leaf is not None:
                exposed.setdefault(leaf, []).append(f"{sub}.{port}")
    names = {}
    for plot in plots.values():
        for group in plot.groups:
            for reference, _ in group_references(group):
                base = parse(reference)[0]
                port, _, component = base.rpartition(".")     # block.port.COMPONENT
                for name, suffix in ((base, ""), (port, f".{component}")):
                    leaf = _leaf(loaded, name)
                    if leaf is not None:
                        same = [n + suffix for n in [leaf, *exposed.get(leaf, [])] if n != name]
                        if same:
                            names[base] = same
                        break
    return names


def _leaf(loaded, name: str) -> str | None:
    """The leaf block's output a 'block.port' of the top file is (None: none)."""
    if name.rpartition(".")[0] in loaded.blocks:
        return name
    try:
        return str(loaded.resolve(name))
    except KeyError:
        return None


def recorded_texts(meta: dict) -> dict[str, str]:
    """The graph's files as a recording keeps them (`meta['files']`: their text when it ran,
    by absolute path; a recording of an older blockflow named them relative to the folder it
    ran in: those are left out); {} when it keeps none (an .npz)."""
    return {path: text for path, text in (meta.get("files") or {}).items()
            if os.path.isabs(path)}


def recorded_graph(meta: dict, overrides: dict | None = None):
    """The graph a recording ran, loaded from the text of its files that the recording keeps
    (as they were then, whatever they are now); None when it keeps no text of it."""
    from .load import load
    from .yamlfile import texts_in_place

    texts = recorded_texts(meta)
    if meta.get("graph") not in texts:
        return None
    with texts_in_place(texts):
        return load(meta["graph"], overrides)


def columns(data: RunData, reference: str, aliases: dict | None = None) -> list[tuple[str, str]]:
    """(frame, column) of each component a reference draws (under its own name, else under
    the first of its `aliases` that is recorded); KeyError when it is not recorded."""
    base, index = parse(reference)
    if aliases and base in aliases and not _recorded(data, base):
        base = next((name for name in aliases[base] if _recorded(data, name)), base)
    found = None                   # the signal is there, but not that component: what it has
    for frame_name, frame in data.frames.items():
        if base in frame.columns:
            if index is None:
                return [(frame_name, base)]
            found = found or f"it is a scalar (write {base})"
        parts = [c for c in frame.columns if c.startswith(base + ".")]
        if parts:
            if index is None:
                return [(frame_name, c) for c in parts]
            if index < len(parts):
                return [(frame_name, parts[index])]
            found = found or (f"it has {len(parts)} component{'s' * (len(parts) != 1)}, "
                              f"[0] … [{len(parts) - 1}]")
    if found is not None:
        raise KeyError(f"'{reference}': '{base}' is in the recording, but has no component "
                       f"{index}: {found}")
    recorded = sorted({re.sub(r"\.\d+$", "", c) for f in data.frames.values()
                       for c in f.columns if c != "t"})
    raise KeyError(f"'{reference}' is not in the recording (it has: "
                   f"{', '.join(recorded) or 'no signal'})")


def _recorded(data: RunData, base: str) -> bool:
    return any(base in f.columns or any(c.startswith(base + ".") for c in f.columns)
               for f in data.frames.values())


# ---- figures -----------------------------------------------------------------------------

def figure(data: RunData, spec, name: str = "", aliases: dict | None = None):
    """The matplotlib Figure of a `spec.PlotSpec`: one subplot per group (`aliases`: see
    `signal_aliases`)."""
    from matplotlib.figure import Figure

    groups = spec.groups
    plane = [bool(g.paths) for g in groups]
    heights = [3.0 if p else 1.0 for p in plane]
    fig = Figure(figsize=(10, 1.2 + sum(2.4 * h for h in heights)), layout="constrained")
    grid = fig.add_gridspec(len(groups), 1, height_ratios=heights)
    time_axes = []
    for i, group in enumerate(groups):
        share = time_axes[0] if time_axes and not plane[i] else None
        ax = fig.add_subplot(grid[i], sharex=share)
        if plane[i]:
            _plane(ax, data, group, aliases)
        else:
            _over_time(ax, data, group, aliases)
            time_axes.append(ax)
        if group.title:
            ax.set_title(group.title, fontsize=10, loc="left")
    colours = {}
    for k, ax in enumerate(time_axes):
        colours = _levels(ax, data)
        if k < len(time_axes) - 1:
            ax.tick_params(labelbottom=False)
    if time_axes:
        time_axes[-1].set_xlabel("t [s]")
    fig.suptitle(spec.title or name, fontsize=12)
    if time_axes and colours:
        _level_names(fig, time_axes[0], data, colours)
    return fig


def signals_spec(groups: list[list[str]], title: str = ""):
    """A PlotSpec of ad-hoc groups (`blockflow plot --signals a,b --signals c`)."""
    from .spec import PlotGroup, PlotSpec

    return PlotSpec(title=title, groups=[PlotGroup(title=", ".join(g), signals=g)
                                         for g in groups])


def _over_time(ax, data: RunData, group, aliases) -> None:
    units = []
    for style, references in (("--", group.setpoints), ("-", group.signals)):
        for reference in references:
            found = columns(data, reference, aliases)
            _say_nan(data, reference, found)
            for frame, column in found:
                table = data.frames[frame]
                label = column + (" (setpoint)" if style == "--" else "")
                ax.plot(table["t"].to_numpy(), table[column].to_numpy(), style, label=label,
                        linewidth=1.0)
                unit = data.units.get(column, "")
                if unit and unit not in units:
                    units.append(unit)
    ax.set_ylabel(f"[{', '.join(units)}]" if units else "")
    ax.grid(True, linewidth=0.3)
    _legend(ax)


def _plane(ax, data: RunData, group, aliases) -> None:
    units = []
    if group.world is not None:
        from .sim.world import World
        segments = World.from_file(group.world).segments
        for x1, y1, x2, y2 in segments:
            ax.plot([x1, x2], [y1, y2], color="0.3", linewidth=1.5)
        ax.plot([], [], color="0.3", linewidth=1.5, label=f"world ({os.path.basename(group.world)})")
    for x_ref, y_ref in group.paths:
        (fx, cx), = columns(data, x_ref, aliases)
        (fy, cy), = columns(data, y_ref, aliases)
        _say_nan(data, x_ref, [(fx, cx)])
        _say_nan(data, y_ref, [(fy, cy)])
        if fx != fy:
            raise ValueError(f"path ({x_ref}, {y_ref}): x and y are recorded in different "
                             f"time domains ({fx}, {fy})")
        table = data.frames[fx]
        x, y = table[cx].to_numpy(), table[cy].to_numpy()
        bx, by = cx.rpartition(".")[0], cy.rpartition(".")[0]
        line, = ax.plot(x, y, linewidth=1.0, label=bx if bx == by else f"({cx}, {cy})")
        if len(x):
            ax.plot(x[:1], y[:1], "o", color=line.get_color(), markersize=4)
            ax.plot(x[-1:], y[-1:], "s", color=line.get_color(), markersize=4)
        units += [data.units.get(cx, ""), data.units.get(cy, "")]
    ux = units[0] if units else ""
    uy = units[1] if len(units) > 1 else ""
    ax.set_xlabel(f"x [{ux}]" if ux else "x")
    ax.set_ylabel(f"y [{uy}]" if uy else "y")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, linewidth=0.3)
    _legend(ax, title="o start, □ end", title_fontsize=7)


def _say_nan(data: RunData, reference: str, found: list[tuple[str, str]]) -> None:
    """A warning (stderr) for the components of a reference that are NaN throughout: their
    lines are there, and empty."""
    empty = [column for frame, column in found
             if len(data.frames[frame]) and data.frames[frame][column].isna().all()]
    if not empty:
        return
    what = f"'{reference}' is" if len(empty) == len(found) else \
        f"{', '.join(repr(c) for c in empty)} {'is' if len(empty) == 1 else 'are'}"
    print(f"warning: {what} NaN throughout: nothing drawn", file=sys.stderr)


def _legend(ax, **options) -> None:
    """The axes' legend beside it, on the right: it never hides a line, and costs nothing
    to place (loc="best" searched the lines' points for the emptiest corner: half of the
    time of drawing graphs/sim.yaml's figures, 23 s of 1 kHz data)."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              **options)


def level_spans(data: RunData) -> list[tuple[float, float, str]]:
    """(start, end, level name) of every safety level the run was in, to the data's end."""
    end = max((float(f["t"].iloc[-1]) for f in data.frames.values() if len(f)), default=0.0)
    levels = sorted(data.levels, key=lambda item: item[0])
    return [(t, levels[i + 1][0] if i + 1 < len(levels) else end, name)
            for i, (t, name) in enumerate(levels) if t <= end]


def _levels(ax, data: RunData) -> dict[str, str]:
    """The safety levels as shaded spans; their colours by level."""
    from matplotlib.colors import TABLEAU_COLORS

    palette = list(TABLEAU_COLORS.values())
    colour: dict[str, str] = {}
    for start, end, level in level_spans(data):
        c = colour.setdefault(level, palette[len(colour) % len(palette)])
        ax.axvspan(start, end, color=c, alpha=0.12, linewidth=0)
    return colour


LEVEL_GAP_PX = 2
"""Room between two level names on a figure (at its dpi; more when saved at more)."""


def _level_names(fig, ax, data: RunData, colours: dict[str, str]) -> None:
    """Each level's name at its span's start (on `ax`), where it keeps clear of the name
    before it; a level with a span left unnamed is in the axes' legend instead. Decided on
    the figure laid out with every level in the legend: the legend of fewer can only widen
    the axes, which moves the names kept further apart."""
    from matplotlib.patches import Patch
    from matplotlib.transforms import blended_transform_factory

    lines, labels = ax.get_legend_handles_labels()

    def legend(levels):
        keys = [Patch(color=colours[level], alpha=0.3) for level in levels]
        _legend(ax, handles=lines + keys, labels=labels + list(levels))

    legend(colours)
    on_top = blended_transform_factory(ax.transData, ax.transAxes)
    texts = [(ax.text(start, 0.98, f" {level}", transform=on_top, rotation=90, va="top",
                      ha="left", fontsize=6, color=colours[level]), level)
             for start, _, level in level_spans(data)]
    drawn = [line for a in fig.get_axes() for line in a.get_lines() if line.get_visible()]
    for line in drawn:           # (clipped to their axes: no part of the layout, but slow)
        line.set_visible(False)
    fig.draw_without_rendering()                     # the layout, to measure the names
    for line in drawn:
        line.set_visible(True)
    unnamed, right = [], -np.inf
    for text, level in texts:
        box = text.get_window_extent()
        if box.x0 >= right + LEVEL_GAP_PX:
            right = box.x1
            continue
        text.remove()
        if level not in unnamed:
            unnamed.append(level)
    legend([level for level in colours if level in unnamed])


def write_figures(plots: dict, data: RunData, directory: str, extension: str = "png",
                  aliases: dict | None = None) -> list[str]:
    """Every figure of a graph's `plots:` as DIRECTORY/NAME.EXT; the files written. A figure
    that cannot be drawn (or whose name is no plain file name: `check`) does not stop the
    others: all are tried, then `FiguresFailed` (a ValueError) says which failed and why,
    with the files written (its `written`)."""
    os.makedirs(directory, exist_ok=True)
    written, failed = [], []
    for name, spec in plots.items():
        reason = name_problem(name)
        if reason is not None:
            failed.append((name, reason.removeprefix(f"plot {name!r}: ")))
            continue
        path = os.path.join(directory, f"{name}.{extension}")
        try:
            save(figure(data, spec, name, aliases), path)
        except (KeyError, ValueError, OSError) as error:
            said = error.args[0] if isinstance(error, KeyError) and error.args else error
            failed.append((name, str(said)))
            continue
        written.append(path)
    if failed:
        raise FiguresFailed(failed, written)
    return written


class FiguresFailed(ValueError):
    """Figures of `write_figures` that were not drawn: `failed` (name, reason) …, and the
    files that were (`written`)."""

    def __init__(self, failed: list[tuple[str, str]], written: list[str]):
        self.failed, self.written = failed, written
        said = "; ".join(f"figure '{name}' failed: {reason}" for name, reason in failed)
        drawn = f"figures written: {', '.join(written)}" if written else "no figure written"
        super().__init__(f"{said} ({drawn})")


def check_output(path: str) -> None:
    """ValueError unless the extension is a format and the folder is there to write to
    (asked before a run that the figure is drawn from, not after it)."""
    extension = os.path.splitext(path)[1].lstrip(".").lower()
    if extension not in FORMATS:
        raise ValueError(f"{path}: the extension picks the format: one of "
                         f"{', '.join('.' + f for f in FORMATS)}")
    if not os.access(os.path.dirname(os.path.abspath(path)), os.W_OK):
        raise ValueError(f"{path}: its folder does not exist or is not writable")


def make_directory(directory: str) -> None:
    """The folder the figures go to, made now (before the run); ValueError if it cannot be."""
    if os.path.exists(directory) and not os.path.isdir(directory):
        raise ValueError(f"{directory}: exists and is not a folder")
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as error:
        raise ValueError(f"{directory}: cannot be made ({error.strerror.lower()})") from None
    if not os.access(directory, os.W_OK):
        raise ValueError(f"{directory}: is not writable")


def save(fig, path: str) -> None:
    check_output(path)
    fig.savefig(path, dpi=120)
