"""When numba is loaded: not to build or validate a graph (~1 s of `blockflow validate`
otherwise), but before the first tick of a run whose blocks call compiled kernels from
Python (the plants), and by then the Python blocks' own compiled kernels are made too."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blockflow.compiler.jit import COMPILED

REPO = Path(__file__).resolve().parents[2]
needs_numba = pytest.mark.skipif(not COMPILED, reason="numba is not installed")


def _python(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.parametrize("graph", ["sim", "omnimobot"])
def test_validate_loads_no_numba(graph):
    out = _python("import sys\nfrom blockflow.cli import main\n"
                  f"status = main(['validate', 'graphs/{graph}.yaml'])\n"
                  "print(status, 'numba' in sys.modules)")
    assert out.splitlines()[-1] == "0 False"


@needs_numba
def test_a_run_loads_numba_and_the_blocks_kernels_before_its_first_tick():
    out = _python(
        "from blockflow.graph import build_file\nfrom blockflow.run import Executor\n"
        "from blockflow.compiler import jit\n"
        "graph = build_file('graphs/sim.yaml')\n"
        "board = graph.blocks['board']\n"
        "transition = graph.blocks['control.avoidance.obstacles']\n"
        "seen = []\n"
        "ex = Executor(graph)\n"
        "ex.on_start.append(lambda clock, t: seen.append((jit._numba is not None,\n"
        "    board._hall_counts.__name__, transition._carry.__name__)))\n"
        "print(jit._numba is not None)\n"
        "ex.run(0.002)\n"
        "print(*seen[0])")
    built, started = out.splitlines()[-2:]
    assert built == "False"                          # the build loaded nothing
    loaded, board, transition = started.split()
    assert loaded == "True"
    assert "first_call" not in board and "first_call" not in transition


@needs_numba
@pytest.mark.parametrize("compile", [False, True])
def test_the_plants_kernels_are_loaded_before_the_first_tick_and_none_in_the_ticks(compile):
    """The blocks that call their kernels compiled from Python (the plants, the clearance,
    the scenario figures) and the emulated laser's ray cast: each kernel's machine code is
    there when the run starts, and no tick loads another (loading them from the cache took
    240 ms of the first tick of a wall-clock run; the scenario's, 42 ms, made the safety
    system fault for a stalled domain). In a compiled run the blocks tick inside the
    segments (their own compiled forms are never made); the laser domain is not compiled."""
    out = _python(
        "import json\nfrom blockflow.graph import build_file\n"
        "from blockflow.run import Executor\nfrom blockflow.compiler import contract\n"
        "graph = build_file('graphs/sim.yaml')\n"
        "fns = [d.fn for b in graph.blocks.values() if b.calls_compiled_kernels\n"
        "       for d in contract.kernels_of(b).values()]\n"
        "from blockflow.sim.urg.raycast import first_hits\n"
        "fns.append(first_hits)\n"
        "loaded = lambda: [len(getattr(f.compiled, 'overloads', ())) for f in fns]\n"
        "seen = []\n"
        f"ex = Executor(graph, compile={compile})\n"
        "ex.on_start.append(lambda clock, t: seen.append(loaded()))\n"
        "ex.run(0.05)\n"
        "print(json.dumps([seen[0], loaded()]))")
    at_start, at_end = json.loads(out.splitlines()[-1])
    assert len(at_start) == 7     # robot, rod: step, update; clearance, scenario; ray cast
    assert at_start == at_end
    assert at_start[-1] >= 1
    if not compile:
        assert all(at_start)


@needs_numba
def test_a_cached_start_loads_the_machine_code_without_numbas_compiler():
    """From a warm cache (the first run compiles what it lacks) a run, interpreted (the
    plants' kernels) and compiled (the segments), loads its machine code without refreshing
    numba's typing and lowering registries or importing its array maths
    (`jit.loads_light`): what only a compile needs; nor does it make numba's dispatchers
    for the kernels it never calls compiled from Python, those inside the segments among
    them (`jit.compiled_form`). (That the code loaded so computes what the interpreted blocks
    do: tests/compiled/test_graphs_compiled.py.)"""
    code = ("import sys\nfrom blockflow.run import simulate\nfrom blockflow.compiler import jit\n"
            "errors = [simulate('graphs/sim.yaml', 0.02, compile=c).error for c in (0, 1)]\n"
            "from numba.core.registry import cpu_target\n"
            "print(errors, len(cpu_target.target_context._registries),\n"
            "      'numba.np.arraymath' in sys.modules, len(jit._pending))")
    _python(code)                                     # the cache warm
    *loaded, without_dispatcher = _python(code).splitlines()[-1].rsplit(" ", 1)
    assert loaded == ["[None, None] 0 False"]
    assert int(without_dispatcher) > 100              # of ~150 kernels


def _assign_middle(y, u):
    y[1:3] = u


@needs_numba
def test_a_compiled_slice_assignment_still_refuses_another_size():
    """A kernel's first compile in a process (`jit._before_compiling`:
    `_slice_assignment_errors_unformatted`) compiles the size check of `y[a:b] = u` with a
    constant message: it still copies, and still refuses an input of another size (instead
    of writing past the slice)."""
    from blockflow.compiler import jit
    jit.load_numba()
    assign = jit.kernel(_assign_middle).compiled
    y = np.zeros(4)
    assign(y, np.array([1.0, 2.0]))
    assert y.tolist() == [0.0, 1.0, 2.0, 0.0]
    with pytest.raises(ValueError, match="cannot assign slice from input of different size"):
        assign(y, np.ones(3))
    assert y.tolist() == [0.0, 1.0, 2.0, 0.0]


DAY = 86400.0


def _revisions(root: Path, ages: dict) -> None:
    """Cache folders of old source revisions, last used `ages` seconds before 1e9."""
    for name, age in ages.items():
        folder = root / f"numba-{name}"
        (folder / "core_abc").mkdir(parents=True)
        (folder / "core_abc" / "kernel.nbc").write_bytes(b"machine code")
        os.utime(folder, (1e9 - age, 1e9 - age))


def test_a_new_revision_removes_the_caches_of_all_but_the_few_recently_used(tmp_path,
                                                                             monkeypatch):
    from blockflow.compiler import jit
    _revisions(tmp_path, {"a": 2 * DAY, "b": 3 * DAY, "c": 4 * DAY, "d": 5 * DAY,
                          "e": 1800.0})
    (tmp_path / "generated").mkdir()
    (tmp_path / "numba-notes").write_text("a file, not a revision's folder")
    folder = jit.use_revision(tmp_path, "new", now=1e9)
    assert folder == tmp_path / "numba-new" and folder.is_dir()
    assert folder.stat().st_mtime == 1e9
    # the three most recently used of the others stay (e, a, b), c and d go
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "generated", "numba-a", "numba-b", "numba-e", "numba-new", "numba-notes"]
    # a revision used within the hour stays whatever its rank; the others go
    monkeypatch.setattr(jit, "KEEP_REVISIONS", 0)
    jit.use_revision(tmp_path, "newer", now=1e9 + 60)
    assert sorted(p.name for p in tmp_path.glob("numba-*")) == [
        "numba-e", "numba-new", "numba-newer", "numba-notes"]


def test_a_revision_already_cached_is_marked_used_and_removes_nothing(tmp_path):
    from blockflow.compiler import jit
    _revisions(tmp_path, {"a": 2 * DAY, "b": 3 * DAY, "c": 4 * DAY, "d": 5 * DAY,
                          "e": 6 * DAY})
    jit.use_revision(tmp_path, "d", now=1e9)
    assert len(list(tmp_path.glob("numba-*"))) == 5
    assert (tmp_path / "numba-d").stat().st_mtime == 1e9
    assert (tmp_path / "numba-d" / "core_abc" / "kernel.nbc").read_bytes() == b"machine code"


@needs_numba
def test_loading_numba_uses_its_revisions_cache_and_forgets_old_ones(tmp_path):
    """The caches of old revisions of the kernels' files (an upgrade, an edit) do not pile
    up under `$BLOCKFLOW_CACHE` (tens of MB each)."""
    _revisions(tmp_path, {"a": 2 * DAY, "b": 3 * DAY, "c": 4 * DAY, "d": 5 * DAY})
    done = subprocess.run(
        [sys.executable, "-c", "from blockflow.compiler import jit\n"
                               "print(jit.load_numba().config.CACHE_DIR)"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**{k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"},
             "BLOCKFLOW_CACHE": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    used = Path(done.stdout.strip())
    assert used.parent == tmp_path and used.name.startswith("numba-") and used.is_dir()
    assert sorted(p.name for p in tmp_path.glob("numba-*")) == sorted(
        ["numba-a", "numba-b", "numba-c", used.name])


def test_a_cache_folder_one_may_not_write_is_left_as_it_is(tmp_path):
    from blockflow.compiler import jit
    _revisions(tmp_path, {"a": 2 * DAY, "b": 3 * DAY, "c": 4 * DAY, "d": 5 * DAY})
    (tmp_path / "numba-new").write_text("not a folder: mkdir fails")
    assert jit.use_revision(tmp_path, "new", now=1e9) == tmp_path / "numba-new"
    assert len(list(tmp_path.glob("numba-*"))) == 5          # nothing removed
