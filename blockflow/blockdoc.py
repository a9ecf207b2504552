"""The block reference as Markdown, from the registry: `blockflow blocks --markdown`.

docs/blocks.md is this output for the library's own blocks (a test fails when the committed
file is stale). Per field (core, omnimobot, io, sim), per block: its docstring (the
equation), its ports (shape, unit, default, stamp) and its params (default, description).
"""

from __future__ import annotations

import re

from .block import Block, Input
from .stamps import policy

HEADER = """\
# Block reference

Generated from the registry by `blockflow blocks --markdown > docs/blocks.md`; do not edit by
hand. `blockflow blocks TYPE` shows the same for one block. Shapes: `scalar`, `(n,)`, `any`,
`like u` (the shape of input u). An output's stamp is the newest of the block's connected
inputs unless it says otherwise (`t`: the clock's time; `by the block`: see its text).
"""

_CODE = re.compile(r"(`[^`]*`)")


def _escape(text: str) -> str:
    """Markdown's emphasis characters taken literally outside code spans."""
    parts = _CODE.split(text)
    return "".join(part if part.startswith("`") else
                   re.sub(r"([_*\\<>\[\]])", r"\\\1", part) for part in parts)


def _cell(text) -> str:
    return _escape(" ".join(str(text).split())).replace("|", "\\|")


def _paragraphs(doc: str | None) -> list[str]:
    """A docstring as Markdown: paragraphs joined into lines; indented lines (formulas) and
    lists kept as they are written, in a code block for the former."""
    lines = [line.rstrip() for line in (doc or "").strip().splitlines()]
    if len(lines) > 1:                      # the first line has no indent, the rest do
        indent = min((len(line) - len(line.lstrip()) for line in lines[1:] if line.strip()),
                     default=0)
        lines = [lines[0]] + [line[indent:] for line in lines[1:]]
    out, paragraph, code = [], [], []

    def flush():
        if paragraph:
            out.append(_escape(" ".join(paragraph)))
            paragraph.clear()
        if code:
            out.append("```\n" + "\n".join(code) + "\n```")
            code.clear()

    for line in lines:
        if not line.strip():
            flush()
        elif line.startswith("    "):
            if paragraph:
                flush()
            code.append(line[4:])
        else:
            if code:
                flush()
            if line.lstrip().startswith("- ") and paragraph:
                flush()
            paragraph.append(line.strip())
    flush()
    return out


def _shape(port) -> str:
    if port.like:
        return f"like {port.like}"
    if port.shape is None:
        return "any"
    if callable(port.shape):
        return "from params"
    shape = (port.shape,) if isinstance(port.shape, int) else tuple(port.shape)
    return "scalar" if shape == () else str(shape)


def _ports(cls):
    try:
        return cls.ports(cls.Params())
    except Exception:       # required params: the ports as the class declares them
        ports = cls.declared_ports.values()
        return ([p for p in ports if isinstance(p, Input)],
                [p for p in ports if not isinstance(p, Input)])


def block_section(name: str, cls) -> list[str]:
    lines = [f"### {name}", "", f"`{cls.__module__}.{cls.__qualname__}`", ""]
    for paragraph in _paragraphs(cls.__doc__):
        lines += [paragraph, ""]
    inputs, outputs = _ports(cls)
    if inputs or outputs:
        lines += ["| port | shape | unit | description |", "|---|---|---|---|"]
        for kind, ports in (("in", inputs), ("out", outputs)):
            for port in ports:
                text = port.doc
                if getattr(port, "default", None) is not None:
                    text += f" (default {port.default})"
                if kind == "out" and (stamp := policy(cls, port)) != "newest":
                    text += f" (stamped: {'t' if stamp == 'clock' else 'by the block'})"
                lines.append(f"| {kind} `{port.name}` | {_shape(port)} | {_cell(port.unit)} "
                             f"| {_cell(text)} |")
        lines.append("")
    fields = cls.Params.model_fields
    if fields:
        lines += ["| param | default | description |", "|---|---|---|"]
        for field_name, field in fields.items():
            default = "required" if field.is_required() else \
                f"`{field.get_default(call_default_factory=True)!r}`"
            lines.append(f"| `{field_name}` | {default} | {_cell(field.description or '')} |")
        lines.append("")
    actions = sorted(name for name, method in cls.actions().items()
                     if method is not getattr(Block, name, None))     # not the no-op reset
    if actions:
        lines += [f"Actions (safety entry actions): {', '.join(f'`{a}`' for a in actions)}", ""]
    if cls.transition:
        lines += ["Transition: its input comes from another time domain.", ""]
    return lines


def markdown(types: dict, fields) -> str:
    """The reference for `types` (name → class), grouped by `fields` ((name, package,
    description) …; cli.FIELDS)."""
    groups: dict[str, list] = {}
    for name, cls in sorted(types.items()):
        for field, package, _ in fields:
            if cls.__module__ == package or cls.__module__.startswith(package + "."):
                groups.setdefault(field, []).append((name, cls))
                break
    lines = [HEADER]
    for field, _, what in fields:
        if field in groups:
            names = ", ".join(f"[{name}](#{name})" for name, _ in groups[field])
            lines += [f"- **{field}** ({what}): {names}"]
    lines.append("")
    for field, _, what in fields:
        if field not in groups:
            continue
        lines += [f"## {field}: {what}", ""]
        for name, cls in groups[field]:
            lines += block_section(name, cls)
    return "\n".join(lines).rstrip() + "\n"
