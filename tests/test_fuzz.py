"""Fuzzing: mutations of the project's own graph files (bench/fuzz_validate.py's: delete,
duplicate or swap lines, re-indent, odd scalars, inserted YAML syntax), drawn by hypothesis,
never end in a traceback or a hang: validation either accepts the file or reports problems,
each at FILE:LINE:COL of a file that exists. 500 cases on the quicker graphs (the bench runs
10,000 over every graph file)."""

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
import fuzz_validate  # noqa: E402

ORIGINALS = {name: (REPO / name).read_text(encoding="utf-8") for name in fuzz_validate.QUICK}


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    warm = tuple({fuzz_validate.TARGETS[name] for name in fuzz_validate.QUICK})
    return fuzz_validate.copy_tree(tmp_path_factory.mktemp("fuzz"), warm)


@pytest.mark.slow
@settings(max_examples=500, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(name=st.sampled_from(fuzz_validate.QUICK), rnd=st.randoms(use_true_random=False))
def test_a_mutated_graph_is_accepted_or_reported_at_file_line_col(tree, name, rnd):
    path = tree / name
    mutated = fuzz_validate.mutate(ORIGINALS[name], rnd)
    path.write_text(mutated, encoding="utf-8")
    try:
        outcome, detail = fuzz_validate.classify(tree / fuzz_validate.TARGETS[name], timeout=60)
    finally:
        path.write_text(ORIGINALS[name], encoding="utf-8")
    assert outcome in ("ok", "clean error"), f"{outcome}: {detail}\n--- {name}:\n{mutated}"


def test_the_mutations_change_the_file_and_can_break_it(tree):
    """The fuzzing is not vacuous: the mutations change the text, most of them so that it
    is invalid, and the classification sees a problem's FILE:LINE:COL."""
    import random
    rnd = random.Random(7)
    outcomes, changed = [], 0
    for _ in range(40):
        name = "graphs/example.yaml"
        mutated = fuzz_validate.mutate(ORIGINALS[name], rnd)
        changed += mutated != ORIGINALS[name]
        (tree / name).write_text(mutated, encoding="utf-8")
        outcomes.append(fuzz_validate.classify(tree / name)[0])
    (tree / name).write_text(ORIGINALS[name], encoding="utf-8")
    assert changed >= 35
    assert outcomes.count("clean error") >= 20 and set(outcomes) <= {"ok", "clean error"}
