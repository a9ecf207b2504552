"""Figures drawn from a recording (blockflow/plot.py, `blockflow plot REC`, `run --plots`):
the figures of the graph text the recording keeps, a subsystem's signal under either of its
names, a signal NaN throughout said, the safety level names kept apart."""

from pathlib import Path

import numpy as np
import pandas as pd

from blockflow import plot
from blockflow.cli import main
from blockflow.record import read

PNG = b"\x89PNG\r\n\x1a\n"
INNER = ("blockflow: 1\noutputs: {out: n.y}\nblocks:\n"
         "  n: {type: constant, params: {value: [1.0, 2.0]}}\n")


def write_graph(folder: Path, record: str, signals: str) -> Path:
    """A graph of one subsystem (sub/inner.yaml: `sub.out` is `sub.n.y`, a 2-vector) and a
    sine, recording `record`, one figure `f` drawing `signals`."""
    (folder / "sub").mkdir(exist_ok=True)
    (folder / "sub" / "inner.yaml").write_text(INNER)
    graph = folder / "g.yaml"
    graph.write_text(f"blockflow: 1\ndomains: {{control: {{period: 1ms}}}}\nrecord: {record}\n"
                     f"plots:\n  f: {{title: as it ran, groups: [{{signals: {signals}}}]}}\n"
                     "blocks:\n  sub: {type: subsystem, file: sub/inner.yaml}\n"
                     "  s: {type: sine, params: {amplitude: 1.0, frequency: 5.0}}\n")
    return graph


def test_a_recordings_figure_is_the_one_of_the_graph_text_it_keeps(tmp_path, capsys,
                                                                  monkeypatch):
    """The figure came from the graph file as it is now: edited after the run it drew
    another figure (or failed: a signal not recorded), deleted it was no figure at all."""
    graph = write_graph(tmp_path, "[s.y, sub.out]", "[s.y]")
    monkeypatch.chdir(tmp_path)               # run with relative paths, plotted from elsewhere
    assert main(["run", "g.yaml", "--duration", "0.02", "-o", "rec.mcap"]) == 0
    monkeypatch.chdir(tmp_path / "sub")
    rec, png = tmp_path / "rec.mcap", tmp_path / "f.png"
    graph.write_text(graph.read_text().replace("title: as it ran", "title: edited")
                     .replace("signals: [s.y]", "signals: [nosuch.y]"))
    capsys.readouterr()
    assert main(["plot", str(rec), "--figure", "f", "-o", str(png)]) == 0, \
        capsys.readouterr().err
    assert png.read_bytes()[:8] == PNG and capsys.readouterr().err == ""
    loaded = plot.recorded_graph(read(str(rec)).meta)
    assert loaded.path == str(graph) and loaded.spec.plots["f"].title == "as it ran"
    assert loaded.spec.plots["f"].groups[0].signals == ["s.y"]
    graph.unlink()
    (tmp_path / "sub" / "inner.yaml").unlink()
    png.unlink()
    assert main(["plot", str(rec), "--figure", "f", "-o", str(png)]) == 0, \
        capsys.readouterr().err
    assert png.read_bytes()[:8] == PNG
    assert main(["plot", str(rec), "--figure", "g", "-o", str(png)]) == 1
    assert f"no figure 'g' in {graph} (as {rec} keeps it); figures: f" in capsys.readouterr().err


