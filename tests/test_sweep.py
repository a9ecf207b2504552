"""blockflow sweep (issue 14): value specs and plans by hand, and whole sweeps of 1 s runs
of graphs/balance.yaml on Dask: a LocalCluster of 2 workers, the same sweep on a `dask
scheduler` and a `dask worker` started here (on 127.0.0.1), and a resume after Ctrl-C."""

import contextlib
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from blockflow.cli import main
from blockflow.errors import ConfigError
from blockflow.sweep import engine, results
from blockflow.sweep.files import graph_files, materialize
from blockflow.sweep.plan import Draw, Plan, file_marks, parse_spec, read_sweep_file, run_key
from blockflow.sweep.task import run_one

ROOT = Path(__file__).resolve().parents[1]
GRAPH = str(ROOT / "graphs" / "balance.yaml")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

# 2 x 2: the tip gain x the tap's size, the tap on the rod itself at 0.2 s; of the four,
# the best gains with the 0.3 rad tap topple the rod (max |phi| 0.26 and 0.35 in the others)
GRID = ["--vary", "pendulum.tip.f0=0.91514,0.5", "--vary", "disturbance.angle=[0.2, 0],[0.3, 0]",
        "--vary", "disturbance.start=0.2", "--vary", "disturbance.mode=state",
        "--duration", "1s"]
FALLS = (0.91514, "[0.3, 0]")


# ---- specs and plans -------------------------------------------------------------------------
def test_value_specs():
    assert parse_spec("1,2.5,x") == [1, 2.5, "x"]
    assert parse_spec("{f0: 1, D: 0.7},{f0: 2}") == [{"f0": 1, "D": 0.7}, {"f0": 2}]
    assert parse_spec("[0.1, 0],[0.2, 0]") == [[0.1, 0], [0.2, 0]]
    assert parse_spec("0:1:5") == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert parse_spec("log:0.1:10:3") == pytest.approx([0.1, 1.0, 10.0])
    assert parse_spec("normal(1, 0.5)") == Draw("normal", 1.0, 0.5)
    assert parse_spec("uniform(-1,1)") == Draw("uniform", -1.0, 1.0)
    assert parse_spec("a:b,normal") == ["a:b", "normal"]          # text, not a misspelt form
    for bad, message in [("log:0:1:3", "a, b > 0"), ("0:1:0", "whole number"),
                         ("normal(1,0)", "sigma"), ("uniform(2,1)", "b > a"),
                         ("0:x:3", "not a number"), ("log:1:2", "three parts"),
                         ("1:2", "a range is a:b:n"), ("0.1:0.5:3:4", "a range is a:b:n"),
                         ("1,2:3", "'2:3': a range is a:b:n"),
                         ("normal(0.5)", "a draw is normal"), ("uniform (1)", "a draw is")]:
        with pytest.raises(ValueError, match=message):
            parse_spec(bad)


def test_a_plan_crosses_cases_values_and_samples():
    plan = Plan("g.yaml", {"a": [1, 2], "b": Draw("uniform", 0.0, 1.0)},
                cases={"x": {"c": 0}, "y": {}}, samples=3, seed=7)
    assert len(plan.runs) == 2 * 2 * 3
    draws = np.random.default_rng(7).uniform(0.0, 1.0, 3).tolist()
    assert [r["overrides"]["b"] for r in plan.runs[:3]] == draws     # the same per value
    assert plan.runs[0] == {"case": "x", "sample": 0, "overrides": {"c": 0, "a": 1, "b": draws[0]}}
    assert plan.runs[-1]["case"] == "y" and "c" not in plan.runs[-1]["overrides"]
    assert len({run_key(r) for r in plan.runs}) == len(plan.runs)
    assert Plan("g", {"a": [1, 2]}).scale("a") == "linear"
    assert Plan("g", {"a": parse_spec("log:1:100:3")}).scale("a") == "log"
    with pytest.raises(ValueError, match="Monte Carlo"):
        Plan("g", {"a": [1, 2]}, samples=5)


