"""Command line: blockflow validate | run | tune | export | plot | graph | blocks | safety |
emulate | sweep (also `python -m blockflow`)."""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import os
import json
import math
import re
import shutil
import signal
import sys
import textwrap
import threading

from . import __version__
from .errors import ConfigError
from .progress import Monitor
from .units import format_seconds

EXIT_OK, EXIT_INVALID, EXIT_FAILED, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
"""Exit codes (README.md): ok; invalid input (a graph, an argument); the run failed (a device,
a block, a NaN); an internal error (a bug: the only exit with a traceback); interrupted."""


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error as invalid input: exit 1 (argparse's own 2 is 'run failed')."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message}\n")


def _overrides(pairs: list[str]) -> dict[str, str]:
    result = {}
    for pair in pairs or ():
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise SystemExit(f"blockflow: --set expects PATH=VALUE, got {pair!r}")
        result[name.strip()] = value
    return result


@contextlib.contextmanager
def _no_gc():
    """Building a graph allocates a tree of many small objects and frees nothing: without
    the cyclic garbage collector's passes over it a 20,000-block graph builds ~40% faster."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def cmd_validate(args) -> int:
    from .graph import build_file

    status = EXIT_OK
    for path in args.files:
        try:
            with _no_gc():
                graph = build_file(path, _overrides(args.set))
        except ConfigError as error:
            print(error, file=sys.stderr)
            status = EXIT_INVALID
            continue
        counts = ", ".join(f"{name} {len(d.order)} blocks @ {format_seconds(d.period)}"
                           for name, d in graph.domains.items())
        print(f"{path}: ok ({counts})")
    return status


def _recorded_args(values: list[str] | None) -> list[tuple[str, int]]:
    """`--record a,b --record c@10`: (signal, every) pairs."""
    pairs = []
    for value in values or ():
        for item in filter(None, (part.strip() for part in value.split(","))):
            name, _, every = item.partition("@")
            try:
                count = int(every) if every else 1
            except ValueError:
                count = 0
            if count < 1:
                raise SystemExit(f"blockflow: --record {item}: after @ a number of ticks >= 1")
            pairs.append((name, count))
    return pairs


def cmd_run(args) -> int:
    from .graph import build_file
    from .record import file_format
    from .run import Executor
    from .spec import RecordSpec

    extra = _recorded_args(args.record)
    try:
        with _no_gc():
            graph = build_file(args.file, _overrides(args.set))
    except ConfigError as error:
        print(error, file=sys.stderr)
        print(f"{args.file}: not started: the graph is invalid", file=sys.stderr)
        return EXIT_INVALID
    spec = graph.loaded.spec
    run_spec = spec.run
    duration = args.duration if args.duration is not None else run_spec.duration
    clock = args.clock or run_spec.clock
    if duration is None:
        duration = 10.0
    record = spec.record if isinstance(spec.record, RecordSpec) else RecordSpec()
    output = args.output or record.file
    if extra and not output:
        print("blockflow: --record needs a file to record to: -o FILE.mcap (or record: {file:} "
              "in the graph)", file=sys.stderr)
        return EXIT_INVALID
    if output:
        try:
            fmt = file_format(output)
        except ValueError as error:
            print(f"blockflow: --output {error}", file=sys.stderr)
            return EXIT_INVALID
    if args.flush is not None and (not output or fmt != "mcap"):
        print("blockflow: --flush is how often an MCAP recording is written: give -o FILE.mcap",
              file=sys.stderr)
        return EXIT_INVALID
    if output:
        if _no_folder_for("--output", output):
            return EXIT_INVALID
        if os.path.isdir(output):
            print(f"blockflow: --output {output}: is a folder", file=sys.stderr)
            return EXIT_INVALID
    executor = Executor(graph, compile=True if args.compile else None)
    plotted, partners = [], []
    if args.plots:
        if not spec.plots:
            print(f"blockflow: --plots: {args.file} declares no figures (plots:)", file=sys.stderr)
            return EXIT_INVALID
        from .plot import make_directory
        try:
            make_directory(args.plots)
        except ValueError as error:
            print(f"blockflow: --plots {error}", file=sys.stderr)
            return EXIT_INVALID
    if spec.plots and (args.plots or output):   # a recording draws the graph's figures later
        from .plot import path_partners, recorded
        plotted = recorded(graph, spec.plots)
        if not args.plots:                  # (not asked for: none the recorder cannot take)
            explicit = {_flat(graph, r) for r, *_ in spec.recorded()} | \
                {_flat(graph, r) for r, _ in extra}
            left = [r for r in plotted
                    if not _shape_known(graph, r) and _flat(graph, r) not in explicit]
            plotted = [r for r in plotted if r not in left]
            if left:
                print(f"warning: {output}: not recorded for the figures: {', '.join(left)} "
                      f"(no port declares their shape; --record them if they hold numbers)",
                      file=sys.stderr)
        partners = path_partners(graph, spec.plots)
    asked = [(r, e) for r, e, _ in spec.recorded()] + extra if output else []
    wanted, clash = _plotted_rates(graph, asked, plotted, partners)
    if clash and args.plots:            # (a recording alone: that path is not drawn later)
        (x, y), rates = clash
        print(f"blockflow: plots: path ({x}, {y}) is recorded at two rates (every "
              f"{rates[0]}, every {rates[1]} ticks): a path draws y over x at the same ticks; "
              f"record both alike", file=sys.stderr)
        return EXIT_INVALID
    if output and not wanted:
        print(f"warning: {output}: no signal is recorded (the graph's record: list, --record, "
              f"plots:): the file holds the run's metadata and events only", file=sys.stderr)
    for reference, every in wanted:
        try:
            executor.record(reference, every)
        except KeyError as error:
            print(f"blockflow: --record {reference}: {error.args[0]}", file=sys.stderr)
            return EXIT_INVALID
    if output:
        if fmt == "mcap":
            executor.record_to(output, args.flush or record.flush,
                               {"command": " ".join(["blockflow", *sys.argv[1:]]),
                                "duration_s": duration, "set": json.dumps(args.set or [])},
                               record.stamps)
    quiet = args.summary == "json"        # stdout is the JSON; what is said goes to stderr
    say = sys.stderr if quiet else sys.stdout
    with contextlib.redirect_stdout(say):
        handlers = _stop_on_signals(executor)   # before the line that says the run is on
        server = watcher = monitor = None
        try:
            command = _commands(graph, executor, args)
            server = _control_socket(command, args)   # (a bad path: refused before the run)
            print(f"running {args.file} for {duration:g} s on the {clock} clock ...", flush=True)
            levels_said = _consoles(graph, command)
            monitor = Monitor(executor, duration, clock).start()
            if args.watch:
                from .tunefiles import Watcher
                watcher = Watcher(graph, executor.tuner, _overrides(args.set))
            result = executor.run(duration, clock)
        finally:
            if monitor is not None:
                monitor.stop()
            if watcher is not None:
                watcher.close()
            if server is not None:
                server.close()
            _restore(handlers)          # last: a second Ctrl-C cannot cut the clean-up short
    if not result.started:                  # no tick ran: no summary, every device listed
        from .devices import not_started
        print("\n".join(f"blockflow: {line}" if i == 0 else line
                        for i, line in enumerate(not_started(result.start_failures,
                                                               graph.blocks))),
              file=sys.stderr)
        return EXIT_FAILED
    print(format_summary(result, as_json=quiet, levels_said=levels_said))
    args.summary_said = True
    for compiled in executor.compiled.values():
        print(compiled.report(), file=say)
    if args.compile:                    # every domain, but those that say compile: false
        compiled = executor.compiles()
        for domain in executor.domains:
            if domain not in compiled:
                print(f"domain '{domain.name}': not compiled (the graph says compile: false)",
                      file=say)
    if output and fmt == "npz":                 # (an MCAP file: the summary said it)
        result.save(output)
        print(f"recording: {output}", file=say)
    status = EXIT_OK
    if args.plots:
        from . import plot
        data = plot.read(output) if output and fmt == "mcap" else plot.from_result(result)
        try:
            aliases = plot.signal_aliases(graph.loaded, spec.plots)
            written = plot.write_figures(spec.plots, data, args.plots, aliases=aliases)
        except plot.FiguresFailed as error:       # the others drawn; the rest still said
            written, status = error.written, EXIT_FAILED
            for name, reason in error.failed:
                print(f"error: figure '{name}' not drawn: {reason}", file=sys.stderr)
        print(f"figures written: {', '.join(written) or 'none'}", file=say)
    report = result.recording.report() if result.recording else {}
    if report.get("error") is not None:
        print(f"error: the recording {output} failed: {report['error']}; what was written before "
              f"reads back", file=sys.stderr)
        status = EXIT_FAILED
    if result.error is not None:
        print(_error_line(result), file=sys.stderr)
        return EXIT_FAILED
    if result.nonfinite:
        print(f"error: {len(result.nonfinite)} output(s) became NaN or infinite, the first: "
              f"{result.nonfinite[0]}", file=sys.stderr)
        return EXIT_FAILED
    if result.stopped_by in ("SIGINT", "SIGTERM"):
        print(f"stopped by {result.stopped_by} at {result.simulated:.3f} s", file=sys.stderr)
        return EXIT_INTERRUPTED
    safety = graph.safety
    if safety is not None and safety.fault_count:   # it took the robot to its safe level
        print(f"error: the safety system faulted {safety.fault_count} time(s), the first: "
              f"{safety.first_fault}", file=sys.stderr)
        return EXIT_FAILED
    return status


def _flat(graph, reference: str) -> str:
    """The output's flattened name (`control.pose` → `control.odometry.pose`); an unknown
    name as it is (said where it is recorded)."""
    try:
        return graph.signal(reference).name
    except KeyError:
        return reference


def _shape_known(graph, reference: str) -> bool:
    """Does a port declare the output's shape (not `Output(None)`, nor `like=` one)? What a
    figure draws is recorded by `-o` only then: the recording takes a shape, and what such an
    output will hold is not known before the run. (An unknown name: True, said where it is
    recorded.)"""
    try:
        return graph.signal(reference).shape_known
    except KeyError:
        return True


def _error_line(result) -> str:
    """The line that says why a run ended by an error: the block and what it raised, and when."""
    from .finite import NonFiniteSignal

    where = f"block '{result.failed_block}'" if result.failed_block else "a block"
    started = not result.start_failures
    verb = "raised" if started else "could not start:"
    when = f" (at {result.simulated:.4g} s)" if started else ""
    if isinstance(result.error, NonFiniteSignal):
        where, verb, when = "the run stopped:", "no safety system handles", ""
    return f"error: {where} {verb} {type(result.error).__name__}: {result.error}{when}"


def _plotted_rates(graph, asked: list, plotted: list, partners: list):
    """What a run records: `asked` ((signal, every) of the graph's `record:` and --record),
    then the figures' other signals, each at the rate of a path partner that is asked (in
    turn along a chain of paths), else every tick. And the first path whose x and y still
    have two rates ((x, y), (every, every)), or None."""
    def flat(reference):
        return _flat(graph, reference)

    rate = {flat(r): e for r, e in asked}
    changed = True
    while changed:
        changed = False
        for x, y in partners:
            for one, other in ((flat(x), flat(y)), (flat(y), flat(x))):
                if one in rate and other not in rate:
                    rate[other], changed = rate[one], True
    named = {flat(r) for r, _ in asked}
    wanted = asked + [(r, rate.get(flat(r), 1)) for r in plotted if flat(r) not in named]
    for x, y in partners:
        rates = (rate.get(flat(x), 1), rate.get(flat(y), 1))
        if rates[0] != rates[1]:
            return wanted, ((x, y), rates)
    return wanted, None


def _stop_on_signals(executor) -> dict:
    """SIGINT and SIGTERM end the run at a tick boundary (`Executor.stop`); a full disk
    under a file size limit is an error of the write (EFBIG), not a signal that kills."""
    handlers = {}
    if threading.current_thread() is not threading.main_thread():
        return handlers
    for number in (signal.SIGINT, signal.SIGTERM):
        handlers[number] = signal.signal(
            number, lambda n, frame: executor.stop(signal.Signals(n).name))
    if hasattr(signal, "SIGXFSZ"):
        handlers[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return handlers


def _restore(handlers: dict) -> None:
    for number, handler in handlers.items():
        signal.signal(number, handler)


def cmd_graph(args) -> int:
    from .graph import build_file

    try:
        from . import diagram
    except ImportError as error:
        print(f"blockflow graph needs the graphviz package ({error}): pip install "
              f"'blockflow[plot]'", file=sys.stderr)
        return EXIT_FAILED
    with _no_gc():
        graph = build_file(args.file, _overrides(args.set))
    dot = diagram.diagram(graph, args.depth)
    if not args.output:
        print(dot.source, end="")
        return EXIT_OK
    written, wanted = diagram.write(dot, args.output)
    if not wanted:
        print(f"blockflow: no graphviz program 'dot' to draw {args.output}: wrote {written}; "
              f"{diagram.INSTALL}; then: dot -T{args.output.rpartition('.')[2]} {written} "
              f"-o {args.output}", file=sys.stderr)
        return EXIT_FAILED
    print(f"{args.file}: diagram written to {written}")
    return EXIT_OK


def cmd_plot(args) -> int:
    try:
        import matplotlib  # noqa: F401
    except ImportError as error:
        print(f"blockflow plot needs matplotlib ({error}): pip install 'blockflow[plot]'",
              file=sys.stderr)
        return EXIT_FAILED
    from . import plot

    groups = [[s.strip() for s in text.split(",") if s.strip()] for text in args.signals or ()]
    graph_file = args.graph or (args.rec if args.rec.endswith((".yaml", ".yml")) else None)
    plots, aliases, data, loaded, recorded = {}, {}, None, None, None
    kept = "keeps no text of its graph"
    if graph_file is None and (args.figure or groups):     # the graph the recording ran
        data = plot.read(args.rec)
        meta = getattr(data, "meta", None) or {}
        if meta.get("files"):
            kept = "keeps its graph's text as an older blockflow did (by relative paths, not " \
                "read)"
        if args.figure:
            recorded = plot.recorded_graph(meta, _overrides(args.set))
        else:                                       # --signals: its names for a signal, if
            try:                                    # its graph loads (--set is refused below)
                recorded = plot.recorded_graph(meta)
            except ConfigError:
                recorded = None
        if recorded is not None:                    # its files as they were when it ran
            loaded = recorded
            graph_file = recorded.path if args.figure else None
        elif args.figure and meta.get("graph") and os.path.isfile(meta["graph"]):
            graph_file = meta["graph"]
            print(f"warning: {args.rec} {kept}: the figures of {graph_file} as the file is "
                  f"now", file=sys.stderr)
    if not args.rec.endswith((".yaml", ".yml")):
        if args.duration is not None:
            print(f"blockflow: --duration runs a graph file; {args.rec} is a recording, drawn "
                  f"as it ran", file=sys.stderr)
            return EXIT_INVALID
        if args.set and graph_file is None:
            print(f"blockflow: --set: {args.rec} is a recording and no graph file is read "
                  f"(--graph FILE, --figure): nothing to set", file=sys.stderr)
            return EXIT_INVALID
    if graph_file and loaded is None:
        from .load import load
        loaded = load(graph_file, _overrides(args.set))
    if loaded is not None:
        plots = loaded.spec.plots
    if args.figure:
        if args.figure not in plots:
            from .errors import did_you_mean
            if graph_file is None:
                print(f"blockflow: --figure {args.figure}: {args.rec} {kept} and names no "
                      f"graph file that is still there, whose plots: section has the "
                      f"figures; give --graph FILE", file=sys.stderr)
                return EXIT_INVALID
            known = ", ".join(plots) or "none"
            where = f"{graph_file} (as {args.rec} keeps it)" if recorded else graph_file
            print(f"blockflow: no figure '{args.figure}'{did_you_mean(args.figure, plots)}"
                  f" in {where}; figures: {known}", file=sys.stderr)
            return EXIT_INVALID
        spec, name = plots[args.figure], args.figure
    elif groups:
        spec, name = plot.signals_spec(groups), "signals"
    else:
        print(f"blockflow: say what to plot: --figure NAME (figures: {', '.join(plots) or 'none'})"
              f" or --signals a,b", file=sys.stderr)
        return EXIT_INVALID
    output = args.output or f"{name}.png"
    plot.check_output(output)                  # (ValueError: exit 1) before the run
    if loaded is not None:
        aliases = plot.signal_aliases(loaded, {name: spec})
    failed = False
    if args.rec.endswith((".yaml", ".yml")):
        data, failed = _run_for_plot(args, spec)
        if failed and not any(len(frame) for frame in data.frames.values()):
            print("blockflow: nothing to plot: the run ended by its error before a value was "
                  "recorded", file=sys.stderr)
            return EXIT_FAILED
    elif data is None:
        data = plot.read(args.rec)
    try:
        plot.save(plot.figure(data, spec, name, aliases), output)
    except KeyError as error:
        print(f"blockflow: {error.args[0]}", file=sys.stderr)
        return EXIT_INVALID
    print(f"figure written to {output}" + (" (of the run up to its error)" if failed else ""))
    return EXIT_FAILED if failed else EXIT_OK


def _run_for_plot(args, spec):
    """`blockflow plot GRAPH.yaml`: run the graph on the simulated clock, recording what the
    figure draws (with its own record: list); return the data (up to its error, if a block
    raised) and whether it failed."""
    from . import plot
    from .graph import build_file
    from .run import Executor

    with _no_gc():
        graph = build_file(args.rec, _overrides(args.set))
    duration = args.duration or graph.loaded.spec.run.duration or 10.0
    executor = Executor(graph)
    try:
        for reference in plot.recorded(graph, {"figure": spec}):
            executor.record(reference)
    except KeyError as error:                  # a name of --signals (main: exit 1)
        raise ValueError(f"--signals {error.args[0]}") from None
    print(f"running {args.rec} for {duration:g} s on the sim clock ...", flush=True)
    result = executor.run(duration, "sim")
    if result.error is not None:
        print(_error_line(result), file=sys.stderr)
    return plot.from_result(result), result.error is not None


def _commands(graph, executor, args):
    """The run's command channel: the safety system's operator commands and the tune
    commands (blockflow.tune), as one `command(line) -> reply`."""
    from .tune import console
    from .tunefiles import saver

    return console(executor.tuner, graph.safety, saver(graph, executor.tuner,
                                                       _overrides(args.set)))


def _no_folder_for(option: str, path: str) -> bool:
    """Is the folder a file `path` (given with `option`) would go into missing or not
    writable? Said on stderr (asked before a run, not after it). A path ending in a separator
    names a folder: itself."""
    folder = os.path.abspath(path)
    if not path.endswith((os.sep, "/")):
        folder = os.path.dirname(folder)
    if os.access(folder, os.W_OK):
        return False
    print(f"blockflow: {option} {path}: its folder does not exist or is not writable",
          file=sys.stderr)
    return True


def _control_socket(command, args):
    """`--control-socket` (or `--safety-socket`, the same) serving `command`: the server,
    or None."""
    from .safety import channel

    socket_path = args.control_socket or args.safety_socket
    return channel.serve(command, socket_path) if socket_path else None


def _consoles(graph, command) -> bool:
    """The safety system's level changes said as they come; the keyboard (a terminal)
    taking `command`. True when there is a safety system whose changes are said."""
    from .safety import channel

    said = graph.safety is not None
    if said:
        _safety_console(graph.safety)
    if sys.stdin is not None and sys.stdin.isatty():
        print("type help for commands (tune: get, set, list, log, save)", flush=True)
        channel.keyboard(command)
    return said


def cmd_tune(args) -> int:
    """Send one tune command to a running `blockflow run --control-socket SOCKET`: exit 1
    when the run's reply is an error (refused, partly applied, unknown, not saved), 4
    (EXIT_QUEUED) when a `set` was accepted but has not landed yet."""
    from .safety import channel
    from .safety.answer import exit_code

    line = " ".join(["tune", args.action, *args.rest])
    try:
        reply = channel.send(args.socket, line, timeout=10.0)
    except OSError as error:
        print(f"blockflow tune: {error} (is `blockflow run --control-socket {args.socket}` "
              f"running?)", file=sys.stderr)
        return EXIT_FAILED
    print(reply)
    return exit_code(reply)


def _safety_console(safety) -> None:
    """Print the level and each change (the operator's commands come through
    `_commands`: the keyboard on a terminal, `--control-socket`)."""
    print(f"safety: level {safety.level.label}", flush=True)
    safety.on_level_change = lambda change: print(f"safety: {change}", flush=True)


def format_summary(result, as_json: bool = False, levels_said: bool = False) -> str:
    """The run's summary: what ran and how long, a table of the domains' timing (jitter on
    the wall clock only), warnings, the recording, then each block's figures. `as_json`:
    the same as JSON, for scripts (with every level change); `levels_said`: the level
    changes were printed as they came, the text gives their number only."""
    from .summary import summary_json, summary_text

    return summary_json(result) if as_json else summary_text(result, levels_said)


def cmd_export(args) -> int:
    from .record import export_recording, read

    recording = read(args.recording)
    if recording.truncated:              # a crash or a kill: what it had written reads back
        rows = ", ".join(f"{name}: {len(frame)} rows" for name, frame in recording.frames.items())
        print(f"warning: {args.recording} was cut short (the run was killed or crashed): "
              f"exported up to its last whole chunk ({rows or 'no rows'})", file=sys.stderr)
    stem = os.path.splitext(args.recording)[0]
    base = args.output if args.output is not None else stem
    if args.output is not None and os.path.isdir(base):   # into it, named as the recording
        base = os.path.join(base, os.path.basename(stem))
    if _no_folder_for("-o", base):
        return EXIT_INVALID
    written = export_recording(recording, args.to, base)
    for path in written:
        print(path)
    if not written:
        print(f"blockflow: {args.recording}: nothing to export (it holds no rows, events, gaps "
              f"or tuning)", file=sys.stderr)
    return EXIT_OK


FIELDS = (("core", "blockflow.blocks.core", "generic blocks: sources, math, dynamics, routing"),
          ("omnimobot", "blockflow.blocks.omnimobot", "the OmniMoBot's kinematics, drive, rod "
                                                      "and avoidance"),
          ("io", "blockflow.io", "real devices: fLink, URG-04LX laser, joystick"),
          ("sim", "blockflow.sim", "plants, emulators and worlds for simulation"))

SUBSYSTEM_HELP = """\
subsystem  (built into the loader: include another graph file as one block)

  A block of `type: subsystem` includes the graph file named by `file:` (relative to the
  including file), nested to any depth. Its blocks are flattened under the block's name:
  block `pd` in a subsystem `ctrl` runs as `ctrl.pd`; records, logs and errors use that name.

  blocks:
    ctrl:
      type: subsystem
      file: control/pd.yaml       # the included graph file
      params: {kp: 3.0}           # overrides of its params: section (a typo is an error)
      inputs: {u: sensor.y}       # feeds its exposed inputs
      domain: control             # the default domain of its blocks

  The included file declares what it exposes and no domains of its own:

  blockflow: 1
  params: {kp: 1.0}               # its defaults, which the including block overrides
  inputs: [u]                     # used inside as in.u
  outputs: {y: pd.y}              # read outside as ctrl.y
  blocks:
    pd: {type: gain, params: {k: "${kp}"}, inputs: {u: in.u}}

  Inside, `${name}` sees the file's own params, then the including file's; `${file_dir}` is
  the folder of the file it is written in. An included file may not declare domains,
  safety:, record: or plots: (they belong to the top-level graph), nor include itself.
"""


def first_sentence(doc: str | None) -> str:
    """The first sentence of a docstring's first paragraph, whole: up to a '.', '!' or '?'
    followed by a space and a capital, a parenthesis, a backquote or a call like `start()`
    (not after an abbreviation like 'e.g.' or 'Fig.'), else the whole paragraph (with the
    next one when it ends in ':', i.e. introduces a formula)."""
    paragraphs = [" ".join(p.split()) for p in (doc or "").strip().split("\n\n")]
    paragraph = paragraphs[0]
    if paragraph.endswith(":") and len(paragraphs) > 1:     # introduces a formula: keep it
        paragraph = f"{paragraph} {paragraphs[1]}"
    for match in _SENTENCE_END.finditer(paragraph):
        word = paragraph[:match.start() + 1].rsplit(" ", 1)[-1].lower().lstrip("(")
        if word not in _ABBREVIATIONS:
            return paragraph[:match.start() + 1]
    return paragraph


_SENTENCE_END = re.compile(r"[.!?](?=\s+(?:[A-Z(`\[]|[a-z_]+\(\)))")
_ABBREVIATIONS = {"e.g.", "i.e.", "cf.", "vs.", "fig.", "eq.", "approx.", "no.", "resp.", "etc."}


def _field(cls) -> str:
    module = cls.__module__
    for name, package, _ in FIELDS:
        if module == package or module.startswith(package + "."):
            return name
    return module.split(".")[0] if not module.startswith("blockflow.") else module.split(".")[1]


def cmd_blocks(args) -> int:
    from . import registry
    from .load import SUBSYSTEM

    types = registry.all_types()
    if getattr(args, "markdown", False):
        if args.type:
            print(f"blockflow: blocks --markdown writes the whole library's reference; "
                  f"'blockflow blocks {args.type}' shows one type", file=sys.stderr)
            return EXIT_INVALID
        from .blockdoc import markdown
        library = {n: c for n, c in types.items() if c.__module__.startswith("blockflow.")}
        print(markdown(library, FIELDS), end="")
        return EXIT_OK
    if not args.type:
        width = max(len(name) for name in [*types, SUBSYSTEM])
        columns = max(60, min(shutil.get_terminal_size((100, 24)).columns, 120))
        wrap = textwrap.TextWrapper(width=columns, initial_indent="", subsequent_indent=" " * (width + 4),
                                    break_on_hyphens=False)

        def entry(name, text):
            return wrap.fill(f"  {name:<{width}}  {text}")

        groups: dict[str, list] = {}
        for name, cls in types.items():
            groups.setdefault(_field(cls), []).append((name, cls))
        print("graph: built into the loader")
        print(entry(SUBSYSTEM, "Include another graph file as one block; its blocks run under "
                               "the block's name (see 'blockflow blocks subsystem')."))
        described = {name: what for name, _, what in FIELDS}
        order = [name for name, _, _ in FIELDS] + sorted(set(groups) - set(described))
        for field in order:
            if field not in groups:
                continue
            print()
            print(f"{field}: {described.get(field, 'other blocks')}")
            for name, cls in sorted(groups[field]):
                print(entry(name, first_sentence(cls.__doc__)))
        return EXIT_OK
    if args.type == SUBSYSTEM:
        print(SUBSYSTEM_HELP, end="")
        return EXIT_OK
    cls = types.get(args.type)
    if cls is None:
        from .errors import did_you_mean
        print(f"blockflow: unknown block type '{args.type}'"
              f"{did_you_mean(args.type, [*types, SUBSYSTEM])}", file=sys.stderr)
        return EXIT_INVALID
    print(describe_block(cls))
    return EXIT_OK


def describe_block(cls) -> str:
    from .stamps import policy

    lines = [f"{cls.type_name}  ({cls.__module__}.{cls.__qualname__})", ""]
    lines += [f"  {line.strip()}" for line in (cls.__doc__ or "").strip().splitlines()]
    try:
        inputs, outputs = cls.ports(cls.Params())
    except Exception:  # required params: show the ports as the class declares them
        inputs, outputs = _declared_ports(cls)
    for title, ports in (("inputs", inputs), ("outputs", outputs)):
        lines += ["", f"{title}:"] if ports else []
        for port in ports:
            shape = f"like {port.like}" if port.like else (
                "any" if port.shape is None else "from params" if callable(port.shape) else
                ("scalar" if port.shape == () else str(port.shape)))
            extra = f", default {port.default}" if getattr(port, "default", None) is not None else ""
            unit = f"[{port.unit}] " if port.unit else ""
            if title == "outputs" and (stamp := policy(cls, port)) != "newest":
                extra += f" (stamped: {'t' if stamp == 'clock' else 'by the block'})"
            lines.append(f"  {port.name}: {shape}  {unit}{port.doc}{extra}".rstrip())
    fields = cls.Params.model_fields
    if fields:
        lines += ["", "params:"]
        for name, field in fields.items():
            default = "required" if field.is_required() else \
                f"default {field.get_default(call_default_factory=True)!r}"
            lines.append(f"  {name} ({default}): {field.description or ''}".rstrip(": "))
    if cls.transition:
        lines += ["", "transition: its input comes from another time domain"]
    from .tune import optional_fields, retunable, tunable_fields
    optional = optional_fields(cls.Params)
    tunable = [p for p in tunable_fields(cls.Params) if p not in optional]
    if (tunable or optional) and retunable(cls):
        lines.append("")
        if tunable:
            lines.append(f"tunable while running (blockflow tune): {', '.join(tunable)}")
        if optional:
            lines.append(f"tunable while running where they are not None (left out, they "
                         f"stay out): {', '.join(optional)}")
    return "\n".join(lines)


def _declared_ports(cls):
    from .block import Input

    ports = cls.declared_ports.values()
    return ([p for p in ports if isinstance(p, Input)],
            [p for p in ports if not isinstance(p, Input)])


def cmd_safety(args) -> int:
    from . import safety

    try:
        levels = safety.load_levels(_levels_file(args.file))
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_INVALID
    print(safety.format_dot(levels) if args.format == "dot" else safety.format_table(levels))
    return EXIT_OK


def _levels_file(path: str) -> str:
    """A levels file as is; a graph file (`blockflow: 1`) → the file its `safety:` names."""
    from .errors import Problem
    from .yamlfile import read

    doc = read(path)
    if not isinstance(doc.data, dict) or "blockflow" not in doc.data:
        return path
    name = doc.data.get("safety")
    if not name:
        raise ConfigError([Problem(doc.mark(()), f"{path} is a graph without a 'safety:' "
                                                 f"levels file")])
    if not isinstance(name, str):
        raise ConfigError([Problem(doc.mark(("safety",)), "safety: must name a levels file "
                                                          "(a path, relative to the graph)")])
    if "${" in name:                   # from the params: as the graph is loaded
        from .load import load
        return load(path).safety_path
    levels = os.path.normpath(os.path.join(os.path.dirname(path), name))
    if not os.path.isfile(levels):
        raise ConfigError([Problem(doc.mark(("safety",)), f"safety file not found: {levels}")])
    return levels


def cmd_emulate(args) -> int:
    if args.device == "urg":
        from .sim.urg import cli as urg_cli
        return urg_cli.main(args.rest)
    from .sim import flink_emulator
    return flink_emulator.main(args.rest)


def _positive_seconds(text: str) -> float:
    from .units import parse_seconds

    try:
        seconds = parse_seconds(text, frequency=False)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    if seconds <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return seconds


def within(kind, low, high=math.inf):
    """An argparse type: a number of `kind` from `low` to `high` (nan is refused)."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not low <= value <= high:
            bound = f"at least {low}" if high == math.inf else f"from {low} to {high}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {text}")
        return value
    return parse


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", metavar="PATH=VALUE",
                   help="override a parameter: of the params: section (pd.kp=3), of a "
                        "subsystem's file or of any block (control.pendulum.control.tip.f0=1); "
                        "a mapping merges")


