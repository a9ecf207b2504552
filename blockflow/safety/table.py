"""The levels file as a table (levels × inputs/outputs, like Fig. 61) and as a Graphviz graph."""

from __future__ import annotations

from .spec import Level, Levels

LEGEND = ("inputs: C=1 checked, must be true; C=0 checked, must be false (else the level raises "
          "the event marked with the input's name); G=1 / G=0 the same and the level's guard "
          "(entered only while it holds, whatever raised the event); - ignored.\n"
          "outputs: a number is fixed; L = left to the control graph; ~ = toggled every tick "
          "(the watchdog).")


def _input_cell(level: Level, name: str) -> str:
    check = level.checks.get(name)
    if check is None:
        return "-"
    return f"{'G' if name in level.requires else 'C'}={int(check.expect)}"


def _output_cell(level: Level, name: str) -> str:
    rule = level.outputs[name]
    if rule.kind == "leave":
        return "L"
    if rule.kind == "toggle":
        return "~"
    return str(rule)


def _origins(levels: Levels, level: Level) -> dict[str, list[str]]:
    """Accepted event → where it comes from in this level (input names, timeout, fault)."""
    found: dict[str, list[str]] = {event: [] for event in level.events}
    for name, check in level.checks.items():
        if check is not None:
            found[check.event].append(name)
    if level.timeout is not None:
        found[level.timeout[1]].append(f"after {level.timeout[0]:g} s")
    if levels.fault_event in found:
        found[levels.fault_event].append("fault")
    for event, spec in levels.events.items():
        if spec.operator and event in found:
            found[event].append("operator")
    return found


def _event_lines(levels: Levels, level: Level) -> list[str]:
    lines = []
    for event, origins in _origins(levels, level).items():
        where = f" ({', '.join(origins)})" if origins else ""
        needs = levels.transition_requires.get((level.name, event))
        extra = [f"requires {', '.join(f'{i}: {str(v).lower()}' for i, v in needs.items())}"] \
            if needs else []
        extra += [", ".join(map(str, level.transition_entry.get(event, [])))] \
            if level.transition_entry.get(event) else []
        lines.append(f"{event}{where} -> {level.events[event]}"
                     + (f" [{'; '.join(extra)}]" if extra else ""))
    return lines or ["(none)"]


def format_table(levels: Levels) -> str:
    """The levels × inputs/outputs table as text, one level per row (continued for more
    events), then the accepted events with their origin and target level."""
    inputs, outputs = list(levels.inputs), list(levels.outputs)
    header = ["Nr", "Level", *inputs, "|", *outputs, "|", "Events -> next level"]
    rows = []
    for level in levels.levels.values():
        events = _event_lines(levels, level)
        first = [str(level.number), level.name, *(_input_cell(level, n) for n in inputs), "|",
                 *(_output_cell(level, n) for n in outputs), "|", events[0]]
        rows.append(first)
        for more in events[1:]:
            rows.append([""] * (len(first) - 1) + [more])
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]

    def line(cells):
        return "  ".join(cell.ljust(width) for cell, width in zip(cells, widths)).rstrip()

    title = f"Safety levels {levels.name or ''} ({levels.path})".replace("  ", " ")
    if levels.extends:
        title += f", the levels of {levels.extends}"
    f = levels.fault
    causes = [f"{f.overruns} overruns in a row"]
    if f.missed is not None:
        causes.append(f"{f.missed} ticks missed at once")
    if f.stall_periods is not None:
        causes.append(f"a domain without a tick for {f.stall_periods:g} periods")
    causes.append("a device gone, a non-finite signal, an exception in a block")
    own = "".join(f"; {c}: {e}" for c, e in f.events.items())
    fault = f"start: {levels.start}; fault event: {levels.fault_event} ({', '.join(causes)}){own}"
    if levels.powered is not None:
        need = ", ".join(f"{i}: {str(v).lower()}" for i, v in levels.powered.requires.items())
        fault += (f"\npowered (a level where {', '.join(levels.powered.outputs)} is not held at "
                  f"0): requires {need}")
    rule = "-" * len(line(header))
    body = [line(header), rule, *(line(r) for r in rows), rule]
    sources = [f"  {name}: {ref}" + (f" — {levels.input_descriptions[name]}"
                                      if levels.input_descriptions[name] else "")
               for name, ref in levels.inputs.items()]
    targets = [f"  {name}: {levels.output_targets[name] or '(no target; recorded as safety.' + name + ')'}"
               + (f" — {spec.description}" if spec.description else "")
               for name, spec in levels.outputs.items()]
    blocks = [f"  {alias}: {name}" for alias, (name, _) in levels.blocks.items()]
    return "\n".join([title, fault, "", *body, LEGEND, "", "inputs read from:", *sources,
                      "outputs drive:", *targets,
                      *(["entry actions' blocks:", *blocks] if blocks else [])]) + "\n"


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def format_dot(levels: Levels) -> str:
    """The level/event graph in Graphviz dot: boxes per level, an edge per accepted event
    (dashed: a timeout, red: the fault event, bold: raised by an input check)."""
    out = ["digraph safety {", "  rankdir=TB;", '  node [shape=box, fontname="Helvetica"];',
           '  edge [fontname="Helvetica", fontsize=10];']
    for level in levels.levels.values():
        style = ", style=bold" if level.name == levels.start else ""
        out.append(f"  {_quote(level.name)} [label={_quote(f'{level.number} {level.name}')}{style}];")
    for level in levels.levels.values():
        origins = _origins(levels, level)
        for event, target in level.events.items():
            attrs = [f"label={_quote(event + (' (' + ', '.join(origins[event]) + ')' if origins[event] else ''))}"]
            if event == levels.fault_event:
                attrs.append("color=red")
            elif level.timeout is not None and level.timeout[1] == event:
                attrs.append("style=dashed")
            elif any(c is not None and c.event == event for c in level.checks.values()):
                attrs.append("style=bold")
            out.append(f"  {_quote(level.name)} -> {_quote(target)} [{', '.join(attrs)}];")
    out.append("}")
    return "\n".join(out) + "\n"