def test_a_sweep_file_is_checked_where_written(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("sweep:\n  graph: g.yaml\n  vary: {a: '1:2:3'}\n  sampels: 3\n")
    with pytest.raises(ConfigError, match=r"s.yaml:4:3: .*unknown key 'sampels'"):
        read_sweep_file(str(path))
    path.write_text("sweep:\n  graph: sub/g.yaml\n  vary: {a: '1:2:3', b: [1, 2]}\n")
    spec = read_sweep_file(str(path))
    assert spec.graph == str(tmp_path / "sub" / "g.yaml")
    assert read_sweep_file(GRAPH) is None                          # a graph file


def test_the_graph_travels_as_text():
    files = graph_files(str(ROOT / "graphs" / "sim.yaml"))
    assert files.top == "graphs/sim.yaml"
    assert set(files.texts) == {"graphs/sim.yaml", "graphs/control/control_system.yaml",
                                "graphs/control/avoidance.yaml", "graphs/control/pendulum_control.yaml",
                                "graphs/control/robot_control.yaml", "safety/sim.yaml",
                                "safety/levels.yaml",          # safety/sim.yaml extends it
                                "graphs/worlds/sim_world.yaml"}
    folder = materialize(files)
    assert (Path(folder) / "safety" / "sim.yaml").read_text() == (ROOT / "safety" / "sim.yaml").read_text()
    assert materialize(files) == folder
    # the copy alone is the whole graph: it builds there, its world from there too
    from blockflow.graph import build_file
    graph = build_file(str(Path(folder) / files.top))
    assert graph.blocks["laser"].p.world.startswith(folder)


def test_bad_paths_and_metrics_stop_the_sweep_before_it_runs(tmp_path, capsys):
    out = tmp_path / "r.parquet"
    assert main(["sweep", GRAPH, "--vary", "pendulum.tip.f00=1,2", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("--vary pendulum.tip.f00=1:") and "no parameter 'tip.f00'" in err
    assert "did you mean 'tip.f0'?" in err
    assert main(["sweep", GRAPH, "--vary", "pendulum.tip.f0=1,2", "--metric", "scenario.rms",
                 "-o", str(out)]) == 1
    assert "--metric scenario.rms: no such metric" in capsys.readouterr().err
    assert not out.exists()


def test_a_path_varied_twice_or_inside_another_is_refused(tmp_path, capsys):
    out = tmp_path / "r.parquet"
    for twice in (["pendulum.tip.f0=0.5", "pendulum.tip.f0=0.9"],
                  ["pendulum.tip={f0: 0.5}", "pendulum.tip.f0=0.9"],
                  ["pendulum.tip.f0=0.9", "pendulum.tip={f0: 0.5}"]):
        assert main(["sweep", GRAPH, "--vary", twice[0], "--vary", twice[1],
                     "-o", str(out)]) == 1
        err = capsys.readouterr().err
        assert "--vary pendulum.tip.f0 is" in err and ("given twice" in err or
                                                      "inside --vary pendulum.tip:" in err), err
    assert not out.exists()
    with pytest.raises(ValueError, match="inside --vary a.b"):
        Plan("g", {"a.b.c": [1], "a.b": [{"c": 2}]})
    assert len(Plan("g", {"a.b": [1], "a.bc": [2, 3]}).runs) == 2     # only a prefix


def test_workers_below_one_are_an_argument_error(tmp_path):
    out = tmp_path / "r.parquet"
    for workers in ("-2", "0"):
        proc = subprocess.run([sys.executable, "-m", "blockflow", "sweep", GRAPH, "--vary",
                               "pendulum.tip.f0=0.5", "--workers", workers, "-o", str(out)],
                              env=ENV, cwd=tmp_path, capture_output=True, text=True,
                              timeout=60)              # it hung at a cluster of -2
        assert proc.returncode == 1 and "--workers: must be at least 1" in proc.stderr
    assert not out.exists()


def test_a_missing_folder_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    missing = tmp_path / "missing"
    for option in (["-o", str(missing / "r.parquet")],
                   ["-o", str(tmp_path / "r.parquet"), "--plot", str(missing / "p.png")]):
        assert main(["sweep", GRAPH, "--vary", "pendulum.tip.f0=0.5", "--duration", "0.1",
                     "--workers", "1", *option]) == 1
        assert "its folder does not exist" in capsys.readouterr().err
    assert not missing.exists() and not (tmp_path / "r.parquet").exists()

    @contextlib.contextmanager
    def no_scheduler(workers, scheduler):
        raise OSError("Timed out trying to connect")
        yield

    monkeypatch.setattr(engine, "client", no_scheduler)
    sweep = engine.prepare(Plan(GRAPH, {"pendulum.tip.f0": [0.5]}), GRAPH, 0.1)
    with pytest.raises(OSError):
        engine.run(sweep, str(tmp_path / "r.parquet"), scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "r.parquet").exists()          # nothing ran: no empty folder


def test_a_bad_case_is_placed_in_the_sweep_file(tmp_path, capsys):
    """A case's path the graph lacks stops the sweep at the sweep file's line; a case's
    value that does not fit is its run's row, placed there too."""
    path = tmp_path / "s.yaml"
    path.write_text(f"sweep:\n  graph: {GRAPH}\n  cases:\n    bad:\n      hall.nois: 1\n")
    assert main(["sweep", str(path), "-o", str(tmp_path / "r.parquet")]) == 1
    assert capsys.readouterr().err.startswith(f"{path}:5:7: no parameter 'hall.nois'")
    path.write_text(f"sweep:\n  graph: {GRAPH}\n  cases:\n    bad:\n      hall.noise: -1\n")
    spec = read_sweep_file(str(path))
    plan = Plan(spec.graph, {}, spec.cases, marks=file_marks(spec, str(path)))
    sweep = engine.prepare(plan, GRAPH, 0.1)
    (run,) = plan.runs
    row = run_one(sweep.files, run["overrides"], 0.1, [], plan.written(run))
    assert row["status"] == "invalid" and row["message"].startswith(f"{path}:5:7: "), row
    assert "noise" in row["message"]


def test_a_case_that_sets_a_varied_path_is_refused(tmp_path, capsys):
    """The varied value would replace the case's in every run of it: refused at the case's
    line in the sweep file, or as an argument error (no file)."""
    path = tmp_path / "s.yaml"
    path.write_text(f"sweep:\n  graph: {GRAPH}\n  vary:\n    pendulum.tip.f0: [0.4, 0.5]\n"
                    f"  cases:\n    slow:\n      pendulum.tip: {{f0: 0.3}}\n"
                    f"    fast:\n      hall.noise: 0\n      pendulum.tip.f0: 0.6\n")
    assert main(["sweep", str(path), "-o", str(tmp_path / "r.parquet")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{path}:7:7: case 'slow' sets pendulum.tip and the sweep varies "
                   f"pendulum.tip.f0: set it in the case or vary it, not both",
                   f"{path}:10:7: case 'fast' sets pendulum.tip.f0 and the sweep varies "
                   f"pendulum.tip.f0: set it in the case or vary it, not both"], err
    assert not (tmp_path / "r.parquet").exists()
    with pytest.raises(ValueError, match="case 'x' sets a.b and the sweep varies a.b: "):
        Plan("g", {"a.b": [1, 2]}, {"x": {"a.b": 3}})
    assert len(Plan("g", {"a.b": [1, 2]}, {"x": {"a.bc": 3}}).runs) == 2     # only a prefix


@pytest.fixture
def no_runs(monkeypatch):
    """A sweep that gets as far as its runs fails the test (its checks came too late)."""
    def ran(*args, **kwargs):
        raise AssertionError("the sweep ran its runs")

    monkeypatch.setattr(engine, "run", ran)


def test_what_plot_cannot_draw_is_refused_before_any_run(tmp_path, capsys, no_runs):
    """Everything about --plot that is known before the runs: the file's format, the metric,
    the number and kind of varied values (a mapping or a text is no axis: it drew empty axes
    with exit 0), --plot-metric without --plot."""
    out, png = tmp_path / "r.parquet", tmp_path / "p.png"
    one = [GRAPH, "--vary", "pendulum.tip.f0=0.9"]
    cases = tmp_path / "cases.yaml"
    cases.write_text(f"sweep:\n  graph: {GRAPH}\n  cases:\n    a: {{}}\n    b: {{hall.noise: 0}}\n")
    metric = tmp_path / "metric.yaml"
    metric.write_text(f"sweep:\n  graph: {GRAPH}\n  vary: {{pendulum.tip.f0: [0.9]}}\n"
                      f"  plot: {{metric: scenario.nosuch}}\n")
    for given, said in [
        ([*one, "--plot-metric", "scenario.rms_tip_eror_m", "--plot", str(png)],
         ("blockflow: --plot-metric scenario.rms_tip_eror_m: not a float metric of this sweep "
          "(did you mean 'scenario.rms_tip_error_m'?); its float metrics: scenario.")),
        ([*one, "--plot-metric", "scenario.recovery", "--plot", str(png)],
         "--plot-metric scenario.recovery: not a float metric of this sweep"),
        ([*one, "--metric", "scenario.rms_*", "--plot-metric", "scenario.max_phi_rad",
          "--plot", str(png)], "--plot-metric scenario.max_phi_rad: not a float metric"),
        ([*one, "--metric", "scenario.rod", "--plot", str(png)],
         (f"blockflow: --plot {png}: the sweep has no float metric to draw (its metrics: "
          f"scenario.rod)")),
        ([str(metric), "--plot", str(png)],
         f"blockflow: {metric}:4:18: plot: metric scenario.nosuch: not a float metric"),
        ([*one, "--plot", str(tmp_path / "ex.yaml")],
         (f"blockflow: --plot {tmp_path / 'ex.yaml'}: '.yaml' is not an image format "
          f"matplotlib writes; the formats: ")),
        ([*one, "--plot", str(tmp_path / "ex")], f"--plot {tmp_path / 'ex'}: no extension"),
        ([*one, "--plot-metric", "scenario.max_phi_rad"],
         "blockflow: --plot-metric scenario.max_phi_rad: needs --plot FILE.png"),
        ([GRAPH, "--vary", "pendulum.tip.f0=0.9,1", "--vary", "hall.noise=0,0.5", "--vary",
          "pendulum.angle.f0=3,4", "--vary", "hall.seed=2", "--plot", str(png)],
         ("blockflow: --plot draws one or two varied values (or Monte Carlo); this sweep "
          "varies 3 (hall.seed: one value, a constant)")),
        ([*one, "--plot", str(png)],
         "this sweep varies 0 (pendulum.tip.f0: one value, a constant)"),
        ([str(cases), "--plot", str(png)], "this sweep varies 0"),
        ([GRAPH, "--vary", "pendulum.tip={f0: 1, D: 0.7},{f0: 2, D: 1}", "--plot", str(png)],
         ('blockflow: --plot: pendulum.tip takes {"f0": 1, "D": 0.7}, not a number: an axis '
          'of the plot is numbers (2, 2Hz, 5ms); vary a number in it (pendulum.tip.f0)')),
        ([*one, "--vary", "disturbance.mode=state,measured", "--plot", str(png)],
         'blockflow: --plot: disturbance.mode takes "state", not a number'),
        ([*one, "--vary", "disturbance.start=0.5s,2kg", "--plot", str(png)],
         'blockflow: --plot: disturbance.start takes "2kg", not a number'),
        ([GRAPH, "--vary", "pendulum.tip.f0=1Hz,500ms", "--plot", str(png)],
         ("blockflow: --plot: pendulum.tip.f0 takes 1Hz (a frequency) and 500ms (a time): an "
          "axis has one unit")),
    ]:
        assert main(["sweep", *given, "-o", str(out)]) == 1, given
        err = capsys.readouterr().err
        assert said in err, (given, err)
    assert not out.exists() and not png.exists()


def test_workers_with_a_scheduler_is_an_argument_error(tmp_path, capsys, no_runs):
    """--scheduler's cluster has its own workers: --workers with it is refused, not ignored."""
    with pytest.raises(SystemExit) as exit:
        main(["sweep", GRAPH, "--vary", "pendulum.tip.f0=0.9", "--workers", "1",
              "--scheduler", "tcp://127.0.0.1:1", "-o", str(tmp_path / "r.parquet")])
    assert exit.value.code == 1
    assert "argument --scheduler: not allowed with argument --workers" in \
        capsys.readouterr().err


# ---- whole sweeps ------------------------------------------------------------------------------
def rows(folder):
    table = results.read(str(folder))
    return sorted(table.to_pylist(), key=lambda r: r["run"])


@pytest.fixture(scope="module")
def cluster():
    """The scheduler of one LocalCluster worker, for the sweeps whose cluster is not what they
    test (a failing run's row, a refused rerun, a resume): with `--workers 1` each started its
    own (~2.5 s of a worker process's start and imports). The LocalCluster of `--workers` is
    `local`'s and the interrupted sweep's."""
    import logging

    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as local_cluster:
        yield local_cluster.scheduler_address


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "results.parquet"
    assert main(["sweep", GRAPH, *GRID, "--workers", "2", "-o", str(out)]) == 0
    return out


@pytest.mark.slow
def test_a_local_sweep_writes_one_row_per_run(local):
    got = rows(local)
    assert len(got) == 4
    assert {(r["pendulum.tip.f0"], json.loads(r["disturbance.angle"]) == [0.3, 0])
            for r in got} == {(f, big) for f in (0.91514, 0.5) for big in (False, True)}
    for r in got:
        falls = (r["pendulum.tip.f0"], r["disturbance.angle"]) == (FALLS[0], "[0.3, 0]")
        assert r["status"] == ("fallen" if falls else "ok"), r
        assert (r["scenario.rod"] == "fell") == falls
        assert r["duration_s"] == 1.0 and r["scenario.duration_s"] == pytest.approx(1.0)
        assert math.isfinite(r["scenario.rms_tip_error_m"]) and r["scenario.max_phi_rad"] > 0.1
        if falls:
            assert "the rod fell" in r["message"] and r["scenario.max_phi_fraction"] == 1.0
    # the schema: every metric of the scenario, floats and strings, in every part file
    schema = pq.read_schema(results.parts(str(local))[0])
    assert schema.field("scenario.rms_tip_error_square_m").type == "double"
    assert schema.field("scenario.recovery").type == "string"


@pytest.mark.slow
def test_a_failing_run_is_a_row_with_its_status(tmp_path, capsys, cluster):
    out, png = tmp_path / "r.parquet", tmp_path / "noise.png"
    assert main(["sweep", GRAPH, "--vary", "hall.noise=0.5,-1", "--duration", "0.2",
                 "--scheduler", cluster, "--metric", "scenario.rms_*", "-o", str(out),
                 "--plot", str(png)]) == 0
    said = capsys.readouterr().out
    assert said.endswith(f"plot of scenario.rms_tip_error_m: {png}\n"), said  # drawn after
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad, good = sorted(rows(out), key=lambda r: r["hall.noise"])
    assert bad["status"] == "invalid" and "balance.yaml:" in bad["message"], bad
    assert bad["message"].startswith("--vary hall.noise=-1:1:"), bad    # not --set
    said = next(line for line in said.splitlines() if "=-1:" in line)
    assert said.startswith("[") and "invalid (" in said                # the reason, too
    assert said.endswith(f": {bad['message'].splitlines()[0]}"), said
    assert "noise" in bad["message"] and bad["scenario.rms_tip_error_m"] is None
    assert good["status"] == "ok" and good["scenario.rms_tip_error_m"] > 0
    assert set(good) >= {"scenario.rms_tip_error_rest_m"} and "scenario.rod" not in good


@pytest.mark.slow
def test_a_rerun_after_the_graph_changed_is_refused(tmp_path, capsys, cluster):
    """The results remember the text of the graph's files: an edit since is refused, as
    another duration is (it skipped every run and kept the old graph's rows)."""
    shutil.copytree(ROOT / "graphs" / "control", tmp_path / "control")
    graph = tmp_path / "balance.yaml"
    graph.write_text(Path(GRAPH).read_text())
    out = tmp_path / "r.parquet"
    args = ["sweep", str(graph), "--vary", "pendulum.tip.f0=0.9", "--duration", "0.1",
            "--scheduler", cluster, "-o", str(out)]
    assert main(args) == 0
    graph.write_text(graph.read_text().replace("hall: {noise: 0.5", "hall: {noise: 5.0"))
    assert "hall: {noise: 5.0" in graph.read_text()
    capsys.readouterr()
    assert main(args) == 1
    assert "the graph or a file it names has changed; use another -o" in capsys.readouterr().err
    assert len(rows(out)) == 1


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.wall
def test_the_same_sweep_on_a_dask_scheduler_gives_the_same_results(local, tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=ENV, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard"], env=ENV, cwd=tmp_path,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        out = tmp_path / "remote.parquet"
        assert main(["sweep", GRAPH, *GRID, "--scheduler", address, "-o", str(out)]) == 0
    finally:
        for proc in reversed(procs):
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    here, there = rows(local), rows(out)
    assert len(there) == 4
    for a, b in zip(here, there):
        assert a["worker"] != b["worker"]
        for key in (set(a) - {"wall_s", "worker"}):
            same = a[key] == b[key] or (isinstance(a[key], float) and math.isnan(a[key])
                                        and math.isnan(b[key]))
            assert same, (key, a[key], b[key])


@pytest.mark.slow
@pytest.mark.wall
def test_an_interrupted_sweep_resumes_with_the_missing_runs_only(tmp_path, capsys, cluster):
    """Ctrl-C after the first run: the runs done are kept, a second sweep runs the rest.
    Ctrl-C as a terminal sends it, to the whole process group: the local cluster's workers
    do not get it (each died of it, printing a traceback). (3 s simulated a run, ~0.4 s
    here: with 1 s the five others could end before the SIGINT came, on a busy machine.)
    The interrupted sweep is `blockflow sweep` on its own LocalCluster; the same sweep again
    runs on the module's cluster (a run's key is its values, not where it ran)."""
    out = tmp_path / "r.parquet"
    args = ["sweep", GRAPH, "--vary", "pendulum.tip.f0=0.6:0.9:6", "--duration", "3",
            "-o", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "blockflow", *args, "--workers", "1"],
                            env=ENV, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        for line in proc.stdout:              # the first finished run: Ctrl-C
            if line.startswith("[1/6]"):
                os.killpg(proc.pid, signal.SIGINT)
                break
        rest = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130 and "interrupted: the finished runs are in" in rest, rest
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    first = rows(out)
    assert 1 <= len(first) < 6
    capsys.readouterr()
    args += ["--scheduler", cluster]
    assert main(args) == 0
    said = capsys.readouterr().out
    assert f"ran {6 - len(first)} runs" in said and f"skipped {len(first)} already" in said
    final = rows(out)
    assert len(final) == 6 and len({r["run"] for r in final}) == 6
    assert sorted(r["pendulum.tip.f0"] for r in final) == pytest.approx(np.linspace(0.6, 0.9, 6))
    kept = {r["run"]: r for r in final}
    for r in first:                            # the runs done before are kept, not redone
        assert kept[r["run"]]["wall_s"] == r["wall_s"]
    # once complete, the same command runs nothing
    assert main(args) == 0
    assert "ran 0 runs (none), skipped 6" in capsys.readouterr().out


def test_plots_of_a_map_and_of_monte_carlo(tmp_path):
    import pyarrow as pa

    from blockflow.sweep.plot import _thesis_marks, plot

    def table(sweep, status_of):
        rows = []
        for k, run in enumerate(sweep.plan.runs):
            row = {"run": run_key(run), "status": status_of(k),
                   "scenario.rms_tip_error_m": 0.01 * (k + 1), **run["overrides"]}
            rows.append({f.name: results.cell(row.get(f.name), f.type) for f in sweep.schema})
        return pa.Table.from_pylist(rows, schema=sweep.schema)

    plan = Plan(GRAPH, {"pendulum.tip.f0": parse_spec("log:0.3:1.5:3"),
                        "pendulum.angle.f0": [2.0, 3.0]})
    sweep = engine.prepare(plan, GRAPH, 1.0)
    png = tmp_path / "map.png"
    assert plot(table(sweep, lambda k: "fallen" if k == 0 else "ok"), sweep, str(png)) == \
        "scenario.rms_tip_error_m"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _thesis_marks(plan.names) == {
        "first guess (3.2.1, D 0.7)": {"pendulum.tip.f0": 0.159, "pendulum.angle.f0": 1.59},
        "best simulation (3.2.2)": {"pendulum.tip.f0": 0.91514, "pendulum.angle.f0": 3.1831}}
    plan = Plan(GRAPH, {"hall.noise": parse_spec("normal(0.5,0.1)")}, samples=20, seed=1)
    sweep = engine.prepare(plan, GRAPH, 1.0)
    assert plot(table(sweep, lambda k: "ok"), sweep, str(png), "scenario.max_phi_rad")
    with pytest.raises(ValueError, match="not a float metric"):
        plot(table(sweep, lambda k: "ok"), sweep, str(png), "scenario.recovery")


def test_a_run_that_ends_before_the_scenario_began_has_no_figures_not_ok():
    # graphs/sim.yaml's scenario counts from 3 s: a 0.05 s run has none of its figures
    from blockflow.run import simulate
    from blockflow.sim import scenario
    from blockflow.sweep.task import judge
    result = simulate(str(ROOT / "graphs" / "sim.yaml"), 0.05)
    assert judge(result, scenario.metrics(result.blocks)) == (
        "no figures", "scenario: the run ended at 0.05 s, before its first counted tick (a "
                      "longer duration)")
    result = simulate(GRAPH, 0.05)                  # balance.yaml's counts from the start
    assert judge(result, scenario.metrics(result.blocks))[0] == "ok"


# ---- plots: axes with units, constants, cases, marks (checked on the figure's objects) ------
def table_of(sweep, status_of=lambda k: "ok"):
    """The results of `sweep` as its runs would write them: run k has the metric 0.01 (k + 1)."""
    import pyarrow as pa

    rows = []
    for k, run in enumerate(sweep.plan.runs):
        row = {"run": run_key(run), "case": run["case"], "sample": run["sample"],
               "status": status_of(k), "scenario.rms_tip_error_m": 0.01 * (k + 1),
               **run["overrides"]}
        rows.append({f.name: results.cell(row.get(f.name), f.type) for f in sweep.schema})
    return pa.Table.from_pylist(rows, schema=sweep.schema)


def figure_of(plan, marks=None, status_of=lambda k: "ok"):
    from blockflow.sweep.plot import drawing, figure

    sweep = engine.prepare(plan, GRAPH, 0.05)
    picture = drawing(sweep, "p.png", None, marks)
    return picture, figure(picture, table_of(sweep, status_of), sweep)


def test_a_plot_axis_takes_the_values_with_units_the_runs_take():
    """`1Hz`, `0.002kHz`, `200ms` (units.py) are values the runs take: an axis draws them in
    Hz or s (a plain number among them is in that unit) and says the unit."""
    import matplotlib.pyplot as plt

    plan = Plan(GRAPH, {"pendulum.tip.f0": ["0.5Hz", "0.9Hz", 1.2],
                        "pendulum.angle.f0": ["0.002kHz", "3Hz"]})
    picture, fig = figure_of(plan)
    assert picture.kind == "map"
    axes = fig.axes[0]                      # and the colour bar
    assert axes.get_xlabel() == "pendulum.tip.f0 [Hz]"
    assert axes.get_ylabel() == "pendulum.angle.f0 [Hz]"
    assert list(axes.get_xticks()) == [0.5, 0.9, 1.2] and list(axes.get_yticks()) == [2.0, 3.0]
    grid = axes.collections[0].get_array().reshape(2, 3)   # rows: angle.f0, columns: tip.f0
    for k, run in enumerate(plan.runs):
        o = run["overrides"]
        i, j = ["0.002kHz", "3Hz"].index(o["pendulum.angle.f0"]), \
            ["0.5Hz", "0.9Hz", 1.2].index(o["pendulum.tip.f0"])
        assert grid[i, j] == pytest.approx(0.01 * (k + 1))
    plt.close(fig)
    picture, fig = figure_of(Plan(GRAPH, {"disturbance.start": ["200ms", "0.5s", 1]}))
    (axes,) = fig.axes
    assert picture.kind == "line" and axes.get_xlabel() == "disturbance.start [s]"
    assert list(axes.lines[0].get_xdata()) == pytest.approx([0.2, 0.5, 1.0])
    plt.close(fig)


@pytest.mark.slow
def test_a_sweep_of_values_with_units_runs_and_draws(tmp_path, capsys, cluster):
    """The whole command: the runs take `0.5Hz`, and so does --plot (it was refused)."""
    out, png = tmp_path / "r.parquet", tmp_path / "f0.png"
    assert main(["sweep", GRAPH, "--vary", "pendulum.tip.f0=0.5Hz,0.9Hz", "--duration", "0.05",
                 "--scheduler", cluster, "-o", str(out), "--plot", str(png)]) == 0, \
        capsys.readouterr().err
    assert capsys.readouterr().out.endswith(f"plot of scenario.rms_tip_error_m: {png}\n")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {r["status"] for r in rows(out)} == {"ok"}


@pytest.mark.slow
def test_a_sweep_files_mark_outside_the_map_is_said(tmp_path, capsys, cluster):
    """The warning names the mark, where the sweep file gives the marks (it was silent)."""
    png = tmp_path / "map.png"
    path = tmp_path / "s.yaml"
    path.write_text(f"sweep:\n  graph: {GRAPH}\n  duration: 0.05s\n  vary:\n"
                    f"    pendulum.tip.f0: [0.5, 0.9]\n    hall.noise: [0, 0.5]\n"
                    f"  plot:\n    marks:\n      far: {{pendulum.tip.f0: 5, hall.noise: 0.25}}\n")
    assert main(["sweep", str(path), "--scheduler", cluster, "--plot", str(png),
                 "-o", str(tmp_path / "s.parquet")]) == 0
    assert capsys.readouterr().err == (
        f"warning: {path}:8:5: plot: marks 'far' at pendulum.tip.f0 5 lies outside the map "
        f"(pendulum.tip.f0 0.3 to 1.1, the cells of the swept values): the axes extend to "
        f"show it\n")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_path_with_one_value_is_a_constant_not_an_axis():
    """Two varied paths, one with one value: a line of the other (it was a map of one
    column), the constant in the title; a text with one value is no axis either."""
    import matplotlib.pyplot as plt

    picture, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9, 1.2],
                                          "pendulum.angle.f0": [3.0]}))
    assert picture.kind == "line"
    (axes,) = fig.axes
    assert axes.get_xlabel() == "pendulum.tip.f0"
    assert list(axes.lines[0].get_xdata()) == [0.5, 0.9, 1.2]
    assert fig.get_suptitle() == "pendulum.angle.f0 = 3"
    plt.close(fig)
    picture, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9],
                                          "disturbance.mode": ["state"],
                                          "hall.noise": [0.0, 0.5]}))
    assert picture.kind == "map" and [a.name for a in picture.axes] == ["pendulum.tip.f0",
                                                                         "hall.noise"]
    assert fig.axes[0].collections[0].get_array().shape == (2, 2)
    assert fig.get_suptitle() == "disturbance.mode = state"
    plt.close(fig)


