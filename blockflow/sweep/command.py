"""`blockflow sweep FILE`: FILE is a graph file (what varies: `--vary`) or a sweep file
(`sweep:`, see plan.SweepFile); the options add to (`--vary`) or replace the file's."""

from __future__ import annotations

import argparse
import os
import sys

from ..cli import within


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run a graph many times with varied parameters (on Dask)",
        description="Run a graph once per combination of varied values (or Monte Carlo\n"
                    "sample), on a local Dask cluster or on one at --scheduler; write one\n"
                    "row per run (values, status, the scenario's metrics) into a Parquet\n"
                    "folder; a rerun with the same -o runs only the missing runs.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="SPEC: a,b,c | a:b:n (linear) | log:a:b:n | normal(mu,sigma) | uniform(a,b)\n"
               "e.g. blockflow sweep graphs/sim.yaml --vary pendulum.tip.f0=log:0.3:2:5 "
               "--vary pendulum.angle.f0=2:5:4 -o gains.parquet --plot gains.png")
    p.add_argument("file", metavar="FILE", help="a graph file, or a sweep file (sweep:)")
    p.add_argument("--vary", action="append", metavar="PATH=SPEC",
                   help="a parameter path (as --set takes it) and its values")
    p.add_argument("--samples", type=within(int, 1), metavar="N", help="Monte Carlo samples")
    p.add_argument("--seed", type=int, metavar="S", help="Monte Carlo seed (default 0)")
    p.add_argument("--metric", action="append", metavar="NAME",
                   help="a metric column (fnmatch pattern; default: every scenario figure)")
    from ..cli import _positive_seconds
    p.add_argument("--duration", type=_positive_seconds, metavar="SECONDS",
                   help="each run's length (default: the graph's run: duration)")
    p.add_argument("-o", "--output", default="sweep.parquet", metavar="FOLDER",
                   help="the results: a Parquet folder of part files (default sweep.parquet)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the results (a heat map for two "
                                                       "varied values)")
    p.add_argument("--plot-metric", metavar="NAME", help="the metric to draw (with --plot)")
    where = p.add_mutually_exclusive_group()     # --scheduler's cluster has its own workers
    where.add_argument("--workers", type=within(int, 1), metavar="N",
                       help="local worker processes (default: the core count; not with "
                            "--scheduler)")
    where.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="run on this Dask cluster instead of a local one")
    p.set_defaults(func=main)


def _missing_folder(args) -> str | None:
    """The first of -o and --plot whose folder does not exist or is not writable (checked
    before any run, as `run -o` does)."""
    for option, path in (("--output", args.output), ("--plot", args.plot)):
        if path and not os.access(os.path.dirname(os.path.abspath(path)), os.W_OK):
            return f"{option} {path}: its folder does not exist or is not writable"
    return None


def _plot_option(args) -> str | None:
    """What is wrong with --plot and --plot-metric as given (before the sweep is read)."""
    from .plot import image_format

    if args.plot_metric is not None and not args.plot:
        return f"--plot-metric {args.plot_metric}: needs --plot FILE.png (the file to draw)"
    try:
        if args.plot:
            image_format(args.plot)
    except ValueError as error:
        return str(error)
    return None


def _drawing(args, spec, sweep):
    """What --plot draws (plot.drawing), checked before any run; None without --plot."""
    from ..yamlfile import read
    from .plot import drawing

    if not args.plot:
        return None
    metric, option = args.plot_metric, "--plot-metric"
    if metric is None and spec and spec.plot.metric is not None:
        metric = spec.plot.metric
        option = f"{read(args.file).mark(('sweep', 'plot', 'metric'))}: plot: metric"
    marks = spec.plot.marks if spec else None
    where = f"{read(args.file).key_mark(('sweep', 'plot', 'marks'))}: plot: marks" if marks else ""
    return drawing(sweep, args.plot, metric, marks, option, where)


