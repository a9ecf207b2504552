"""Tuned values and the graph's files: `save` writes them back, `Watcher` reads edits live.

- `save(graph, tuner)`: every tuned param's current value is written where its value was
  written — following `${a.b}` to the definition (blockflow.load `FlatBlock.written`), into
  the file that holds it. Only that scalar's text changes: the file is composed by
  ruamel.yaml, whose nodes know where each scalar starts and ends, and the new text replaces
  exactly that span, so comments, order, flow style and spacing stay as they were (a full
  ruamel dump would restyle `{a: 1}` mappings, `null`s and aligned columns). A value
  written as an expression, given by `--set`, not written at all (a default), or whose
  definition other params read too (the files, loaded again with it in place, would give
  another param a number the run does not have) is not saved to a file:
  `save(..., patch=FILE)` writes `--set` lines for every tuned value.
- `Watcher`: on saving any of the graph's files (watchfiles), build the graph again; when
  only tunable values changed, retune them live (one command, so they land together) and
  print what changed; otherwise print what is structural and keep running unchanged.
"""

from __future__ import annotations

import os
import shlex
import threading
from typing import Any

from .atomic import replacing
from .errors import ConfigError
from .safety.answer import Answer, refusal

# ---- save -----------------------------------------------------------------------------------


def tuned(tuner, patch: bool = False, files=None) -> dict[tuple[str, str], Any]:
    """(block, param) → the current value of every param changed while running and not what
    the files hold (where a save or a watched edit put it since the start:
    `Tuner.in_files`; else `files`, the values the files give, block → its params as plain
    data, when the run's --set gave some params others; else the value at the start); for a
    `patch` of --set lines also one the files hold now that is not the start's (saved
    before). A pd switched to f0, D and back: nothing of it."""
    start, current = {}, {}
    for _, block, param, old, new in tuner.log:
        start.setdefault((block, param), old)
        current[(block, param)] = new

    def other(a, b) -> bool:
        return type(a) is not type(b) or a != b

    def in_files(key):
        if key in tuner.in_files:
            return tuner.in_files[key]
        if files is None:
            return start[key]
        value = files.get(key[0], _MISSING)
        for part in key[1].split("."):
            value = value.get(part, _MISSING) if isinstance(value, dict) else _MISSING
        if value is _MISSING:           # not known: in a patch (unlike any value), else
            return value if patch else start[key]             # as the run started
        return value

    return {key: value for key, value in current.items()
            if other(value, in_files(key)) or (patch and other(value, start[key]))}


_MISSING = object()


def _files_values(graph, overrides):
    """Block → its params as the graph's files give them, without the run's --set (None
    when the run had none: the files gave what the run started with); {} when the files do
    not load so (no value is known to be theirs)."""
    if not overrides:
        return None
    values = _Check(graph, None)._numbers({})
    return {} if isinstance(values, str) else values


