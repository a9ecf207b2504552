"""Figures of a run (blockflow/plot.py, `blockflow plot`, `blockflow run --plots`): the data
adapter's tables, and the figures' axes, labels and lines as matplotlib objects (no pixels)."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from blockflow import plot
from blockflow.cli import main
from blockflow.load import load
from blockflow.record import read
from blockflow.run import simulate
from blockflow.sim.world import World

ROOT = Path(__file__).resolve().parents[1]
SIM = str(ROOT / "graphs" / "sim.yaml")
EXAMPLE = str(ROOT / "graphs" / "example.yaml")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def sim_data(sim_everything):
    """sim.yaml's run (every output recorded under its flat name): what its figures draw."""
    graph = sim_everything.graph
    names = set(plot.recorded(graph, graph.loaded.spec.plots))
    only = {graph.signal(name).name for name in names}
    aliases = plot.signal_aliases(graph.loaded, graph.loaded.spec.plots)
    return plot.from_result(sim_everything, only=only), aliases


def test_the_adapter_makes_one_table_per_domain_with_component_columns(sim_everything):
    data = plot.from_result(sim_everything, only={"plant.pose", "rod.fallen", "laser.ranges"})
    assert set(data.frames) == {"control", "laser"}
    control = data.frames["control"]
    assert list(control.columns) == ["t", "plant.pose.x", "plant.pose.y", "plant.pose.phi",
                                     "rod.fallen"]          # the port's component names
    assert control["t"].iloc[0] == 0.0 and control["t"].iloc[1] == pytest.approx(1e-3)
    assert len(control) == 23001                              # 23 s at 1 ms, both ends
    assert data.units["plant.pose.x"] == "m" and data.units["plant.pose.phi"] == "rad"
    t, pose = sim_everything.signal("plant.pose")
    assert np.array_equal(control["plant.pose.y"].to_numpy(), pose[:, 1])
    laser = data.frames["laser"]
    assert laser["t"].iloc[1] == pytest.approx(0.17) and laser.shape[1] == 1 + 682
    assert data.units["laser.ranges.0"] == "m"


def test_the_adapter_takes_the_safety_levels(sim_data):
    data, _ = sim_data
    levels = [name for _, name in data.levels]
    assert levels[0].startswith("Off") and levels[-1].startswith("Drive_joystick_Pendulum")
    spans = plot.level_spans(data)
    assert spans[-1][1] == pytest.approx(23.0) and spans[-1][0] == pytest.approx(3.0)
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))   # back to back


def test_sim_tip_figure_overlays_setpoint_and_actual_with_units_and_levels(sim_data):
    data, flat = sim_data
    spec = load(SIM).spec.plots["tip"]
    fig = plot.figure(data, spec, "tip", flat)
    axes = fig.get_axes()
    assert len(axes) == 2
    assert [ax.get_title(loc="left") for ax in axes] == ["x", "y"]
    assert [ax.get_ylabel() for ax in axes] == ["[m]", "[m]"]
    assert axes[0].get_xlabel() == "" and axes[1].get_xlabel() == "t [s]"
    lines = axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["control.tip_setpoint.y.0 (setpoint)",
                                                    "control.pendulum.control.tip.x",
                                                    "scenario.tip.x"]
    assert lines[0].get_linestyle() == "--" and lines[2].get_linestyle() == "-"
    assert lines[2].get_xdata()[-1] == pytest.approx(23.0)
    names = [text.get_text().strip() for text in axes[0].texts]   # the spans' names, on top
    legend = [text.get_text() for text in axes[0].get_legend().get_texts()]
    assert set(names) | set(legend) >= {name for _, name in data.levels}   # or in the legend
    assert names[0] == data.levels[0][1]
    assert not axes[1].texts
    assert len(axes[1].patches) == len(data.levels)             # the spans, shaded
    # each legend beside its axes, on the right: over no line, and the figure holds it
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in axes:
        legend, box = ax.get_legend().get_window_extent(renderer), ax.get_window_extent(renderer)
        assert box.x1 <= legend.x0 and legend.x1 <= fig.bbox.x1
        assert box.y0 <= legend.y0 <= legend.y1 <= box.y1


