"""The command line: help on every command, the block library listing, clean errors."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.cli import main
from blockflow.graph import build_file

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", [[], ["validate"], ["run"], ["graph"], ["plot"], ["blocks"],
                                     ["safety"], ["emulate"]])
def test_help_on_every_command(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert "usage: blockflow" in capsys.readouterr().out


def test_blocks_lists_the_library(capsys):
    assert main(["blocks"]) == 0
    out = capsys.readouterr().out
    for name in ("constant", "gain", "integrator", "pd", "transition", "unit_delay"):
        assert any(line.split()[0] == name for line in out.splitlines() if line.strip())


def test_blocks_describes_ports_params_units_and_defaults(capsys):
    assert main(["blocks", "integrator"]) == 0
    out = capsys.readouterr().out
    assert "inputs:" in out and "outputs:" in out and "params:" in out
    assert "reset_in" in out and "default 0.0" in out
    assert "initial" in out


def test_blocks_unknown_type_suggests(capsys):
    assert main(["blocks", "integrater"]) == 1
    assert "did you mean 'integrator'?" in capsys.readouterr().err


@pytest.mark.wall
def test_console_script_runs_the_example_graph():
    done = subprocess.run([sys.executable, "-m", "blockflow.cli", "run", "graphs/example.yaml",
                           "--duration", "1"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "control" in done.stdout and "5001" not in done.stdout and "1001" in done.stdout


def test_the_command_runs_blas_on_one_thread_and_a_library_import_changes_nothing():
    child = ("import os, sys; import blockflow.graph; "
             "print(os.environ.get('OPENBLAS_NUM_THREADS', 'unset')); "
             "sys.argv = ['blockflow', 'blocks', 'gain']; from blockflow.command import console; "
             "console(); print(os.environ.get('OPENBLAS_NUM_THREADS', 'unset'))")
    plain = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    for env, expected in ((plain, ["unset", "1"]), (dict(plain, OPENBLAS_NUM_THREADS="2"),
                                                   ["2", "2"])):     # the user's value kept
        done = subprocess.run([sys.executable, "-c", child], env=env, capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        lines = done.stdout.split()
        assert [lines[0], lines[-1]] == expected, done.stdout


@pytest.mark.wall
def test_ctrl_c_while_the_command_loads_is_an_interruption_not_a_traceback():
    # a SIGINT delivered while blockflow.cli is being imported (its numpy, pydantic ...);
    # Python's own handler set, as in a terminal (a job started in the background of a
    # script inherits SIGINT ignored)
    child = ("import os, signal, sys\n"
             "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
             "class Interrupt:\n"
             "    def find_spec(self, name, path=None, target=None):\n"
             "        if name == 'blockflow.cli':\n"
             "            os.kill(os.getpid(), signal.SIGINT)\n"
             "sys.meta_path.insert(0, Interrupt())\n"
             "sys.argv = ['blockflow', 'blocks']\n"
             "from blockflow.command import console\n"
             "sys.exit(console())\n")
    done = subprocess.run([sys.executable, "-c", child], cwd=REPO, capture_output=True,
                          text=True, timeout=60)
    assert (done.returncode, done.stderr) == (130, "blockflow: interrupted\n")


def test_run_with_bad_set_value_is_a_clean_error(capsys):
    status = main(["run", str(REPO / "graphs/example.yaml"), "--set", "pd.f0=fast"])
    err = capsys.readouterr().err
    assert status == 1 and "Traceback" not in err and "f0" in err


def test_run_records_to_npz(tmp_path, capsys):
    import numpy as np
    out = tmp_path / "rec.npz"
    assert main(["run", str(REPO / "graphs/example.yaml"), "--duration", "2", "-o", str(out)]) == 0
    data = np.load(out)
    assert data["position.y"].shape == (2001,)
    assert abs(data["position.y"][-1] - 1.0) < 0.05     # the PD loop has reached its setpoint


def test_a_typo_in_a_subsystems_params_is_an_error(tmp_path, capsys):
    (tmp_path / "sub.yaml").write_text("blockflow: 1\nparams: {k: 2.0}\noutputs: {y: c.y}\n"
                                       "blocks:\n  c: {type: constant, params: {value: '${k}'}}\n")
    (tmp_path / "top.yaml").write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nblocks:\n"
                                       "  m: {type: subsystem, file: sub.yaml, params: {kk: 100}}\n")
    assert main(["validate", str(tmp_path / "top.yaml")]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path / 'top.yaml'}:4:49: block 'm': subsystem" in err
    assert "has no parameter 'kk' (did you mean 'k'?)" in err


def test_duration_takes_units_and_must_be_positive(tmp_path, capsys):
    assert main(["run", str(REPO / "graphs/example.yaml"), "--duration", "500ms"]) == 0
    assert "for 0.5 s" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["run", str(REPO / "graphs/example.yaml"), "--duration", "-1"])
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nrun: {duration: -1s}\n"
                     "blocks:\n  k: {type: constant}\n")
    assert main(["validate", str(graph)]) == 1
    assert "run.duration" in capsys.readouterr().err


def test_unwritable_output_is_refused_before_the_run(capsys):
    assert main(["run", str(REPO / "graphs/example.yaml"), "-o", "/nonexistent/x.npz"]) == 1
    captured = capsys.readouterr()
    assert "not started" not in captured.out and "running" not in captured.out
    assert "--output /nonexistent/x.npz" in captured.err


def test_recordings_keep_the_names_the_file_gives(tmp_path):
    import numpy as np
    (tmp_path / "sub.yaml").write_text("blockflow: 1\noutputs: {y: c.y}\n"
                                       "blocks:\n  c: {type: constant, params: {value: 2.0}}\n")
    (tmp_path / "top.yaml").write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nrecord: [m.y]\n"
                                       "blocks:\n  m: {type: subsystem, file: sub.yaml}\n")
    out = tmp_path / "rec.npz"
    assert main(["run", str(tmp_path / "top.yaml"), "--duration", "0.01", "-o", str(out)]) == 0
    assert np.load(out)["m.y"][-1] == 2.0


def test_missing_safety_file_points_at_the_safety_line(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nsafety: nothere.yaml\n"
                     "blocks:\n  k: {type: constant}\n")
    assert main(["validate", str(graph)]) == 1
    assert f"{graph}:3:9: safety file not found: {tmp_path / 'nothere.yaml'}" in capsys.readouterr().err


def test_set_values_use_the_files_booleans(tmp_path):
    from blockflow.graph import build_file
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\nname: '${mode}'\nparams: {mode: on}\ndomains: {c: {period: 1ms}}\n"
                     "blocks:\n  k: {type: constant}\n")
    assert build_file(str(graph), {"mode": "off"}).loaded.spec.name == "off"


# ---- issue 11: --version, python -m, a closed pipe, safety of a graph, the block listing ----

def test_version(capsys):
    from blockflow import __version__
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"blockflow {__version__}"


def test_python_dash_m_blockflow():
    done = subprocess.run([sys.executable, "-m", "blockflow", "validate", "graphs/example.yaml"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("graphs/example.yaml: ok")


def test_a_closed_pipe_is_quiet():
    """`blockflow blocks | head`: no '[Errno 32] Broken pipe', no traceback, exit 0."""
    child = subprocess.Popen([sys.executable, "-m", "blockflow", "blocks"], cwd=REPO,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()                 # the reader is gone before the first line is written
    err = child.stderr.read().decode()
    assert child.wait(timeout=120) == 0
    assert err == ""
    done = subprocess.run(["bash", "-o", "pipefail", "-c",
                           f"'{sys.executable}' -m blockflow blocks | head -n 1"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == ""
    assert len(done.stdout.splitlines()) == 1


def test_a_stream_closed_at_the_start_is_written_to_nowhere():
    """`blockflow ... >&-` (or 2>&-): stdout is None in Python, and every command ended as an
    internal error ("'NoneType' object has no attribute 'flush'", exit 3); it runs, exit 0."""
    import os
    for fd, command in ((1, ["validate", "graphs/example.yaml"]),
                        (1, ["run", "graphs/example.yaml", "--duration", "0.1"]),
                        (2, ["run", "graphs/example.yaml", "--duration", "0.1"])):
        done = subprocess.run([sys.executable, "-m", "blockflow", *command], cwd=REPO,
                              preexec_fn=lambda: os.close(fd), timeout=120,
                              stdout=subprocess.PIPE if fd == 2 else None,
                              stderr=subprocess.PIPE if fd == 1 else None)
        assert done.returncode == 0, (fd, command, done.stderr)
        assert b"Traceback" not in (done.stderr or b"")
    assert b"ran 0.1 s simulated" in done.stdout            # the other stream as ever


def test_safety_of_a_graph_follows_its_safety_key(capsys, tmp_path):
    assert main(["safety", str(REPO / "safety" / "sim.yaml")]) == 0
    direct = capsys.readouterr().out
    assert main(["safety", str(REPO / "graphs" / "sim.yaml")]) == 0
    captured = capsys.readouterr()
    assert captured.out == direct and captured.err == ""
    assert main(["safety", str(REPO / "graphs" / "sim.yaml"), "--format", "dot"]) == 0
    assert capsys.readouterr().out.startswith("digraph")
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nblocks: {}\n")
    assert main(["safety", str(graph)]) == 1
    assert capsys.readouterr().err.strip() == (
        f"{graph}:1:1: {graph} is a graph without a 'safety:' levels file")
    graph.write_text("blockflow: 1\nsafety: gone.yaml\nblocks: {}\n")
    assert main(["safety", str(graph)]) == 1
    assert capsys.readouterr().err.strip() == (
        f"{graph}:2:9: safety file not found: {tmp_path / 'gone.yaml'}")


def test_blocks_lists_full_first_sentences_grouped_by_field(capsys):
    from blockflow import registry
    from blockflow.cli import first_sentence
    assert main(["blocks"]) == 0
    out = capsys.readouterr().out
    sections, current = {}, None
    for line in out.splitlines():
        if line and not line.startswith(" "):
            current = line.split(":")[0]
            sections[current] = []
        elif line.startswith("  ") and line[2] != " ":
            name, _, text = line.strip().partition(" ")
            sections[current].append([name, text.strip()])
        elif line.strip():
            sections[current][-1][1] += " " + line.strip()
    assert list(sections)[:5] == ["graph", "core", "omnimobot", "io", "sim"]
    for other in list(sections)[5:]:     # third-party blocks (a plugin a test registered)
        assert all(not registry.get(name).__module__.startswith("blockflow.")
                   for name, _ in sections[other])
    assert [name for name, _ in sections["graph"]] == ["subsystem"]
    fields = {"core": "blockflow.blocks.core", "omnimobot": "blockflow.blocks.omnimobot",
              "io": "blockflow.io", "sim": "blockflow.sim"}
    listed = {}
    for field, entries in sections.items():
        for name, text in entries:
            listed[name] = text
            if field in fields:
                assert registry.get(name).__module__.startswith(fields[field] + "."), name
    types = registry.all_types()
    assert set(listed) == set(types) | {"subsystem"}
    for name, cls in types.items():
        if not cls.__doc__:              # a block another test registered without one
            assert not cls.__module__.startswith("blockflow.") and listed[name] == "", name
            continue
        paragraph = " ".join(cls.__doc__.strip().split("\n\n")[0].split())
        assert listed[name] == first_sentence(cls.__doc__), name
        # a whole sentence: it ends the paragraph, or ends in '.', '!' or '?' there
        assert paragraph.startswith(listed[name]) or listed[name].startswith(paragraph), name
        assert listed[name] == paragraph or listed[name][-1] in ".!?" or \
            listed[name].startswith(paragraph), name
    assert listed["laser_scanner_sim"].endswith("one laser period old, as on the robot (4.4.1.2).")
    assert listed["flink_din"].endswith("(inverted for the names in `invert`).")


def test_first_sentence_keeps_abbreviations_and_formulas():
    from blockflow.cli import first_sentence
    assert first_sentence("Gains, e.g. Kp. Then more.") == "Gains, e.g. Kp."
    assert first_sentence("As in Fig. 57 (4.3.1). Details.") == "As in Fig. 57 (4.3.1)."
    assert first_sentence("Voltage, L neglected:\n\n    u = R i\n\nMore.") == \
        "Voltage, L neglected: u = R i"
    assert first_sentence("Reads x. start() opens it.") == "Reads x."


def test_blocks_subsystem_explains_subsystems(capsys):
    assert main(["blocks", "subsystem"]) == 0
    out = capsys.readouterr().out
    assert "unknown block type" not in out
    for word in ("type: subsystem", "file:", "params:", "inputs:", "outputs:", "in.u", "${file_dir}"):
        assert word in out, word
    assert main(["blocks", "subsytem"]) == 1
    assert "did you mean 'subsystem'?" in capsys.readouterr().err


def test_a_params_default_made_by_a_factory_is_shown(capsys):
    assert main(["blocks", "expression"]) == 0
    out = capsys.readouterr().out
    assert "  constants (default {}): named numbers" in out and "PydanticUndefined" not in out


NOTHING_RECORDED = ("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                    "  r: {type: ramp, params: {slope: 1.0}}\n"
                    "  i: {type: integrator, inputs: {u: r.y}}\n")


def test_options_that_would_do_nothing_are_refused(tmp_path, capsys):
    """--flush without an MCAP file, and blocks --markdown with a type, were taken and
    ignored."""
    graph = tmp_path / "g.yaml"
    graph.write_text(NOTHING_RECORDED)
    for output in ([], ["-o", str(tmp_path / "r.npz")]):
        assert main(["run", str(graph), "--duration", "0.01", "--flush", "2", *output]) == 1
        assert "--flush is how often an MCAP recording is written: give -o FILE.mcap" in \
            capsys.readouterr().err
    assert main(["blocks", "--markdown", "gain"]) == 1
    assert "'blockflow blocks gain' shows one type" in capsys.readouterr().err


def test_a_recording_of_nothing_is_said_at_the_run_and_at_the_export(tmp_path, capsys):
    graph, rec = tmp_path / "g.yaml", tmp_path / "r.mcap"
    graph.write_text(NOTHING_RECORDED)
    assert main(["run", str(graph), "--duration", "0.01", "-o", str(rec)]) == 0
    assert f"warning: {rec}: no signal is recorded" in capsys.readouterr().err
    assert main(["export", str(rec), "--to", "csv"]) == 0
    out, err = capsys.readouterr()
    assert out == "" and f"blockflow: {rec}: nothing to export" in err


def test_a_levels_file_or_a_sweep_file_given_as_a_graph_is_named_in_one_line(capsys):
    """They gave 25 lines of schema errors (missing 'blockflow', unknown key 'levels' ...)."""
    root = Path(__file__).resolve().parents[1]
    levels, sweep = root / "safety" / "levels.yaml", root / "graphs" / "sweeps" / "gain_map.yaml"
    assert main(["validate", str(levels), str(sweep)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{levels}:76:1: {levels} is a safety levels file, not a graph: 'blockflow "
                   f"safety {levels}' shows it; a graph binds it with 'safety: FILE'",
                   f"{sweep}:5:1: {sweep} is a sweep file, not a graph: run it with "
                   f"'blockflow sweep {sweep}'"]


def test_a_period_that_is_not_whole_nanoseconds_is_refused_at_its_line(tmp_path, capsys):
    """`period: 1.5ns` validated and ran at 2 ns (to_ns rounded it): the clocks tick in whole
    ns. A period the rounding changes by a millionth or less is rounded (a sweep's
    `0.1:0.2:4` makes 0.1333333333 s), a frequency's is the nearest; other times are float
    seconds (a run of 1.5 ns runs one tick, as before)."""
    text = (REPO / "graphs" / "example.yaml").read_text()
    graph = tmp_path / "g.yaml"
    for written, said in (("period: 1.5ns", "'1.5ns' is 1.5 ns"),
                          ("period: 1.5e-9", "1.5e-09 is 1.5 ns"),
                          ("period: 1500.5ns", "'1500.5ns' is 1500.5 ns")):
        graph.write_text(text.replace("period: 1ms", written))
        assert main(["validate", str(graph)]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"{graph}:10:21: domains.control.period: Value error, {said}: "
                              f"a period is whole nanoseconds"), err
    for period, ns in (("2.5ms", 2_500_000), ("0.0025", 2_500_000), ("1ns", 1),
                       ("300Hz", 3_333_333), ("0.1333333333", 133_333_333),
                       ("1.0000000005s", 1_000_000_000)):
        graph.write_text(text.replace("period: 1ms", f"period: {period}"))
        assert build_file(str(graph)).domains["control"].period_ns == ns, period
    graph.write_text(text.replace("time: 0.5s", "time: 0.5001us"))     # a block's time
    assert main(["validate", str(graph)]) == 0