def test_a_figure_draws_a_subsystems_signal_recorded_under_its_other_name(tmp_path, capsys):
    """`record: [sub.out]` and a figure of `sub.n.y[1]` (the same signal, recorded once, as
    sub.out): "'sub.n.y' is not in the recording (it has: s.y, sub.out)", from `plot` and
    from `run --plots`; and the other way round (--record sub.n.y, a figure of sub.out)."""
    graph = write_graph(tmp_path, "[sub.out]", "['sub.n.y[1]', s.y]")
    rec, figures = tmp_path / "rec.mcap", tmp_path / "figures"
    assert main(["run", str(graph), "--duration", "0.02", "-o", str(rec),
                 "--plots", str(figures)]) == 0, capsys.readouterr().err
    assert (figures / "f.png").read_bytes()[:8] == PNG
    data = read(str(rec))
    assert "sub.out.1" in data.frames["control"] and "sub.n.y.1" not in data.frames["control"]
    assert main(["plot", str(rec), "--figure", "f", "-o", str(tmp_path / "f.png")]) == 0
    loaded = plot.recorded_graph(data.meta)
    aliases = plot.signal_aliases(loaded, loaded.spec.plots)
    fig = plot.figure(data, loaded.spec.plots["f"], "f", aliases)
    line = fig.get_axes()[0].get_lines()[0]
    assert line.get_label() == "sub.out.1" and set(line.get_ydata()) == {2.0}
    capsys.readouterr()                                  # --signals by the other name too
    assert main(["plot", str(rec), "--signals", "sub.n.y[1]", "-o", str(tmp_path / "s.png")]) \
        == 0, capsys.readouterr().err
    assert (tmp_path / "s.png").read_bytes()[:8] == PNG

    other = write_graph(tmp_path, "[s.y]", "[sub.out]")
    (figures / "f.png").unlink()
    assert main(["run", str(other), "--duration", "0.02", "-o", str(rec), "--record", "sub.n.y",
                 "--plots", str(figures)]) == 0, capsys.readouterr().err
    assert (figures / "f.png").read_bytes()[:8] == PNG
    assert "sub.n.y.0" in read(str(rec)).frames["control"]


NAN_BLOCK = """from blockflow.block import Block, Output
from blockflow.registry import register


@register('test_nan_out')
class NanOut(Block):
    \"\"\"NaN throughout (by design: finite=False).\"\"\"

    y = Output(finite=False)

    def step(self, t):
        self.y.value = float('nan')
"""


def test_a_signal_nan_throughout_is_said_and_the_figure_still_written(tmp_path, capsys):
    """It drew an empty axis without a word."""
    (tmp_path / "nan_out.py").write_text(NAN_BLOCK)
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [nan_out.py]\ndomains: {control: {period: 1ms}}\n"
        "record: [x.y, c.y]\nblocks:\n  x: {type: test_nan_out}\n"
        "  c: {type: constant, params: {value: 1.0}}\n")
    rec, png = tmp_path / "rec.mcap", tmp_path / "p.png"
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.01", "-o", str(rec)]) == 0
    capsys.readouterr()
    assert main(["plot", str(rec), "--signals", "x.y,c.y", "-o", str(png)]) == 0
    err = capsys.readouterr().err
    assert err == "warning: 'x.y' is NaN throughout: nothing drawn\n"
    assert png.read_bytes()[:8] == PNG