def test_sim_path_figure_draws_the_paths_in_the_plane_with_the_world(sim_data):
    data, flat = sim_data
    spec = load(SIM).spec.plots["path"]
    fig = plot.figure(data, spec, "path", flat)
    ax, = fig.get_axes()
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_aspect() == 1.0
    world = World.from_file(spec.groups[0].world)
    walls = [line for line in ax.get_lines() if line.get_color() == "0.3" and
             len(line.get_xdata()) == 2]
    assert len(walls) == len(world.segments) == 4 + 4 * 4          # the room, four boxes
    assert [tuple(w.get_xydata().ravel()) for w in walls] == [tuple(s) for s in world.segments]
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert legend == ["world (sim_world.yaml)", "plant.pose", "control.tip_setpoint.y",
                      "scenario.tip"]
    base = next(line for line in ax.get_lines() if line.get_label() == "plant.pose")
    assert np.ptp(base.get_xdata()) > 0.7 and np.ptp(base.get_ydata()) > 0.7   # the square


def test_every_figure_of_sim_yaml_draws_one_subplot_per_group(sim_data, tmp_path):
    data, flat = sim_data
    plots = load(SIM).spec.plots
    assert set(plots) == {"tip", "velocity", "angles", "path", "duties"}
    for name, spec in plots.items():
        fig = plot.figure(data, spec, name, flat)
        assert len(fig.get_axes()) == len(spec.groups), name
        assert fig.get_suptitle() == spec.title
    written = plot.write_figures(plots, data, str(tmp_path), "png", flat)
    assert [Path(p).name for p in written] == [f"{name}.png" for name in plots]
    assert all(Path(p).read_bytes()[:8] == PNG for p in written)


