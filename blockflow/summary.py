"""The run summary (`blockflow run` prints it; `--summary json` for scripts): what ran, the
domains' timing as an aligned table with units (jitter only on the wall clock, where it
means something; missed ticks), warnings (recording drops, a failed recording, non-finite
values, a domain that fell behind), the recording, then each block's figures, rounded to 4
significant digits; every time in seconds since the run's start."""

from __future__ import annotations

import io
import json
import math

import numpy as np

from .units import format_seconds


def summary_data(result) -> dict:
    """The summary as data (`summary_json` makes it JSON's: `_plain`)."""
    wall = result.clock == "wall"
    domains = {}
    for name, s in result.stats.items():
        entry = {"ticks": s["ticks"], "period_s": s["period_us"] / 1e6,     # (0.17, not
                 "period_mean_s": s["period_mean_us"] / 1e6,                # 0.16999999999999998)
                 "run_us": {"p50": s["run_p50_us"], "p99": s["run_p99_us"], "max": s["run_max_us"]},
                 "overruns": s["overruns"], "missed": s["missed"]}
        if wall:
            entry["jitter_us"] = {"p50": s["jitter_p50_us"], "p99": s["jitter_p99_us"],
                                  "max": s["jitter_max_us"]}
        domains[name] = entry
    report = result.recording.report() if result.recording is not None else {}
    return {
        "graph": result.graph.loaded.path, "clock": result.clock,
        "duration_s": result.duration, "reached_s": result.simulated,
        "wall_time_s": result.wall_time, "setup_time_s": result.setup_time,
        "stopped_by": result.stopped_by,
        "error": None if result.error is None else f"{type(result.error).__name__}: {result.error}",
        "failed_block": result.failed_block,
        "domains": domains,
        "warnings": warnings(result, report),
        "recording": {k: (str(v) if k == "error" and v is not None else v)
                      for k, v in report.items()} if report.get("path") else None,
        "level_changes": [{"t": c.t, "from": c.source, "to": c.target, "event": c.event,
                           "origin": c.origin} for c in _changes(result)],
        "tuning": [{"t": (t - result.origin_ns) * 1e-9, "block": block, "param": param,
                    "old": old, "new": new}
                   for t, block, param, old, new in result.tuning],
        "blocks": {name: figures for name, figures in _figures(result).items() if figures},
    }


def summary_json(result) -> str:
    return json.dumps(_plain(summary_data(result)), indent=2, allow_nan=False)


def warnings(result, report: dict) -> list[str]:
    found = []
    for name, s in result.stats.items():
        if s["missed"]:
            found.append(f"domain {name} fell behind: {s['missed']} ticks missed")
        if s["overruns"]:
            found.append(f"domain {name}: {s['overruns']} overruns (a tick longer than its period)")
    if report.get("dropped"):
        found.append(f"recording: {report['dropped']} rows dropped (the writer fell behind), "
                     f"written as gaps")
    if report.get("error") is not None:
        found.append(f"recording failed: {report['error']} ({report['lost']} rows not written); "
                     f"what was written before reads back")
    found.extend(str(item) for item in getattr(result, "nonfinite", ()))
    for name, (rows, first) in sorted(report.get("nonfinite", {}).items()):
        found.append(f"non-finite values: {name} in {rows} rows, first at {first:.4f} s")
    for name, (first, why) in sorted(report.get("unrecordable", {}).items()):
        found.append(f"recording: {name} held a value no float64 holds ({why}), first at "
                     f"{first:.4f} s: recorded as NaN")
    return found


def summary_text(result, levels_said: bool = False) -> str:
    """`levels_said`: the safety level changes were printed as they came (`blockflow run`
    does): the safety system's figures give their number, not the list once more."""
    data = summary_data(result)
    lines = [_headline(result)]
    lines.append(_table(result, data))
    if data["warnings"]:
        lines.append("warnings:")
        lines.extend(f"  {w}" for w in data["warnings"])
    rec = data["recording"]
    if rec:
        lines.append(f"recording: {rec['path']}: {rec['signals']} signals, {rec['rows']} rows, "
                     f"{rec['bytes'] / 1e6:.2f} MB")
    if result.tuning:
        from .tune import format_change
        lines.append("tuned while running:")
        lines.extend(f"  {format_change((t - result.origin_ns, *rest))}"
                     for t, *rest in result.tuning)
    safety = result.graph.safety
    for name, figures in _figures(result).items():
        if levels_said and safety is not None and name == safety.name \
                and "level changes" in figures:
            figures = {**figures, "level changes":
                       f"{safety.changes} (said above)" if safety.changes else "none"}
        if figures:
            lines.append(f"{name}:")
            lines.extend(f"  {key}: {_fmt(value)}" for key, value in figures.items())
    return "\n".join(lines)        # the safety system is one of the blocks


