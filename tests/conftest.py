"""Simulation runs shared by several test files: each runs once per session.

- `sim_everything`: graphs/sim.yaml exactly as the file says (23 s: the tap, the square while
  turning), interpreted, every output of every block recorded (tests/data/make_sim_reference.py, as for
  the stored reference run). Shared by tests/test_reference_run.py (the reference run) and
  tests/test_sim_avoidance.py (the file's own scenario).
- `rod_removed`: graphs/sim.yaml balancing for 3 s, then the rod taken away. Shared by
  tests/test_sim.py and tests/test_sim_safety.py.

Runs used by one file only stay there, in module-scoped fixtures. Marks (pyproject.toml):
`slow` for a test or fixture of about a second or more here, `wall` for a test waiting on
the wall clock (a run with clock 'wall', a subprocess); every test runs by default, so
`python -m pytest -m "not slow and not wall"` is the quick loop while editing.

The suite runs on every core and one worker more (pytest-xdist, `-n auto --dist loadgroup
--no-loadscope-reorder` in pyproject.toml, `pytest_xdist_auto_num_workers` below; `-n 0` runs
it in one process). Each test file goes to one worker, so its module-scoped
runs run once, and the files sharing one of the session's runs go to the same worker.
"""

import os
from pathlib import Path

import pytest
from hypothesis import settings

# The property tests draw hypothesis's default 100 examples each (a test asking for its own
# number keeps it), with no deadline (a pause of a busy machine is no failure);
# `HYPOTHESIS_PROFILE=thorough python -m pytest` draws 1000 where a test does not say.
settings.register_profile("blockflow", deadline=None)
settings.register_profile("thorough", parent=settings.get_profile("blockflow"), max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "blockflow"))

ROOT = Path(__file__).resolve().parents[1]
SIM_GRAPH = str(ROOT / "graphs" / "sim.yaml")


SESSION_RUNS = ("sim_everything", "rod_removed")
"""The session-scoped runs below: the files using one of them are one xdist group."""


def pytest_xdist_auto_num_workers(config):
    """`-n auto` (pyproject.toml): one worker more than the cores the suite may use. A fifth
    of the suite's time waits (wall clocks, ptys, subprocesses' start), and a third worker's
    tests run meanwhile: on this 2-core machine 103-105 s against 114-117 s with two,
    interleaved, the same CPU time."""
    return len(os.sched_getaffinity(0)) + 1


def pytest_collection_modifyitems(items):
    """Group the tests for xdist's loadgroup: by file, the files sharing a session run as
    one; the groups with the most `slow` tests first (the workers take groups in this order,
    so the long ones do not come last)."""
    runs_of: dict = {}
    for item in items:
        runs_of.setdefault(item.path, set()).update(
            run for run in SESSION_RUNS if run in item.fixturenames)
        runs_of[item.path].update(mark.args[0] for mark in item.iter_markers("session_run"))
    slow: dict[str, int] = {}
    for item in items:
        runs = sorted(runs_of[item.path])
        item.group = runs[0] if runs else str(item.path.relative_to(ROOT))
        item.add_marker(pytest.mark.xdist_group(item.group))
        slow[item.group] = slow.get(item.group, 0) + (item.get_closest_marker("slow") is not None)
    items.sort(key=lambda item: -slow[item.group])


@pytest.fixture(scope="session")
def sim_everything():
    """graphs/sim.yaml as it stands, every output of every block recorded."""
    from tests.data.make_sim_reference import record_everything

    result = record_everything(SIM_GRAPH, compile=False)     # interpreted, whatever it says
    assert result.error is None, result.error
    return result


@pytest.fixture(scope="session")
def rod_removed():
    """Balancing for 3 s, then the rod is taken away (4 s of balancing)."""
    from test_sim import rod_removed_run

    return rod_removed_run()