@pytest.mark.slow
def test_run_with_plots_writes_the_figures_and_a_recording_draws_them(tmp_path, capsys):
    out, rec = tmp_path / "figures", tmp_path / "rec.npz"
    assert main(["run", SIM, "--duration", "3.5", "--plots", str(out), "-o", str(rec)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{name}.png" for name in ("tip", "velocity", "angles", "path", "duties"))
    assert (out / "tip.png").read_bytes()[:8] == PNG
    assert f"figures written: {out / 'tip.png'}" in capsys.readouterr().out
    svg = tmp_path / "tip.svg"                 # the file's record: list has the tip's signals
    assert main(["plot", str(rec), "--graph", SIM, "--figure", "tip", "-o", str(svg)]) == 0
    assert ET.fromstring(svg.read_text()).tag == "{http://www.w3.org/2000/svg}svg"
    data = plot.read(str(rec))
    fig = plot.figure(data, load(SIM).spec.plots["tip"], "tip")
    assert [line.get_label() for line in fig.get_axes()[1].get_lines()] == [
        "control.tip_ref.1 (setpoint)", "control.tip.1", "scenario.tip.1"]
    assert fig.get_axes()[1].get_lines()[0].get_xdata()[-1] == pytest.approx(3.5)


def test_run_with_plots_needs_figures(tmp_path, capsys):
    assert main(["run", EXAMPLE, "--duration", "0.01", "--plots", str(tmp_path)]) == 1
    assert "declares no figures" in capsys.readouterr().err


def test_plot_a_recording_and_a_graph(tmp_path, capsys):
    rec = tmp_path / "rec.npz"
    assert main(["run", EXAMPLE, "--duration", "2", "--record", "setpoint.y",
                 "-o", str(rec)]) == 0
    data = plot.read(str(rec))
    assert list(data.frames["domain 1"].columns) == ["t", "position.y", "setpoint.y"]
    svg = tmp_path / "step.svg"
    assert main(["plot", str(rec), "--signals", "setpoint.y,position.y", "--signals",
                 "position.y", "-o", str(svg)]) == 0
    root = ET.fromstring(svg.read_text())
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    fig = plot.figure(data, plot.signals_spec([["setpoint.y", "position.y"], ["position.y"]]))
    assert len(fig.get_axes()) == 2
    assert [line.get_label() for line in fig.get_axes()[0].get_lines()] == ["setpoint.y",
                                                                            "position.y"]
    capsys.readouterr()
    assert main(["plot", str(rec), "--signals", "velocity.y", "-o", str(svg)]) == 1
    assert "'velocity.y' is not in the recording (it has: position.y, setpoint.y)" in \
        capsys.readouterr().err
    empty, bare = tmp_path / "empty.mcap", tmp_path / "bare.yaml"   # no signal: "(it has: )"
    bare.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                    "  position: {type: constant, params: {value: 1.0}}\n")
    assert main(["run", str(bare), "--duration", "0.01", "-o", str(empty)]) == 0
    capsys.readouterr()
    assert main(["plot", str(empty), "--signals", "position.y"]) == 1
    assert "'position.y' is not in the recording (it has: no signal)" in capsys.readouterr().err
    pdf = tmp_path / "run.pdf"                 # a graph file: run first, then drawn
    assert main(["plot", EXAMPLE, "--duration", "1", "--signals", "velocity.y",
                 "-o", str(pdf)]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_plot_names_the_figures_it_knows(capsys):
    assert main(["plot", SIM, "--figure", "tipp"]) == 1
    err = capsys.readouterr().err
    assert "no figure 'tipp' (did you mean 'tip'?)" in err and "figures: tip, velocity" in err
    assert main(["plot", EXAMPLE]) == 1
    assert "say what to plot" in capsys.readouterr().err


def test_a_recordings_figure_comes_from_the_graph_it_names(tmp_path, capsys, monkeypatch):
    # no --graph: the figures of the graph file the recording names, while it is there
    # (run with a relative path, plotted from another folder)
    graph = tmp_path / "g.yaml"
    graph.write_text(Path(EXAMPLE).read_text() + "plots:\n  step:\n    groups:\n"
                     "      - {setpoints: [setpoint.y], signals: [position.y]}\n")
    rec = tmp_path / "rec.mcap"
    monkeypatch.chdir(tmp_path)
    assert main(["run", "g.yaml", "--duration", "1", "--record", "setpoint.y",
                 "-o", "rec.mcap"]) == 0
    monkeypatch.chdir(ROOT)
    capsys.readouterr()
    png = tmp_path / "step.png"
    assert main(["plot", str(rec), "--figure", "step", "-o", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert plot.read(str(rec)).meta["graph"] == str(graph)      # absolute: from anywhere
    graph.unlink()                     # the figure of the text the recording keeps
    png.unlink()
    assert main(["plot", str(rec), "--figure", "step", "-o", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    npz = tmp_path / "rec.npz"          # (no graph in it)
    assert main(["run", EXAMPLE, "--duration", "0.01", "-o", str(npz)]) == 0
    capsys.readouterr()
    assert main(["plot", str(npz), "--figure", "step", "-o", str(png)]) == 1
    assert capsys.readouterr().err == (
        f"blockflow: --figure step: {npz} keeps no text of its graph and names no graph file "
        f"that is still there, whose plots: section has the figures; give --graph FILE\n")


def test_the_plot_format_is_the_extension(tmp_path):
    result = simulate(EXAMPLE, duration=0.1)
    fig = plot.figure(plot.from_result(result), plot.signals_spec([["position.y"]]))
    with pytest.raises(ValueError, match="the extension picks the format"):
        plot.save(fig, str(tmp_path / "x.jpg"))


def test_what_the_figure_cannot_be_is_said_before_the_run(tmp_path, capsys):
    # the output's format, the --plots folder, the names of --signals: exit 1 before the
    # simulation (they were found after it, or named the wrong reference)
    cases = [
        (["plot", EXAMPLE, "--signals", "position.y", "-o", str(tmp_path / "p.jpg")],
         f"{tmp_path / 'p.jpg'}: the extension picks the format: one of .png, .svg, .pdf"),
        (["plot", EXAMPLE, "--signals", "nosuch.y"], "--signals nosuch.y: 'nosuch.y': no block"),
        (["plot", EXAMPLE, "--signals", "position.z"],
         "--signals position.z: block 'position' has no output 'z'"),
        (["plot", EXAMPLE, "--signals", "position"],
         "--signals position: 'position' is not a 'block.port' reference"),
        (["run", SIM, "--duration", "0.1", "--plots", str(tmp_path / "a_file")],
         f"--plots {tmp_path / 'a_file'}: exists and is not a folder"),
    ]
    (tmp_path / "a_file").write_text("kept")
    for argv, said in cases:
        assert main(argv) == 1, argv
        out, err = capsys.readouterr()
        assert said in err and "running" not in out, (argv, err)
    assert (tmp_path / "a_file").read_text() == "kept"


def test_a_run_that_raises_still_draws_what_it_ran(tmp_path, capsys):
    # the figure of the ticks before the error, exit 2 (it wrote none)
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                     "  c: {type: step, params: {time: 1s, before: 1.0, after: 0.0}}\n"
                     "  e: {type: expression, params: {formula: '1 / u'}, inputs: {u: c.y}}\n")
    out = tmp_path / "e.png"
    assert main(["plot", str(graph), "--signals", "c.y,e.y", "--duration", "2",
                 "-o", str(out)]) == 2
    said, err = capsys.readouterr()
    assert "block 'e' raised ZeroDivisionError" in err and "(at 1 s)" in err   # its tick
    assert "(of the run up to its error)" in said
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


TWO_DOMAINS = """blockflow: 1
domains:
  fast: {period: 1ms, default: true}
  slow: {period: 10ms}
run: {duration: 30ms}
blocks:
  a: {type: step, params: {time: 10ms, before: 0.0, after: 1.0}}
  b: {type: step, params: {time: 10ms, before: 0.0, after: 1.0}, domain: slow}
  c: {type: step, params: {time: 10ms, before: 0.0, after: 2.0}}
plots:
"""


def test_a_path_of_two_time_domains_is_refused_before_the_run(tmp_path, capsys):
    # x and y of a path are drawn at the same ticks: validate (and run) refuse the pair at
    # its FILE:LINE:COL; a path of one domain is fine
    graph = tmp_path / "g.yaml"
    graph.write_text(TWO_DOMAINS + "  first: {groups: [{signals: [a.y]}]}\n"
                     "  path:\n    groups:\n      - {paths: [[a.y, c.y], [a.y, b.y]]}\n"
                     "  last: {groups: [{signals: [b.y]}]}\n")
    assert main(["validate", str(graph)]) == 1
    err = capsys.readouterr().err
    assert f"{graph}:14:30: plot 'path': path (a.y, b.y): x and y are recorded in different " \
           f"time domains (fast, slow)" in err
    assert "(a.y, c.y)" not in err
    assert main(["run", str(graph), "--plots", str(tmp_path / "figs")]) == 1
    out, err = capsys.readouterr()
    assert "x and y are recorded in different time domains" in err and "running" not in out
    assert not list((tmp_path / "figs").glob("*"))


def test_a_figure_that_fails_does_not_stop_the_others(tmp_path):
    # (a recording whose x and y came in two tables) the figures before and after it are
    # drawn; the error says which failed, why, and what was written
    import pandas as pd
    plots = load_text(tmp_path, TWO_DOMAINS + "  first: {groups: [{signals: [a.y]}]}\n"
                      "  path: {groups: [{paths: [[a.y, b.y]]}]}\n"
                      "  gone: {groups: [{signals: [nosuch.y]}]}\n"
                      "  last: {groups: [{signals: [b.y]}]}\n").spec.plots
    data = plot.RunData({"fast": pd.DataFrame({"t": [0.0, 0.001], "a.y": [0.0, 1.0]}),
                         "slow": pd.DataFrame({"t": [0.0, 0.01], "b.y": [0.0, 1.0]})})
    with pytest.raises(plot.FiguresFailed) as raised:
        plot.write_figures(plots, data, str(tmp_path / "figs"))
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["first.png", "last.png"]
    assert [name for name, _ in raised.value.failed] == ["path", "gone"]
    said = str(raised.value)
    assert "figure 'path' failed: path (a.y, b.y): x and y are recorded in different time " \
           "domains (fast, slow)" in said
    assert "figure 'gone' failed: 'nosuch.y' is not in the recording" in said
    assert said.endswith(f"(figures written: {tmp_path / 'figs' / 'first.png'}, "
                         f"{tmp_path / 'figs' / 'last.png'})")
    assert isinstance(raised.value, ValueError)          # the command line: exit non-zero


def load_text(tmp_path, text: str):
    graph = tmp_path / "g.yaml"
    graph.write_text(text)
    return load(str(graph))


@pytest.mark.parametrize("name", ["../escaped", "sub/fig", "a\\\\b", "..", ".", "", "a b",
                                  "/abs"])
def test_a_figure_name_is_a_plain_file_name(tmp_path, capsys, name):
    # the name is the file's (DIR/NAME.png): refused at its FILE:LINE:COL before a run, which
    # would write outside the --plots folder or fail after the run
    sub = tmp_path / "sub"
    sub.mkdir()
    graph = sub / "g.yaml"
    graph.write_text(TWO_DOMAINS + '  ok-1.v2_x: {groups: [{signals: [a.y]}]}\n'
                     f'  "{name}": {{groups: [{{signals: [a.y]}}]}}\n')
    assert main(["validate", str(graph)]) == 1
    err = capsys.readouterr().err
    shown = name.replace("\\\\", "\\")
    assert f"{graph}:12:3: plot {shown!r}: a figure's name is its file's name" in err, err
    assert "ok-1.v2_x" not in err
    assert main(["run", str(graph), "--plots", str(sub / "figs")]) == 1
    assert "running" not in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["g.yaml", "sub"]
    # drawn without the check (a recording's graph): refused too, the others drawn
    plots = load(str(graph)).spec.plots
    data = plot.RunData({"fast": __import__("pandas").DataFrame({"t": [0.0], "a.y": [1.0]})})
    with pytest.raises(plot.FiguresFailed, match="a figure's name is its file's name"):
        plot.write_figures(plots, data, str(sub / "figs"))
    assert [p.name for p in (sub / "figs").iterdir()] == ["ok-1.v2_x.png"]
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["figs", "g.yaml", "ok-1.v2_x.png",
                                                           "sub"]


def test_the_adapter_keys_the_tables_by_domain_and_decimation():
    # @10 and @11 of one domain: as many rows (0.099 s), other ticks, two tables (named as
    # the recording names its frames), each signal at its own times
    from blockflow.graph import build_file
    from blockflow.run import Executor
    executor = Executor(build_file(EXAMPLE, {}))
    executor.record("setpoint.y", 10)
    executor.record("velocity.y", 11)
    executor.record("position.y")
    result = executor.run(0.099, "sim")
    data = plot.from_result(result)
    assert {name: list(f.columns) for name, f in data.frames.items()} == {
        "control-every10": ["t", "setpoint.y"], "control-every11": ["t", "velocity.y"],
        "control": ["t", "position.y"]}
    assert len(data.frames["control-every10"]) == len(data.frames["control-every11"]) == 10
    assert data.frames["control-every11"]["t"].to_numpy() == pytest.approx(
        np.arange(10) * 0.011)
    assert data.frames["control-every10"]["t"].to_numpy() == pytest.approx(
        np.arange(10) * 0.010)
    assert len(data.frames["control"]) == 100


def test_a_component_out_of_range_is_said_so():
    # the signal is in the recording: its components are said, not "not in the recording"
    import pandas as pd
    data = plot.RunData({"control": pd.DataFrame({"t": [0.0], "tr.v3.x": [1.0], "tr.v3.y": [2.0],
                                                  "tr.v3.phi": [3.0], "tr.s": [4.0]})})
    assert plot.columns(data, "tr.v3[2]") == [("control", "tr.v3.phi")]
    with pytest.raises(KeyError) as raised:
        plot.columns(data, "tr.v3[5]")
    assert raised.value.args[0] == ("'tr.v3[5]': 'tr.v3' is in the recording, but has no "
                                    "component 5: it has 3 components, [0] … [2]")
    with pytest.raises(KeyError) as raised:
        plot.columns(data, "tr.s[0]")
    assert raised.value.args[0] == ("'tr.s[0]': 'tr.s' is in the recording, but has no "
                                    "component 0: it is a scalar (write tr.s)")
    with pytest.raises(KeyError, match="'tr.q' is not in the recording"):
        plot.columns(data, "tr.q")


def test_a_path_is_recorded_at_one_rate_with_or_without_a_file(tmp_path, capsys):
    # x recorded every 10 ticks by the graph, y added by --plots at every tick: the figure
    # failed after the run ("different time domains", of one domain). Its y is recorded at
    # x's rate now; without a file both are recorded at every tick, as before
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\n"
        "record: [{signal: x.y, every: 10}]\n"
        "plots: {path: {groups: [{paths: [[x.y, y.y]]}]}}\n"
        "blocks:\n  x: {type: constant, params: {value: 1.0}}\n"
        "  y: {type: constant, params: {value: 2.0}}\n")
    graph = str(tmp_path / "g.yaml")
    assert main(["validate", graph]) == 0
    out = tmp_path / "rec.mcap"
    assert main(["run", graph, "--duration", "0.05", "-o", str(out),
                 "--plots", str(tmp_path / "with")]) == 0
    assert list(read(str(out)).frames["control-every10"].columns) == ["t", "x.y", "y.y"]
    assert main(["run", graph, "--duration", "0.05", "--plots", str(tmp_path / "without")]) == 0
    assert all((tmp_path / folder / "path.png").exists() for folder in ("with", "without"))


def test_paths_along_a_chain_get_one_rate_and_two_asked_rates_are_refused(tmp_path, capsys):
    # b.y took a.y's rate from the second path, c.y stayed at every tick (one pass over the
    # paths, in order): the figure failed after the run; x and y both asked at two rates
    # passed too, and failed after the run
    blocks = "".join(f"  {n}: {{type: constant, params: {{value: 1.0}}}}\n" for n in "abc")
    (tmp_path / "chain.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\nrecord: [{signal: a.y, every: 10}]\n"
        "plots: {p: {groups: [{paths: [[b.y, c.y], [a.y, b.y]]}]}}\nblocks:\n" + blocks)
    out = tmp_path / "chain.mcap"
    assert main(["run", str(tmp_path / "chain.yaml"), "--duration", "0.05", "-o", str(out),
                 "--plots", str(tmp_path / "figs")]) == 0
    assert list(read(str(out)).frames) == ["control-every10"]
    (tmp_path / "two.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\n"
        "record: [{signal: a.y, every: 10}, {signal: b.y, every: 5}]\n"
        "plots: {p: {groups: [{paths: [[a.y, b.y]]}]}}\nblocks:\n" + blocks)
    capsys.readouterr()
    assert main(["run", str(tmp_path / "two.yaml"), "--duration", "0.05", "-o",
                 str(tmp_path / "two.mcap"), "--plots", str(tmp_path / "figs2")]) == 1
    assert ("path (a.y, b.y) is recorded at two rates (every 10, every 5 ticks)"
            in capsys.readouterr().err) and not (tmp_path / "two.mcap").exists()


def test_run_help_is_said_once(capsys):
    # (the look for --summary json parsed the arguments once more, and said --help twice)
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert capsys.readouterr().out.count("usage: blockflow run") == 1


def test_a_recording_holds_what_the_graphs_figures_draw(tmp_path, capsys):
    """`run -o` records the `plots:` figures' signals beside the `record:` list, so that
    `blockflow plot REC --figure NAME` draws them later (it said "'setpoint.y' is not in the
    recording": only `--plots DIR` recorded them)."""
    graph = tmp_path / "g.yaml"
    graph.write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\nrecord: [position.y]\n"
        "plots:\n  step:\n    groups:\n"
        "      - {title: position, setpoints: [setpoint.y], signals: [position.y]}\n"
        "blocks:\n  setpoint: {type: step, params: {time: 0.1s, before: 0.0, after: 1.0}}\n"
        "  position: {type: gain, params: {k: 2.0}, inputs: {u: setpoint.y}}\n")
    rec, svg = tmp_path / "rec.mcap", tmp_path / "step.svg"
    assert main(["run", str(graph), "--duration", "0.2", "-o", str(rec)]) == 0
    frame = read(str(rec)).frames["control"]
    assert list(frame.columns) == ["t", "position.y", "setpoint.y"]
    assert frame["setpoint.y"].iloc[-1] == 1.0 and frame["position.y"].iloc[-1] == 2.0
    capsys.readouterr()
    assert main(["plot", str(rec), "--figure", "step", "-o", str(svg)]) == 0, \
        capsys.readouterr().err
    assert ET.fromstring(svg.read_text()).tag == "{http://www.w3.org/2000/svg}svg"


def test_plot_of_a_graph_that_fails_at_its_first_tick_says_there_is_nothing_to_plot(
        tmp_path, capsys):
    """1 / u raises in the first tick: the run's error and "nothing to plot", exit 2 (it was
    numpy's "cannot reshape array of size 0" after the error), and no file."""
    graph, png = tmp_path / "z.yaml", tmp_path / "z.png"
    graph.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                     "  r: {type: ramp, params: {slope: -1.0}}\n"
                     "  d: {type: expression, params: {formula: 1 / u}, inputs: {u: r.y}}\n")
    assert main(["plot", str(graph), "--signals", "r.y", "-o", str(png)]) == 2
    err = capsys.readouterr().err
    assert "error: block 'd' raised ZeroDivisionError: float division by zero (at 0 s)" in err
    assert "blockflow: nothing to plot: the run ended by its error before a value was " \
           "recorded" in err
    assert not png.exists()


def test_plot_of_a_recording_refuses_what_only_a_graph_run_takes(tmp_path, capsys):
    """--duration and --set (without a graph file read) were taken and did nothing."""
    rec = tmp_path / "rec.npz"
    assert main(["run", EXAMPLE, "--duration", "0.2", "-o", str(rec)]) == 0
    capsys.readouterr()
    assert main(["plot", str(rec), "--signals", "position.y", "--duration", "0.1"]) == 1
    assert f"--duration runs a graph file; {rec} is a recording" in capsys.readouterr().err
    assert main(["plot", str(rec), "--signals", "position.y", "--set", "nosuch=9"]) == 1
    assert "--set: " in capsys.readouterr().err