def save(graph, tuner, patch: str | None = None, overrides=None) -> list[str]:
    """Write the tuned values into their files (or `patch`: a file of `--set` lines).
    Returns one line per value: where it went, or why it did not (an `Answer` whose
    `error` is set, blockflow.safety.channel). A value is not saved
    when its definition is read by other params too: the graph's files with it in place
    (loaded as the run was, `overrides`: its `--set`; `_Check`) would give another param a
    number the run does not have, or would not load."""
    values = tuned(tuner, patch is not None, _files_values(graph, overrides))
    if patch is not None:               # (written even with no line: the files say it all)
        lines = [f"--set {shlex.quote(f'{block}.{param}={_yaml(tuner, block, param, value)}')}"
                 for (block, param), value in values.items()]
        _write(patch, "".join(f"{line}\n" for line in lines))
        return [f"{patch}: {line}" for line in lines] or \
            [f"{patch}: no --set needed: " + ("nothing tuned yet" if not tuner.log else
                                              "every value tuned is what the files hold")]
    if not tuner.log:
        return ["nothing tuned yet"]
    if not values:
        return ["nothing to save: every value tuned is what the files hold"]
    edits: dict[str, dict[tuple, tuple[str, list[str]]]] = {}
    report, written_at = [], {}     # the lines naming where a value went: filled in below
    keys = {}
    for (block, param), value in values.items():
        flat = graph.loaded.blocks[block]
        written, _ = flat.written(tuple(param.split(".")))
        name = f"{block}.{param}"
        if written.override is not None:
            report.append(refusal(f"{name}: not saved: given by {written.mark().path} "
                                  f"(save --patch)"))
            continue
        if not written.exact:
            report.append(refusal(f"{name}: not saved: not written in a file (a default of "
                                  f"the block); add it, or save --patch"))
            continue
        raw = _raw(written)
        if isinstance(raw, str) and "${" in raw:
            report.append(refusal(f"{name}: not saved: {written.mark()} computes it ({raw}); "
                                  f"save --patch"))
            continue
        text = _yaml(tuner, block, param, value)
        path = written.doc.path
        previous = edits.setdefault(path, {}).get(written.path)
        if previous is not None and previous[0] != text:
            report.append(refusal(f"{name}: not saved: {written.mark()} also gives "
                                  f"{previous[1][0]} = {previous[0]}"))
            continue
        edits[path].setdefault(written.path, (text, []))[1].append(name)
        written_at[name] = (len(report), path, written.path, written.mark())
        keys[name] = ((block, param), value)
        report.append(f"{name} = {text}")
    sources = {}
    for path in edits:
        with open(path, encoding="utf-8") as handle:
            sources[path] = handle.read()
        _replaced(path, sources[path], {}, {})        # still YAML? (else nothing is saved)

    def refuse(path, key, problem):
        _, names = edits[path].pop(key)
        for name in names:
            index, _, _, mark = written_at.pop(name)
            report[index] = refusal(f"{name}: not saved: {mark} {problem}; save --patch")

    for (path, key), problem in _Check(graph, overrides).refused(edits, sources).items():
        refuse(path, key, problem)
    marks, texts = {}, {}
    for path, changes in edits.items():          # every file edited first, then written
        if changes:
            texts[path] = _replaced(path, sources[path],
                                    {key: text for key, (text, _) in changes.items()},
                                    marks.setdefault(path, {}))
    for path, text in texts.items():
        _write(path, text)
    tuner.in_files.update(keys[name] for name in written_at)
    for index, path, key, _ in written_at.values():   # the file as it is now: edited since?
        line, col = marks[path][key]
        report[index] = f"{path}:{line}:{col}: {report[index]}"
    return report