def test_the_safety_level_names_do_not_overlap(tmp_path):
    """Level changes 20-50 ms apart in 10 s: their names, rotated at each span's start, were
    drawn over each other. A name that does not fit is in the legend instead."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    t = np.linspace(0.0, 10.0, 1001)
    levels = [(0.0, "Off"), (0.02, "Homing"), (0.05, "Ready"), (0.07, "Driving"),
              (5.0, "Balancing"), (5.03, "Off"), (5.05, "Ready"), (9.0, "Driving")]
    data = plot.RunData({"control": pd.DataFrame({"t": t, "x": np.sin(t)})}, levels=levels)
    fig = plot.figure(data, plot.signals_spec([["x"], ["x"]]), "levels")
    fig.set_dpi(120)                                  # as plot.save writes it
    FigureCanvasAgg(fig).draw()
    ax = fig.get_axes()[0]
    boxes = sorted((text.get_window_extent() for text in ax.texts), key=lambda b: b.x0)
    assert len(boxes) >= 3
    for left, right in zip(boxes, boxes[1:]):
        assert left.x1 <= right.x0, (left, right)
    named = {text.get_text().strip() for text in ax.texts}
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert legend[0] == "x" and {name for _, name in levels} <= named | set(legend[1:])
    assert {"Off", "Balancing", "Driving"} <= named      # the first, and those with room
    assert not fig.get_axes()[1].texts
    plot.save(fig, str(tmp_path / "levels.png"))


def test_a_recording_keeps_every_file_of_its_graph_its_levels_and_nested_subsystems_too(
        tmp_path, capsys, monkeypatch):
    """The recording kept the text of the files holding blocks only (a subsystem file of
    subsystems alone was read from disk again, and a levels file had to be on disk): with
    every file of the graph deleted after the run, its figure still draws."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "inner.yaml").write_text(INNER)
    (tmp_path / "sub" / "outer.yaml").write_text(
        "blockflow: 1\noutputs: {out: deep.out}\nblocks:\n  deep: {type: subsystem, file: inner.yaml}\n")
    (tmp_path / "levels.yaml").write_text(
        "safety: 1\nstart: On\nfault: {event: Stop}\noutputs: {gate: {target: sink.u}}\nevents: {Stop: {}}\n"
        "levels:\n  On: {number: 1, outputs: {gate: leave}, events: {Stop: Off}}\n"
        "  Off: {number: 0, outputs: {gate: 0}}\n")
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nsafety: levels.yaml\n"
                     "record: [s.y]\nplots:\n  f: {title: nested, groups: [{signals: [sub.out]}]}\n"
                     "blocks:\n  sub: {type: subsystem, file: sub/outer.yaml}\n"
                     "  s: {type: sine, params: {amplitude: 1.0, frequency: 5.0}}\n"
                     "  sink: {type: gain, params: {k: 1.0}, inputs: {u: s.y}}\n")
    monkeypatch.chdir(tmp_path)
    assert main(["run", "g.yaml", "--duration", "0.02", "-o", "rec.mcap"]) == 0, \
        capsys.readouterr().err
    kept = read(str(tmp_path / "rec.mcap")).meta["files"]
    assert sorted(kept) == sorted(str(tmp_path / f) for f in (
        "g.yaml", "sub/outer.yaml", "sub/inner.yaml", "levels.yaml"))
    for name in kept:
        Path(name).unlink()
    png = tmp_path / "f.png"
    capsys.readouterr()
    assert main(["plot", "rec.mcap", "--figure", "f", "-o", str(png)]) == 0, \
        capsys.readouterr().err
    assert png.read_bytes()[:8] == PNG


def test_a_recording_of_an_older_blockflow_is_said_so(tmp_path, capsys, monkeypatch):
    """An older blockflow kept the graph's text by the paths the run named (relative ones
    are not read): "keeps no text of its graph" was said, which was not true."""
    from blockflow.load import LoadedGraph

    graph = write_graph(tmp_path, "[s.y]", "[s.y]")
    monkeypatch.chdir(tmp_path)
    with monkeypatch.context() as older:                 # its files named as the run named them
        older.setattr(LoadedGraph, "files", lambda self: ["g.yaml", "sub/inner.yaml"])
        assert main(["run", "g.yaml", "--duration", "0.02", "-o", "rec.mcap"]) == 0
    assert sorted(read(str(tmp_path / "rec.mcap")).meta["files"]) == ["g.yaml", "sub/inner.yaml"]
    capsys.readouterr()
    assert main(["plot", "rec.mcap", "--figure", "f", "-o", str(tmp_path / "f.png")]) == 0
    assert capsys.readouterr().err == (
        "warning: rec.mcap keeps its graph's text as an older blockflow did (by relative "
        f"paths, not read): the figures of {graph} as the file is now\n")
    graph.rename(tmp_path / "gone.yaml")                 # and when the file is gone too
    assert main(["plot", "rec.mcap", "--figure", "f", "-o", str(tmp_path / "f.png")]) == 1
    assert capsys.readouterr().err.startswith(
        "blockflow: --figure f: rec.mcap keeps its graph's text as an older blockflow did (by "
        "relative paths, not read) and names no graph file that is still there")


def test_plot_rec_signals_refuses_set_whatever_it_says(tmp_path, capsys):
    """--signals of a recording reads its kept graph for a signal's names; a --set was
    applied to that graph before it was refused, and its own error said instead."""
    graph = write_graph(tmp_path, "[s.y]", "[s.y]")
    rec = tmp_path / "rec.mcap"
    assert main(["run", str(graph), "--duration", "0.02", "-o", str(rec)]) == 0
    capsys.readouterr()
    for bad in ("garbage", "s.amplitude=["):
        assert main(["plot", str(rec), "--signals", "s.y", "--set", bad,
                     "-o", str(tmp_path / "s.png")]) == 1
        assert capsys.readouterr().err.startswith(
            f"blockflow: --set: {rec} is a recording and no graph file is read"), bad