def parser() -> argparse.ArgumentParser:
    main = _Parser(
        prog="blockflow", description="Declarative block-diagram runtime for robot control.")
    main.add_argument("--version", action="version", version=f"blockflow {__version__}")
    sub = main.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check graph files; exit 1 listing every problem",
                       description="Check graph files without running them. Prints "
                                   "PATH:LINE:COL: message for every problem and exits 1.")
    p.add_argument("files", nargs="+", metavar="FILE")
    _add_set(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("run", help="run a graph", description="Validate and run a graph.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--duration", type=_positive_seconds, metavar="SECONDS",
                   help="how long to run (default: the file's run: duration, else 10 s)")
    p.add_argument("--clock", choices=("sim", "wall"),
                   help="simulated (deterministic, fast) or wall (real-time) clock")
    _add_set(p)
    p.add_argument("--record", action="append", metavar="BLOCK.PORT[@N],...",
                   help="record these outputs (every N-th tick) besides the file's record: list "
                        "(needs --output)")
    p.add_argument("--output", "-o", metavar="FILE.mcap",
                   help="stream the recording to this file (.mcap; .npz: arrays at the end)")
    p.add_argument("--flush", type=_positive_seconds, metavar="SECONDS",
                   help="write the recording at least this often (default: record: flush:, 1 s)")
    p.add_argument("--summary", choices=("text", "json"), default="text",
                   help="the summary as text or as JSON (stdout; the rest goes to stderr; "
                        "a run that ends before its summary: {\"error\": ..., \"exit\": N})")
    p.add_argument("--control-socket", metavar="PATH",
                   help="serve commands on this UNIX socket, one per line: the safety "
                        "system's operator commands and `blockflow tune`'s")
    p.add_argument("--safety-socket", metavar="PATH", help="the same as --control-socket")
    p.add_argument("--watch", action="store_true",
                   help="on saving any of the graph's files: re-validate; apply changed "
                        "tunable values live, report any other change (not applied)")
    p.add_argument("--plots", metavar="DIR",
                   help="after the run, draw the graph's figures (plots:) as DIR/NAME.png")
    p.add_argument("--compile", action="store_true",
                   help="run every domain compiled (as if each said compile: true, except "
                        "those that say compile: false; needs numba, the [fast] extra); says "
                        "which blocks ran compiled")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("export", help="a recording's tables as parquet or csv files",
                       description="Write one table per time domain (and the safety "
                                   "events, the gaps and the tuning, when the run had any) of "
                                   "an .mcap recording: OUT.DOMAIN.parquet|csv.")
    p.add_argument("recording", metavar="REC.mcap")
    p.add_argument("--to", choices=("parquet", "csv"), required=True)
    p.add_argument("--output", "-o", metavar="OUT",
                   help="the tables' path prefix (default: the recording's without .mcap; "
                        "a folder: the recording's name in it)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("plot", help="draw a figure of a run (matplotlib)",
                       description="Draw a figure: one subplot per group, setpoints dashed, "
                                   "time in s, units on the axes, the safety levels shaded. "
                                   "REC: a recording (.mcap or .npz of 'run -o'), or a graph file, "
                                   "which is run on the simulated clock first.")
    p.add_argument("rec", metavar="REC")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--figure", metavar="NAME", help="a figure of the graph's plots: section")
    what.add_argument("--signals", action="append", metavar="A,B",
                      help="one subplot of these signals (block.port, block.port[i]); "
                           "repeat for more subplots")
    p.add_argument("--graph", metavar="FILE",
                   help="the graph whose plots: names the figures (REC a recording)")
    p.add_argument("--output", "-o", metavar="OUT.png|.svg|.pdf",
                   help="the file to write (default: NAME.png)")
    p.add_argument("--duration", type=_positive_seconds, metavar="SECONDS",
                   help="REC a graph: how long to run it (default: its run: duration)")
    _add_set(p)
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("graph", help="draw a graph's block diagram (graphviz)",
                       description="Draw the block diagram: one cluster per subsystem, nodes "
                                   "coloured by time domain, edges labelled with ports and "
                                   "shapes, domain transitions and safety-gated inputs marked.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--output", "-o", metavar="OUT.svg|.png|.pdf|.dot",
                   help="the file to write, its format by its extension (default: the dot "
                        "source on stdout)")
    p.add_argument("--depth", type=within(int, 0), metavar="N",
                   help="open N levels of subsystems; deeper ones are one node each "
                        "(default: all)")
    _add_set(p)
    p.set_defaults(func=cmd_graph)

    p = sub.add_parser("tune", help="get, set, list, log or save the params of a running graph",
                       description="Talk to a `blockflow run --control-socket SOCKET`: "
                                   "get PATH..., set PATH=VALUE... (several land together at "
                                   "the next tick), list [PREFIX], log, save (into the YAML "
                                   "files the values came from) or save --patch FILE (--set "
                                   "lines). PATH: block.param, e.g. "
                                   "control.pendulum.control.tip.f0.",
                       epilog="exit codes: 0 done; 1 the reply is an error (refused, partly "
                              "applied, unknown, not saved); 2 the socket cannot be reached; "
                              "4 set: accepted but not applied yet (no tick of its domain "
                              "came within 2 s: it lands at the next one; tune log says "
                              "when).")
    p.add_argument("socket", metavar="SOCKET")
    p.add_argument("action", choices=("get", "set", "list", "log", "save"))
    p.add_argument("rest", nargs=argparse.REMAINDER, metavar="ARG")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("blocks", help="list the block library or describe one block",
                       description="List block types, or show one type's ports and params.")
    p.add_argument("type", nargs="?", metavar="TYPE")
    p.add_argument("--markdown", action="store_true",
                   help="the library's reference as Markdown (docs/blocks.md)")
    p.set_defaults(func=cmd_blocks)

    p = sub.add_parser("safety", help="print a safety levels file as a table or a graph",
                       description="Print the safety levels × inputs/outputs table, or a dot "
                                   "graph, of a levels file or of the one a graph's safety: names.")
    p.add_argument("file", metavar="FILE", help="a levels file, or a graph file with safety:")
    p.add_argument("--format", choices=("text", "dot"), default="text")
    p.set_defaults(func=cmd_safety)

    p = sub.add_parser("emulate", help="run a device emulator (urg: Hokuyo URG-04LX, flink: FPGA)",
                       description="Run a device emulator; see 'blockflow emulate urg --help' "
                                   "and 'blockflow emulate flink --help'.")
    p.add_argument("device", choices=("urg", "flink"))
    p.add_argument("rest", nargs=argparse.REMAINDER, help="arguments for the emulator")
    p.set_defaults(func=cmd_emulate)

    from .sweep.command import add_parser as add_sweep       # blockflow/sweep/command.py
    add_sweep(sub)
    return main


def console() -> int:
    """The command line of the `blockflow` command (after `blockflow.command` has set its
    process up): `main`, then everything built so far frozen out of the interpreter's final
    garbage collection, which would walk it for nothing (numba's and the graph's objects:
    ~0.4 s of every command's exit). Files and devices are closed by the commands
    themselves, not by that collection."""
    status = main()
    gc.freeze()
    return status


_INVALID = (ValueError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
            FileExistsError)
"""Errors that reach `main` from what the command was given (a file that is not there or
not of its kind, a bad value): invalid input, exit 1; any other OSError (a full disk, a
device) failed the command, exit 2."""


def _said(error: BaseException) -> str:
    """An OSError as 'PATH: what' (not '[Errno 2] No such file or directory: ...')."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        return f"{error.filename}: {error.strerror.lower()}"
    return str(error)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not _summary_json(argv):
        return _main(argv)[0]
    # --summary json: stdout is one JSON document whatever happens; what went wrong before
    # the summary (stderr says it too) is {"error": ..., "exit": N}
    said = _Both(sys.stderr)
    with contextlib.redirect_stderr(said):
        try:
            status, args = _main(argv)
        except SystemExit as exit:              # argparse: a bad argument (--help: 0)
            if not exit.code:
                raise
            if isinstance(exit.code, str):      # (`--set foo`: the message is the code)
                print(exit.code, file=sys.stderr)
            status, args = exit.code if isinstance(exit.code, int) else EXIT_INVALID, None
    if not getattr(args, "summary_said", False):
        try:
            print(json.dumps({"error": said.text().strip(), "exit": status}, indent=2),
                  flush=True)
        except BrokenPipeError:
            _discard_stdout()
    return status


def _summary_json(argv: list[str]) -> bool:
    """`run ... --summary json`, as argparse reads it (`--summ json`, the last one given);
    when the arguments do not parse, as written (a bad argument is said as JSON too)."""
    if not argv or argv[0] != "run":
        return False
    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            return parser().parse_known_args(argv)[0].summary == "json"
    except (SystemExit, Exception):          # (--help: said once, by the parse that counts)
        said = [a.partition("=")[2] or (argv[i + 1] if i + 1 < len(argv) else "")
                for i, a in enumerate(argv)
                if len(a.partition("=")[0]) > 3 and "--summary".startswith(a.partition("=")[0])]
        return bool(said) and said[-1] == "json"


def _main(argv: list[str]) -> tuple[int, object]:
    """The command's exit status, and its parsed arguments (None before they were)."""
    args = None
    try:
        args = parser().parse_args(argv)
        try:
            status = args.func(args)
        except ConfigError as error:
            print(error, file=sys.stderr)
            status = EXIT_INVALID
        except (OSError, ValueError) as error:
            if isinstance(error, BrokenPipeError):
                raise
            print(f"blockflow: {_said(error)}", file=sys.stderr)
            status = EXIT_INVALID if isinstance(error, _INVALID) else EXIT_FAILED
        sys.stdout.flush()             # a closed pipe shows here, not at the interpreter's exit
        return status, args
    except BrokenPipeError:
        _discard_stdout()
        return EXIT_OK, args
    except KeyboardInterrupt:
        print("blockflow: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED, args
    except Exception:              # not the user's mistake: say so, with what a fix needs
        import traceback
        traceback.print_exc()
        print(f"blockflow {__version__}: internal error: this is a bug in blockflow, not a "
              f"problem with your input; please report it with the traceback above",
              file=sys.stderr)
        return EXIT_BUG, args


class _Both(io.TextIOBase):
    """stderr, and the last `KEEP` characters written to it (what --summary json says went
    wrong when the run ends before its summary); a terminal still (the progress bar)."""

    KEEP = 16_384

    def __init__(self, stream):
        self.stream, self._kept = stream, ""

    def write(self, text: str) -> int:
        self.stream.write(text)
        self._kept = (self._kept + text)[-self.KEEP:]
        return len(text)

    def text(self) -> str:
        return self._kept

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return self.stream.isatty()

    def fileno(self) -> int:
        return self.stream.fileno()

    def writable(self) -> bool:
        return True

    @property
    def encoding(self):
        return getattr(self.stream, "encoding", "utf-8")

    @property
    def errors(self):
        return getattr(self.stream, "errors", None)

    @property
    def buffer(self):                           # (bytes pass by, not kept)
        return self.stream.buffer


def _discard_stdout() -> None:
    """The reader of our output has gone (`blockflow blocks | head`): what is left goes
    nowhere, quietly, as with other command-line tools."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):   # stdout is not a file (captured)
        pass


if __name__ == "__main__":
    sys.exit(console())