class _Check:
    """What saving values would do to the other params: the graph's files loaded again
    with the edited texts in place of theirs (blockflow.yamlfile.texts_in_place: nothing
    written, every path as it is), as the run loaded them (its `--set`), compared with the
    files as they are and with the running blocks (a number they do not have is a
    change), and the domains' periods and the run's settings (not tunable: any change)."""

    def __init__(self, graph, overrides):
        self.graph, self.overrides = graph, overrides
        self.before = None

    def refused(self, edits: dict, sources: dict) -> dict:
        """(path, key) → why that value may not be saved (one its file cannot take, or one
        that changes another). One load of all the values together (and one of the files
        as they are); when that changes something, each value alone, then the others added
        one by one, each kept only if the set still changes nothing."""
        values = {(path, key): text for path, changes in edits.items()
                  for key, (text, _) in changes.items()}
        if not values:
            return {}
        self.before = self._numbers({})
        if isinstance(self.before, str):
            raise ValueError(f"the graph's files do not load now ({self.before})")
        if self._problem(values, sources) is None:
            return {}
        refused = {item: problem for item in values
                   if (problem := self._problem({item: values[item]}, sources)) is not None}
        kept: dict = {}
        for item in values:
            if item in refused:
                continue
            problem = self._problem({**kept, item: values[item]}, sources) if kept else None
            if problem is None:
                kept[item] = values[item]
            else:
                with_ = ", ".join(name for path, key in kept for name in edits[path][key][1])
                refused[item] = f"{problem}, saved with {with_}"
        return refused

    def _problem(self, values: dict, sources: dict) -> str | None:
        texts = {}
        try:
            for path in {path for path, _ in values}:
                texts[path] = replace_scalars(sources[path], {key: text for (p, key), text
                                                              in values.items() if p == path})
        except ValueError as error:
            return f"cannot take it ({error})"
        after = self._numbers(texts)
        if isinstance(after, str):
            return f"would make the files not load ({after})"
        changed = []
        for block, params in self.before.items():
            now = after.get(block, params)
            if block is None:                          # the graph's own: any change
                changed += [f"{name} {old} -> {new}"
                            for name, (old, new) in _numbers_apart(params, now)]
                continue
            unlike_the_run = dict(_numbers_apart(self.graph.blocks[block].p.model_dump(), now))
            changed += [f"{block}.{param} {old} -> {new}"
                        for param, (old, new) in _numbers_apart(params, now)
                        if param in unlike_the_run]
        if changed:
            return f"is read by other values too (saved, it would change {', '.join(changed)})"
        return None

    def _numbers(self, texts: dict[str, str]):
        """Block → its params (plain data), and None → the domains' and the run's settings,
        from the files with `texts` in their place; or the first problem (FILE:LINE:COL:
        ...) when they do not load."""
        from .load import load
        from .spec import validate
        from .yamlfile import texts_in_place

        try:
            with texts_in_place(texts):
                loaded = load(self.graph.loaded.path, self.overrides)
        except ConfigError as error:
            return str(error.problems[0])
        if loaded.problems:
            return str(loaded.problems[0])
        numbers = {None: {"domains": {name: domain.model_dump() for name, domain
                                      in loaded.spec.domains.items()},
                          "run": loaded.spec.run.model_dump()}}
        for name, block in self.graph.blocks.items():
            flat = loaded.blocks.get(name)
            if flat is None:
                continue
            model, problems = validate(type(block.p), flat.spec.params or {}, flat.doc,
                                       flat.path + ("params",),
                                       context=f"block '{name}': params: ", origin=flat.origin)
            if model is None:
                return str(problems[0])
            numbers[name] = model.model_dump()
        return numbers


def _numbers_apart(running, reloaded, path: str = ""):
    """(path, (running, reloaded)) of the numbers that differ (nested dicts and lists)."""
    if isinstance(running, dict) and isinstance(reloaded, dict):
        for key in running:
            if key in reloaded:
                yield from _numbers_apart(running[key], reloaded[key], f"{path}{key}.")
    elif isinstance(running, list) and isinstance(reloaded, list) and \
            len(running) == len(reloaded):
        for i, (a, b) in enumerate(zip(running, reloaded)):
            yield from _numbers_apart(a, b, f"{path}{i}.")
    elif isinstance(running, (int, float)) and isinstance(reloaded, (int, float)) and \
            running != reloaded and not (running != running and reloaded != reloaded):
        yield path.rstrip("."), (running, reloaded)


def _replaced(path: str, source: str, values: dict[tuple, str], marks: dict) -> str:
    """`replace_scalars` on a file's text; ValueError naming the file's place when it is no
    longer valid YAML (edited since the run started)."""
    from ruamel.yaml.error import MarkedYAMLError, YAMLError
    try:
        return replace_scalars(source, values, marks)
    except MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else path
        raise ValueError(f"{where}: {error.problem or error.context} (the file is not valid "
                         f"YAML now): nothing saved") from None
    except YAMLError as error:
        raise ValueError(f"{path}: {error} (the file is not valid YAML now): nothing "
                         f"saved") from None


def replace_scalars(source: str, values: dict[tuple, str], marks: dict | None = None) -> str:
    """`source` with the scalar at each key path replaced by its text (nothing else moves).
    `marks`: filled with key path → (line, column) of each scalar (1-based)."""
    from ruamel.yaml import YAML
    from ruamel.yaml.nodes import ScalarNode

    root = YAML(typ="rt").compose(source)
    spans: dict[tuple[int, int], str] = {}
    for path, text in values.items():
        node = _node(root, path)
        where = ".".join(map(str, path))
        if node is None:
            raise ValueError(f"nothing at {where} now (the file was edited since the run "
                             f"started)")
        if not isinstance(node, ScalarNode):
            raise ValueError(f"{where} is a list or a mapping in the file, not one value")
        span = (node.start_mark.index, node.end_mark.index)
        if spans.setdefault(span, text) != text:          # one scalar by two paths (an alias)
            raise ValueError(f"{where} is also written by another value saved (an alias), "
                             f"with {spans[span]}")
        if marks is not None:
            marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    for (start, end), text in sorted(spans.items(), reverse=True):
        source = source[:start] + text + source[end:]
    return source