SETUP_SAID = 0.1
"""A run's set-up (compile or load its domains, start its blocks) at least this long [s] is
said apart from its ticks, whose wall time the real-time factor is then of."""


def _headline(result) -> str:
    if result.setup_time >= SETUP_SAID:
        ticking = result.ticking_time
        timing = f"{ticking:.2f} s of ticks" + (
            f" ({result.simulated / ticking:.1f}x real time)" if ticking > 0 else "") + \
            f" after {result.setup_time:.2f} s of set-up"
    else:
        wall = result.wall_time
        timing = f"{wall:.2f} s wall time" + (
            f" ({result.simulated / wall:.1f}x real time)" if wall > 0 else "")
    stopped = f", stopped by {result.stopped_by} at {result.simulated:.3f} s" \
        if result.stopped_by else ""
    if result.error is not None and not result.stopped_by:
        by = f" of block '{result.failed_block}'" if result.failed_block else ""
        stopped = f", ended by an error{by} at {result.simulated:.3f} s"
    if result.clock == "wall":
        return f"ran {result.simulated:.3f} s of {result.duration:g} s on the wall clock{stopped}"
    if stopped:
        return (f"ran {result.simulated:.3f} s of {result.duration:g} s simulated in "
                f"{timing}{stopped}")
    return f"ran {result.duration:g} s simulated in {timing}"


def _table(result, data) -> str:
    from rich import box
    from rich.console import Console
    from rich.table import Table

    wall = result.clock == "wall"
    table = Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False)
    table.add_column("domain")
    table.add_column("ticks", justify="right")
    table.add_column("period", justify="right")
    table.add_column("run p50/p99/max [µs]", justify="right")
    if wall:
        table.add_column("period mean", justify="right")
        table.add_column("jitter p50/p99/max [µs]", justify="right")
    table.add_column("overruns", justify="right")
    table.add_column("missed", justify="right")
    for name, d in data["domains"].items():
        row = [name, str(d["ticks"]), format_seconds(d["period_s"]), _triple(d["run_us"])]
        if wall:
            row += [format_seconds(round(d["period_mean_s"], 9)), _triple(d["jitter_us"])]
        row += [str(d["overruns"]), str(d["missed"])]
        table.add_row(*row)
    out = io.StringIO()
    Console(file=out, width=160, color_system=None, force_terminal=False).print(table)
    return "\n".join(line.rstrip() for line in out.getvalue().splitlines() if line.strip())


def _triple(values: dict) -> str:
    return "/".join(_round(values[k]) for k in ("p50", "p99", "max"))


def _round(x: float) -> str:
    """Three significant digits, no exponent for run times (12.3, 180, 4210)."""
    if x >= 100:
        return f"{x:.0f}"
    return f"{x:.1f}" if x >= 10 else f"{x:.2f}"


def _changes(result):
    """The safety level changes, times since the run's start (as the safety system logs
    them: `SafetySystem._seconds`)."""
    safety = result.graph.safety
    return [] if safety is None else list(safety.log)


def _figures(result) -> dict[str, dict]:
    """Each block's figures."""
    return {name: block.summary() for name, block in result.blocks.items()}


def _fmt(value) -> str:
    """4 significant digits for floats, in lists and arrays too (no 16-digit poses)."""
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.4g}"
    if isinstance(value, np.ndarray) or (isinstance(value, (list, tuple)) and value
                                         and all(isinstance(v, (int, float, np.number)) for v in value)):
        return "[" + ", ".join(_fmt(v) for v in np.ravel(value).tolist()) + "]"
    return str(value)


def _plain(value):
    """JSON's own values, in lists and mappings too: a non-finite float as its text ("nan",
    "inf": JSON has none), numpy's as Python's, anything else as its text."""
    if isinstance(value, (np.ndarray, np.generic)):
        value = value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value if isinstance(value, (int, float, str, bool, type(None))) else str(value)
