"""Command line: blockflow validate | run | blocks | safety | emulate (also `python -m blockflow`)."""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import re
import shutil
import sys
import textwrap

from . import __version__
from .errors import ConfigError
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
            raise SystemExit(f"blockflow: --set expects NAME=VALUE, got {pair!r}")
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


def cmd_run(args) -> int:
    from .finite import NonFiniteSignal
    from .graph import build_file
    from .run import Executor

    try:
        with _no_gc():
            graph = build_file(args.file, _overrides(args.set))
    except ConfigError as error:
        print(error, file=sys.stderr)
        print(f"{args.file}: not started: the graph is invalid", file=sys.stderr)
        return EXIT_INVALID
    run_spec = graph.loaded.spec.run
    duration = args.duration if args.duration is not None else run_spec.duration
    clock = args.clock or run_spec.clock
    if duration is None:
        duration = 10.0
    if args.output and not os.access(os.path.dirname(os.path.abspath(args.output)), os.W_OK):
        print(f"blockflow: --output {args.output}: its folder does not exist or is not writable",
              file=sys.stderr)
        return EXIT_INVALID
    executor = Executor(graph)
    references = list(graph.loaded.spec.record) + list(args.record or ())
    for reference in references:
        try:
            executor.record(reference)
        except KeyError as error:
            print(f"blockflow: --record {reference}: {error.args[0]}", file=sys.stderr)
            return EXIT_INVALID
    print(f"running {args.file} for {duration:g} s on the {clock} clock ...", flush=True)
    server = _safety_console(graph.safety, args.safety_socket) if graph.safety else None
    try:
        result = executor.run(duration, clock)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if server is not None:
            server.close()
    if not result.started:                  # no tick ran: no summary, every device listed
        from .devices import not_started
        print("\n".join(f"blockflow: {line}" if i == 0 else line
                        for i, line in enumerate(not_started(result.start_failures))),
              file=sys.stderr)
        return EXIT_FAILED
    print(format_summary(result))
    if args.output:
        result.save(args.output)
        print(f"recordings saved to {args.output}")
    if result.error is not None:
        where = f"block '{result.failed_block}'" if result.failed_block else "a block"
        ticks = sum(s["ticks"] for s in result.stats.values())
        verb = "raised" if ticks else "could not start:"
        if isinstance(result.error, NonFiniteSignal):
            where, verb = "the run stopped:", "no safety system handles"
        print(f"error: {where} {verb} {type(result.error).__name__}: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    if result.nonfinite:
        print(f"error: {len(result.nonfinite)} output(s) became NaN or infinite, the first: "
              f"{result.nonfinite[0]}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _safety_console(safety, socket_path):
    """Print the level and each change; operator commands from the keyboard (a terminal)
    and from `--safety-socket`. Returns the socket server (or None)."""
    from .safety import channel

    interactive = sys.stdin is not None and sys.stdin.isatty()
    offer = ("; type help for operator commands" if interactive else
             f"; operator commands on {socket_path}" if socket_path else "")
    print(f"safety: level {safety.level.label}{offer}", flush=True)
    safety.on_level_change = lambda change: print(f"safety: {change}", flush=True)
    if interactive:                    # a prompt only for a person at a terminal
        channel.keyboard(safety)
    return channel.serve(safety, socket_path) if socket_path else None


def format_summary(result) -> str:
    lines = [f"ran {result.duration:g} s simulated/real in {result.wall_time:.2f} s wall time"
             + (f" ({result.duration / result.wall_time:.1f}x real time)" if result.wall_time else "")]
    lines.append(f"{'domain':<12}{'ticks':>8}{'period':>10}{'jitter p50/p99/max':>24}"
                 f"{'run p50/p99/max':>24}{'overruns':>10}")
    for name, s in result.stats.items():
        lines.append(
            f"{name:<12}{s['ticks']:>8}{s['period_mean_us'] / 1e3:>8.3f}ms"
            f"{s['jitter_p50_us']:>9.1f}/{s['jitter_p99_us']:.1f}/{s['jitter_max_us']:.1f} us"
            f"{s['run_p50_us']:>9.1f}/{s['run_p99_us']:.1f}/{s['run_max_us']:.1f} us"
            f"{s['overruns']:>10}")
    lines.extend(f"warning: {found}" for found in result.nonfinite)
    for name, block in result.blocks.items():
        figures = block.summary()
        if figures:
            lines.append(f"{name}:")
            lines.extend(f"  {key}: {_fmt(value)}" for key, value in figures.items())
    return "\n".join(lines)        # the safety system is one of the blocks


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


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

  inputs: [u]                     # used inside as in.u
  outputs: {y: pd.y}              # read outside as ctrl.y
  blocks:
    pd: {type: gain, params: {k: "${kp}"}, inputs: {u: in.u}}

  Inside, `${name}` sees the file's own params, then the including file's; `${file_dir}` is
  the folder of the file it is written in. An included file may not declare domains,
  safety: or record: (they belong to the top-level graph), nor include itself.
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
    if not args.type:
        width = max(len(name) for name in [*types, SUBSYSTEM])
        columns = max(60, min(shutil.get_terminal_size((100, 24)).columns, 120))
        wrap = textwrap.TextWrapper(width=columns, initial_indent="", subsequent_indent=" " * (width + 4))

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
            default = "required" if field.is_required() else f"default {field.get_default()!r}"
            lines.append(f"  {name} ({default}): {field.description or ''}".rstrip(": "))
    if cls.transition:
        lines += ["", "transition: its input comes from another time domain"]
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


def parser() -> argparse.ArgumentParser:
    main = _Parser(
        prog="blockflow", description="Declarative block-diagram runtime for robot control.")
    main.add_argument("--version", action="version", version=f"blockflow {__version__}")
    sub = main.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check graph files; exit 1 listing every problem",
                       description="Check graph files without running them. Prints "
                                   "PATH:LINE:COL: message for every problem and exits 1.")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a parameter of the params: section, e.g. --set pd.kp=3")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("run", help="run a graph", description="Validate and run a graph.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--duration", type=_positive_seconds, metavar="SECONDS",
                   help="how long to run (default: the file's run: duration, else 10 s)")
    p.add_argument("--clock", choices=("sim", "wall"),
                   help="simulated (deterministic, fast) or wall (real-time) clock")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a parameter of the params: section")
    p.add_argument("--record", action="append", metavar="BLOCK.PORT",
                   help="record this output every tick (with --output)")
    p.add_argument("--output", "-o", metavar="FILE.npz", help="save the recordings to this file")
    p.add_argument("--safety-socket", metavar="PATH",
                   help="serve safety operator commands on this UNIX socket, one per line")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("blocks", help="list the block library or describe one block",
                       description="List block types, or show one type's ports and params.")
    p.add_argument("type", nargs="?", metavar="TYPE")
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
    return main


def main(argv: list[str] | None = None) -> int:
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
            print(f"blockflow: {error}", file=sys.stderr)
            status = EXIT_FAILED
        sys.stdout.flush()             # a closed pipe shows here, not at the interpreter's exit
        return status
    except BrokenPipeError:
        _discard_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        print("blockflow: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:              # not the user's mistake: say so, with what a fix needs
        import traceback
        traceback.print_exc()
        print(f"blockflow {__version__}: internal error: this is a bug in blockflow, not a "
              f"problem with your input; please report it with the traceback above",
              file=sys.stderr)
        return EXIT_BUG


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
    sys.exit(main())