def main(args) -> int:
    from ..cli import EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK
    from . import engine, results
    from .plan import Plan, file_marks, file_vary, parse_vary, read_sweep_file
    from .plot import draw

    refused = _missing_folder(args) or _plot_option(args)
    if refused:
        print(f"blockflow: {refused}", file=sys.stderr)
        return EXIT_INVALID
    spec = read_sweep_file(args.file)
    try:
        vary = file_vary(spec, args.file) if spec else {}
        given = parse_vary(args.vary)
        vary.update(given)
    except ValueError as error:
        print(f"blockflow: {error}", file=sys.stderr)
        return EXIT_INVALID
    if not vary and not (spec and spec.cases):
        print("blockflow: nothing varies: give --vary PATH=SPEC (or a sweep file)",
              file=sys.stderr)
        return EXIT_INVALID
    try:
        marks = file_marks(spec, args.file) if spec else {}
        plan = Plan(spec.graph if spec else args.file, vary, spec.cases if spec else {},
                    args.samples or (spec.samples if spec else 1),
                    args.seed if args.seed is not None else (spec.seed if spec else 0),
                    {k: m for k, m in marks.items() if k not in given})
        sweep = engine.prepare(plan, plan.graph,
                               args.duration or (spec.duration if spec else None),
                               args.metric or (spec.metrics if spec else []))
        picture = _drawing(args, spec, sweep)
    except ValueError as error:
        print(f"blockflow: {error}", file=sys.stderr)
        return EXIT_INVALID
    for warning in picture.warnings if picture else ():
        print(f"warning: {warning}", file=sys.stderr)
    where = args.scheduler or f"a local cluster of {args.workers or 'one worker per core'}"
    print(f"sweep of {plan.graph}: {len(plan.runs)} runs of {sweep.duration:g} s on {where}",
          flush=True)

    def progress(row, done, total):
        figure = next((f"{n} {row[n]:.4g}" for n in sweep.metrics if n.endswith(
            ".rms_tip_error_m") and isinstance(row.get(n), float)), "")
        values = " ".join(f"{p}={row[p]:g}" if isinstance(row[p], float) else f"{p}={row[p]}"
                          for p in plan.names)
        what = " ".join(filter(None, [f"[{row['case']}]" if row["case"] else "", values]))
        reason = (row.get("message") or "").partition("\n")[0]
        wall = f"({row.get('wall_s') or 0:.2f} s)"
        said = " ".join(filter(None, [row["status"], figure, wall]))
        print(f"[{done}/{total}] {what}: {said}" + (f": {reason}" if reason else ""), flush=True)

    try:
        outcome = engine.run(sweep, args.output, args.workers, args.scheduler, progress)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.output}; the same command "
              f"resumes", file=sys.stderr)
        return EXIT_INTERRUPTED
    counts = ", ".join(f"{n} {s}" for s, n in sorted(outcome.statuses.items()))
    print(f"ran {outcome.ran} runs ({counts or 'none'}), skipped {outcome.skipped} already "
          f"in {args.output}")
    if plan.cases and not plan.vary:
        print(compare(results.read(args.output), list(plan.cases), list(sweep.metrics)))
    if picture is not None:
        draw(picture, results.read(args.output), sweep)
        print(f"plot of {picture.metric}: {picture.path}")
    return EXIT_OK


def compare(table, cases: list[str], metrics: list[str]) -> str:
    """The cases side by side: one line per metric, one column per case."""
    by_case = {row["case"]: row for row in table.to_pylist()}
    width = max(len(m) for m in metrics)
    cells = [[_cell(by_case.get(case, {}).get(m)) for case in cases] for m in ["status", *metrics]]
    widths = [max(len(case), *(len(row[i]) for row in cells)) for i, case in enumerate(cases)]
    lines = [" " * width + "".join(f"  {case:>{w}}" for case, w in zip(cases, widths))]
    for name, row in zip(["status", *metrics], cells):
        lines.append(f"{name:<{width}}" + "".join(f"  {c:>{w}}" for c, w in zip(row, widths)))
    return "\n".join(lines)


def _cell(value) -> str:
    return "" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)
