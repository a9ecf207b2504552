"""The command line: help on every command, the block library listing, clean errors."""

import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.cli import main

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", [[], ["validate"], ["run"], ["blocks"], ["safety"], ["emulate"]])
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