def test_each_case_is_a_line_or_a_map_of_its_own():
    """Cases crossed with varied values: a line per case with a legend, a map per case (one
    colour scale), a colour per case in a Monte Carlo plot (they were drawn on top of each
    other, as one)."""
    import matplotlib.pyplot as plt

    cases = {"quiet": {"hall.noise": 0}, "noisy": {"hall.noise": 1.0}}
    _, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9, 1.2]}, cases),
                       status_of=lambda k: "fallen" if k == 4 else "ok")
    (axes,) = fig.axes
    lines = [line for line in axes.lines if not line.get_label().startswith("_")]
    assert [line.get_label() for line in lines] == ["quiet", "noisy"]
    assert [list(line.get_ydata()) for line in lines] == [
        pytest.approx([0.01, 0.02, 0.03]), pytest.approx([0.04, 0.06])]   # run 4 fell
    assert lines[0].get_color() != lines[1].get_color()
    assert [t.get_text() for t in axes.get_legend().get_texts()] == ["quiet", "noisy"]
    plt.close(fig)

    _, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9],
                                    "pendulum.angle.f0": [2.0, 3.0]}, cases))
    maps = fig.axes[:2]                     # and the colour bar
    assert [a.get_title() for a in maps] == [
        "quiet: scenario.rms_tip_error_m (4 of 4 runs ok)",
        "noisy: scenario.rms_tip_error_m (4 of 4 runs ok)"]
    grids = [a.collections[0].get_array() for a in maps]
    assert sorted(grids[0].ravel()) == pytest.approx([0.01, 0.02, 0.03, 0.04])
    assert sorted(grids[1].ravel()) == pytest.approx([0.05, 0.06, 0.07, 0.08])
    assert [a.collections[0].get_clim() for a in maps] == [pytest.approx((0.01, 0.08))] * 2
    plt.close(fig)

    plan = Plan(GRAPH, {"disturbance.start": parse_spec("uniform(0.2,0.5)")}, cases, samples=4)
    _, fig = figure_of(plan)
    histogram, scatter = fig.axes
    assert [t.get_text() for t in histogram.get_legend().get_texts()] == ["quiet", "noisy"]
    points = [c for c in scatter.collections if c.get_label() in cases]
    assert [c.get_label() for c in points] == ["quiet", "noisy"]
    assert [len(c.get_offsets()) for c in points] == [4, 4]
    plt.close(fig)