def _node(node, path: tuple):
    from ruamel.yaml.nodes import MappingNode, SequenceNode

    for part in path:
        if isinstance(node, MappingNode):
            node = next((v for k, v in node.value if k.value == str(part)), None)
        elif isinstance(node, SequenceNode) and isinstance(part, int) and part < len(node.value):
            node = node.value[part]
        else:
            return None
        if node is None:
            return None
    return node


def _raw(written):
    data = written.doc.data
    for part in written.path:
        data = data[part]
    return data


def _yaml(tuner, block: str, param: str, value) -> str:
    """The value as YAML text: as it was typed when it was (`2ms`), else its plain form."""
    from .tune import _read

    typed = tuner.texts.get((block, param))
    if typed is not None and "\n" not in typed and "#" not in typed and typed != "None" and \
            isinstance(_read(typed), bool) == isinstance(value, bool):
        return typed                       # (not `true` for a number the model made of it)
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (int, float)):
        return repr(value)
    import json
    return json.dumps(value)


def _write(path: str, text: str) -> None:
    with replacing(path) as temporary, open(temporary, "w", encoding="utf-8") as handle:
        handle.write(text)


def saver(graph, tuner, overrides=None):
    """The `save [--patch FILE]` command for blockflow.tune's command language: an error
    (`Answer.error`) when a value was not saved."""
    def command(words: list[str]) -> Answer:
        patch = None
        if words[:1] == ["--patch"]:
            if len(words) != 2:
                return refusal("save: --patch needs a FILE")
            patch = words[1]
        elif words:
            return refusal("save: takes nothing (into the files the values came from) or "
                           "--patch FILE")
        try:
            lines = save(graph, tuner, patch, overrides)
        except (OSError, ValueError, ConfigError) as error:
            return refusal(f"save: {error}")
        return Answer("\n".join(lines), any(getattr(line, "error", False) for line in lines))
    return command


# ---- watch ----------------------------------------------------------------------------------

def _graph_docs(loaded) -> set[str]:
    docs, scopes = set(), [loaded.scope]
    while scopes:
        scope = scopes.pop()
        if scope is not None:
            docs.add(os.path.abspath(scope.doc.path))
            scopes.extend(scope.subsystems.values())
    return docs


def structure(graph) -> dict:
    """What may not change while running: blocks, types, domains, wiring, records, levels."""
    loaded = graph.loaded
    blocks = {name: (flat.spec.type, graph.domain_of.get(name),
                     tuple(sorted((port, str(source)) for port, source in flat.inputs.items())))
              for name, flat in loaded.blocks.items()}
    domains = {name: (d.period_ns, d.spec.priority, d.spec.cpu) for name, d in graph.domains.items()}
    levels = []
    for path in loaded.files():
        if loaded.safety_path and path not in _graph_docs(loaded):
            with open(path, "rb") as handle:
                levels.append(handle.read())
    return {"blocks": blocks, "domains": domains, "record": list(loaded.spec.record),
            "safety levels": levels}


def leaves(params) -> dict[str, Any]:
    """A Params model as {'tip.f0': value, ...} (nested models by their fields)."""
    out = {}

    def walk(prefix, data):
        for key, value in data.items():
            if isinstance(value, dict):
                walk(f"{prefix}{key}.", value)
            else:
                out[f"{prefix}{key}"] = value
    walk("", params.model_dump())
    return out


def differences(old: dict, new: dict) -> list[str]:
    """What differs between two `structure`s, in words."""
    said = []
    old_blocks, new_blocks = old["blocks"], new["blocks"]
    for name in new_blocks.keys() - old_blocks.keys():
        said.append(f"block '{name}' added")
    for name in old_blocks.keys() - new_blocks.keys():
        said.append(f"block '{name}' removed")
    for name in old_blocks.keys() & new_blocks.keys():
        (t0, d0, i0), (t1, d1, i1) = old_blocks[name], new_blocks[name]
        if t0 != t1:
            said.append(f"block '{name}': type {t0} -> {t1}")
        if d0 != d1:
            said.append(f"block '{name}': domain {d0} -> {d1}")
        if i0 != i1:
            changed = sorted(set(i0) ^ set(i1))
            ports = sorted({port for port, _ in changed})
            said.append(f"block '{name}': inputs rewired ({', '.join(ports)})")
    for key in ("domains", "record", "safety levels"):
        if old[key] != new[key]:
            said.append(f"{key} changed")
    return sorted(said)


LIVE_MS = 50
"""How long the watch thread waits for a change before it says it is waiting (an empty set
of changes): the first time says the watch is on."""


class Watcher:
    """Watch the graph's files while it runs (a thread); see the module docstring."""

    def __init__(self, graph, tuner, overrides=None, write=None, debounce_ms: int = 200):
        import watchfiles

        self.graph, self.tuner, self.overrides = graph, tuner, overrides
        self.write = write or (lambda text: print(text, flush=True))
        self.files = graph.loaded.files()
        self.structure = structure(graph)
        self.params = {name: leaves(block.p) for name, block in graph.blocks.items()
                       if name in graph.loaded.blocks}
        self._stop = threading.Event()
        folders = sorted({os.path.dirname(f) for f in self.files})
        files = set(self.files)

        live = threading.Event()
        failed = []

        def loop():
            # (the empty sets of the timeouts say that the watch is on: its first)
            try:
                for changes in watchfiles.watch(*folders, stop_event=self._stop,
                                                recursive=False, debounce=debounce_ms,
                                                raise_interrupt=False, rust_timeout=LIVE_MS,
                                                yield_on_timeout=True,
                                                watch_filter=lambda change, path:
                                                os.path.abspath(path) in files):
                    live.set()
                    if not changes:
                        continue
                    try:
                        self.reload()
                    except Exception as error:        # never take the run down
                        self.write(f"watch: {type(error).__name__}: {error}")
            except Exception as error:     # no watch (inotify's limit reached, a folder gone)
                failed.append(f"{type(error).__name__}: {error}")
                live.set()

        self._thread = threading.Thread(target=loop, name="watch", daemon=True)
        self._thread.start()
        live.wait(5.0)          # said once a save is seen (one right after was missed)
        if failed:
            self.write(f"watch: not watching the files: {failed[0]}")
        else:
            self.write(f"watch: {len(self.files)} files: "
                       + ", ".join(os.path.relpath(f) for f in self.files))

    def reload(self) -> str:
        """Build the graph from the files again and apply or report the difference."""
        from .graph import build
        from .load import load

        try:
            new = build(load(self.graph.loaded.path, self.overrides))
        except ConfigError as error:
            return self._say(f"watch: the files are invalid; nothing applied:\n{error}")
        said = differences(self.structure, structure(new))
        changes, edited = {}, {}
        for name, block in new.blocks.items():
            if name not in self.params:
                continue
            for param, value in leaves(block.p).items():
                if self.params[name].get(param) != value:
                    reason = self.tuner._not_tunable(self.graph.blocks[name], param)
                    if reason:
                        said.append(f"{name}.{param}: {reason}")
                    else:
                        changes[f"{name}.{param}"] = value
                        edited[(name, param)] = value
        if said:
            return self._say("watch: structural change, not applied (restart to apply): "
                             + "; ".join(said))
        if not changes:
            return self._say("watch: saved, nothing changed")
        reply = self.tuner.tune(changes, wait=5.0)
        if reply.ok and not reply.pending:
            self.tuner.in_files.update(edited)          # what the files hold now
            for name, block in new.blocks.items():
                if name in self.params:
                    self.params[name] = leaves(block.p)
            return self._say(f"watch: applied {reply}" if reply.applied else f"watch: {reply}")
        return self._say(f"watch: {reply}")

    def _say(self, text: str) -> str:
        self.write(text)
        return text

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