def test_marks_outside_the_map_are_said_and_shown():
    """A mark outside the swept values: a warning naming it, and the axes extend to show it
    (it was silent); one that does not give both axes' values, or marks on a plot that is no
    map: a warning, not drawn."""
    import matplotlib.pyplot as plt

    plan = Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9], "hall.noise": [0.0, 0.5]})
    marks = {"far": {"pendulum.tip.f0": 5.0, "hall.noise": 0.25},
             "inside": {"pendulum.tip.f0": 0.7, "hall.noise": 0.25},
             "half": {"pendulum.tip.f0": 0.7}}
    picture, fig = figure_of(plan, marks)
    assert picture.warnings == (
        ("plot: marks 'far' at pendulum.tip.f0 5 lies outside the map (pendulum.tip.f0 0.3 "
         "to 1.1, the cells of the swept values): the axes extend to show it"),
        "plot: marks 'half' gives no hall.noise (an axis): not drawn")
    axes = fig.axes[0]
    drawn = {c.get_label(): c.get_offsets()[0].tolist() for c in axes.collections[1:]}
    assert drawn == {"far": [5.0, 0.25], "inside": [0.7, 0.25]}
    low, high = axes.get_xlim()
    assert low < 0.3 and 5.0 < high < 6.0                     # the map's edges and the mark
    assert axes.get_ylim() == (-0.25, 0.75)                   # the map's own edges
    plt.close(fig)
    picture, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9]}), marks)
    assert picture.warnings == (("plot: marks 'far', 'inside', 'half': marks are drawn on "
                                 "a heat map (two varied values), this plot is a line: not "
                                 "drawn"),)
    plt.close(fig)
    # a mark inside the map but beyond the swept values is on the map: nothing said; the
    # thesis's gains, not asked for, are drawn where they fall, and not said either
    near = {"near": {"pendulum.tip.f0": 0.35, "hall.noise": 0.25}}
    picture, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 0.9],
                                          "hall.noise": [0.0, 0.5]}), near)
    assert picture.warnings == ()
    plt.close(fig)
    picture, fig = figure_of(Plan(GRAPH, {"pendulum.tip.f0": [0.5, 1.0],
                                          "pendulum.angle.f0": [2.0, 4.0]}))
    assert picture.warnings == () and len(picture.marks) == 2     # 0.159 Hz: off the map
    plt.close(fig)


def _heartbeat_records_kept() -> list[bool]:
    """In a worker: which of a heartbeat failure and another error its log would write."""
    import logging
    log = logging.getLogger("distributed.worker")
    return [all(f(logging.LogRecord(log.name, logging.ERROR, __file__, 1, text, (), None))
                for f in log.filters)
            for text in ("Failed to communicate with scheduler during heartbeat.",
                         "Unexpected exception during heartbeat. Closing worker.", "boom")]


@pytest.mark.slow
def test_a_local_clusters_workers_say_nothing_of_a_heartbeat_that_found_the_scheduler_gone():
    """An interrupted sweep closes its scheduler as the workers are stopped; a heartbeat
    between printed distributed's ERROR and a 40-line traceback on the terminal (seen in 1 of
    4 runs of test_an_interrupted_sweep_resumes_with_the_missing_runs_only). Other errors
    are still said."""
    with engine.client(1) as dask:
        assert list(dask.run(_heartbeat_records_kept).values()) == [[False, True, True]]
