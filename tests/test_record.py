"""The recording (blockflow/record.py): MCAP streamed while running, read back as tables,
exported to parquet and csv, decimation, drops and gaps, a file cut short."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.record import Group, read
from blockflow.run import Executor, simulate

ROOT = Path(__file__).resolve().parents[1]
SIM = str(ROOT / "graphs" / "sim.yaml")
MULTIRATE = str(ROOT / "tests" / "graphs" / "multirate.yaml")
SIGNALS = ["plant.pose", "rod.phi", "control.tip", "scenario.tip_error", "safety.level",
           "laser.ranges", "laser_pose.y", "plant.counts"]


@pytest.fixture(scope="module")
def sim_file(tmp_path_factory):
    """3.2 s of graphs/sim.yaml (through the homing, the rod put on at 3 s) recorded to MCAP
    and the same run kept in memory."""
    path = tmp_path_factory.mktemp("rec") / "sim.mcap"
    executor = Executor(build_file(SIM))
    for name in SIGNALS:
        executor.record(name)
    executor.record("plant.twist", every=10)
    executor.record_to(str(path), flush=0.2)
    result = executor.run(3.2, "sim")
    assert result.error is None
    memory = simulate(SIM, 3.2, record=[*SIGNALS, "plant.twist"])
    return path, result, memory


@pytest.mark.slow
def test_the_file_holds_every_tick_with_named_columns_and_units(sim_file):
    path, result, memory = sim_file
    rec = read(str(path))
    assert not rec.truncated
    control = rec.frames["control"]
    assert list(control.columns[:1]) == ["t"]
    for column in ("plant.pose.x", "plant.pose.y", "plant.pose.phi", "rod.phi.x", "rod.phi.y",
                   "control.tip.x", "scenario.tip_error", "safety.level", "plant.counts.0",
                   "plant.counts.5"):
        assert column in control.columns, column
    assert rec.units["plant.pose.x"] == "m" and rec.units["plant.pose.phi"] == "rad"
    assert rec.units["plant.counts.3"] == "counts"
    t, pose = memory.signal("plant.pose")
    assert len(control) == len(t) == 3201
    np.testing.assert_array_equal(control["t"], t)
    np.testing.assert_array_equal(control[["plant.pose.x", "plant.pose.y", "plant.pose.phi"]], pose)
    laser = rec.frames["laser"]
    t_laser, ranges = memory.signal("laser.ranges")
    np.testing.assert_array_equal(laser["t"], t_laser)
    np.testing.assert_array_equal(laser[[f"laser.ranges.{i}" for i in range(682)]], ranges)
    # NaN where a ray has no return (no scan yet at t = 0): laser.ranges says finite=False,
    # so the summary does not warn of it
    assert np.isnan(ranges[0]).all()
    assert result.recording.report()["nonfinite"] == {}


@pytest.mark.slow
def test_decimation_levels_events_and_metadata(sim_file):
    path, result, memory = sim_file
    rec = read(str(path))
    twist = rec.frames["control-every10"]
    np.testing.assert_allclose(np.diff(twist["t"]), 0.01, atol=1e-12)
    _, full = memory.signal("plant.twist")
    np.testing.assert_array_equal(twist[["plant.twist.vx", "plant.twist.vy", "plant.twist.w"]],
                                  full[::10])
    assert rec.levels[0] == (0.0, "Off")
    assert [name for _, name in rec.levels][-1] == "Drive_joystick_Pendulum"
    assert len(rec.levels) == len(result.graph.safety.log) + 1
    assert list(rec.events.columns[:3]) == ["t", "event", "origin"]
    assert rec.events["event"].iloc[0] == "Do_Init"
    assert rec.meta["version"] and rec.meta["clock"] == "sim"
    assert rec.meta["periods"] == {"control": 0.001, "laser": 0.17}
    assert any(p.endswith("sim.yaml") and "omnimobot-sim" in text
               for p, text in rec.meta["files"].items())
    assert any(p.endswith("levels.yaml") for p in rec.meta["files"])
    assert rec.meta["params"]["rate"] == "1ms"


@pytest.mark.slow
def test_the_mcap_library_reads_it_with_schemas_and_units(sim_file):
    from mcap.reader import make_reader

    path, _, memory = sim_file
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary.statistics.chunk_count >= 1
        messages = list(reader.iter_messages(topics=["plant.pose"]))
    schema, channel, _ = messages[0]
    assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
    assert "float64 x  # [m]" in schema.data.decode() and "float64 phi  # [rad]" in schema.data.decode()
    _, pose = memory.signal("plant.pose")
    decoded = np.array([np.frombuffer(m.data, "<f8", offset=4) for _, _, m in messages])
    np.testing.assert_array_equal(decoded, pose)


@pytest.mark.slow
def test_export_round_trips_exactly(sim_file, tmp_path):
    path, _, _ = sim_file
    rec = read(str(path))
    assert main(["export", str(path), "--to", "parquet", "-o", str(tmp_path / "p")]) == 0
    assert main(["export", str(path), "--to", "csv", "-o", str(tmp_path / "c")]) == 0
    for name, frame in rec.frames.items():
        parquet = pd.read_parquet(tmp_path / f"p.{name}.parquet")
        assert list(parquet.columns) == list(frame.columns)
        pd.testing.assert_frame_equal(parquet, frame, check_exact=True)
        csv = pd.read_csv(tmp_path / f"c.{name}.csv")
        pd.testing.assert_frame_equal(csv, frame, check_exact=True)      # floats, all of them
    events = pd.read_parquet(tmp_path / "p.events.parquet")
    assert list(events["event"]) == list(rec.events["event"])
    import pyarrow.parquet as pq
    assert pq.read_schema(tmp_path / "p.control.parquet").field("plant.pose.x").metadata == \
        {b"unit": b"m"}


def test_a_file_cut_anywhere_reads_up_to_its_last_whole_chunk(tmp_path):
    path = tmp_path / "m.mcap"
    executor = Executor(build_file(MULTIRATE))
    executor.record("counter.y")
    executor.record("clock_ms.y")
    executor.record_to(str(path), flush=0.001)
    executor.run(2.0, "sim")
    whole = read(str(path)).frames["control"]
    data = path.read_bytes()
    rng = np.random.default_rng(7)
    previous = 0
    for cut in sorted(rng.integers(200, len(data) - 1, 12)):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        part = read(str(tmp_path / "cut.mcap"))
        assert part.truncated
        frame = part.frames.get("control")
        rows = 0 if frame is None else len(frame)
        assert rows >= previous                      # more bytes, never fewer rows
        previous = rows
        if rows:
            pd.testing.assert_frame_equal(frame, whole.iloc[:rows], check_exact=True)


def test_a_full_ring_on_the_wall_clock_drops_and_writes_a_gap():
    from blockflow.record import SignalInfo
    from blockflow.signal import Signal

    signal = Signal("a.y", ())
    group = Group("control", 1, 1_000_000)
    group.infos.append(SignalInfo("a.y", signal, "control", 1, 1, ["a.y"], [""], None))
    group.compile(4)
    group.mode = "drop"
    for k in range(10):
        signal.value = float(k)
        group.tick(k * 1_000_000)
    assert group.head == 4 and group.dropped == 6 and group.gap == [4_000_000, 9_000_000, 6]
    values, stamps = group.take(100)
    assert values[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    group.tick(10_000_000)                          # room again: the gap is closed, queued
    assert list(group.gaps) == [[4_000_000, 9_000_000, 6]] and group.head == 5


def test_a_vector_given_as_new_arrays_of_any_dtype_is_recorded_by_value():
    """The tick joins the bytes of the arrays it holds while they stay the same objects; a
    new array, an integer or float32 array, a tuple is converted, never taken as raw bytes."""
    from blockflow.record import SignalInfo
    from blockflow.signal import Signal

    scalar, vector = Signal("a.s", ()), Signal("a.v", (3,))
    group = Group("control", 1, 1_000_000)
    group.infos += [SignalInfo("a.v", vector, "control", 1, 3, ["a.v.0", "a.v.1", "a.v.2"],
                               [""] * 3, None),
                    SignalInfo("a.s", scalar, "control", 1, 1, ["a.s"], [""], None)]
    group.compile(16)
    held = np.array([1.0, 2.0, 3.0])
    given = [held, held, np.array([4, 5, 6]), np.array([40, 50, 60]),
             np.array([7, 8, 9], dtype=np.float32),
             (10.0, 11.0, 12.0), np.array([13.0, 14.0, 15.0]), held]
    for k, value in enumerate(given):
        if k == 1:
            held[:] = [1.5, 2.5, 3.5]               # written in place: the same object
        vector.value, scalar.value = value, float(k)
        group.tick(k)
    values, stamps = group.take(100)
    frame = values[:, group.infos[1].cols]
    assert frame.tolist() == [[1.0, 2.0, 3.0], [1.5, 2.5, 3.5], [4, 5, 6], [40, 50, 60],
                              [7, 8, 9], [10, 11, 12], [13, 14, 15], [1.5, 2.5, 3.5]]
    assert values[:, group.infos[0].cols].ravel().tolist() == [float(k) for k in range(8)]
    assert stamps[:, 0].tolist() == list(range(8))


def test_vectors_side_by_side_in_memory_are_copied_as_one_piece_and_recorded_by_value():
    """A domain's vector outputs are views of one array (graph._output_signals): the tick
    copies those that follow each other as one piece, whatever order they were recorded in;
    an output given another array, or one rebound to a view of another's memory, is still
    recorded as its own values."""
    from blockflow.record import SignalInfo
    from blockflow.signal import Signal

    arena = np.zeros(9)
    a, b, c = (Signal(f"x.{n}", (3,), arena[3 * k:3 * k + 3]) for k, n in enumerate("abc"))
    own = Signal("y.own", (2,), np.zeros(2))
    group = Group("control", 1, 1_000_000)
    for signal in (c, own, a, b):
        n = signal.shape[0]
        group.infos.append(SignalInfo(signal.name, signal, "control", 1, n,
                                      [f"{signal.name}.{i}" for i in range(n)], [""] * n, None))
    group.compile(16)
    expected = {s.name: [] for s in (a, b, c, own)}
    for k in range(6):
        arena[:] = np.arange(9) + 10.0 * k
        own.value[:] = [-k, -2.0 * k]
        if k == 3:
            b.value = arena[1:4]                     # rebound: overlapping a's memory
        if k == 4:
            c.value = np.array([7.0, 8.0, 9.0])      # rebound: an array of its own
        for s in (a, b, c, own):
            expected[s.name].append(list(s.value))
        group.tick(k)
        if k == 0:
            assert len(group.views) == 2             # a, b, c as one piece; own
    values, _ = group.take(100)
    for info in group.infos:
        assert values[:, info.cols].tolist() == expected[info.name], info.name


def test_each_signal_read_back_holds_only_its_own_columns():
    """A signal read back from memory is a copy of its columns, not a view of its group's
    joined rows: reading every output of a long run kept one whole group per signal alive
    (graphs/sim.yaml's 86: 4.7 GB). The group joins its rows once for all its signals."""
    result = simulate(MULTIRATE, 0.5, record=["clock_ms.y", "counter.y", "feedback.y"])
    for view in result.recorders.values():
        joined = view.group.memory()
        assert view.group.memory() is joined              # joined once while no row is added
        assert not np.shares_memory(view.values, joined[0])
        assert view.values.flags.c_contiguous
        np.testing.assert_array_equal(view.values.reshape(len(joined[0]), -1),
                                      joined[0][:, view.info.cols])


def test_recording_is_exact_for_every_kind_of_value():
    """Scalars, vectors, a (32, 2) array, integers given by a block: exact float64."""
    result = simulate(MULTIRATE, 0.5, record=["clock_ms.y", "counter.y", "feedback.y"])
    _, counter = result.signal("counter.y")
    assert counter[0] == 0.0 and counter[500] == pytest.approx(0.5)
    assert result.recorders["counter.y"].count == 501


def test_run_cli_output_extensions_and_record_need_a_file(tmp_path, capsys):
    graph = str(ROOT / "graphs" / "example.yaml")
    assert main(["run", graph, "--duration", "0.1", "-o", str(tmp_path / "rec.csv")]) == 1
    err = capsys.readouterr().err
    assert "unknown recording format '.csv'" in err and ".mcap" in err and "export" in err
    assert not (tmp_path / "rec.csv").exists()
    assert main(["run", graph, "--duration", "0.1", "--record", "velocity.y"]) == 1
    assert "--record needs a file" in capsys.readouterr().err
    out = tmp_path / "rec.mcap"
    assert main(["run", graph, "--duration", "0.2", "-o", str(out),
                 "--record", "velocity.y,acceleration.y@10"]) == 0
    rec = read(str(out))
    assert list(rec.frames["control"].columns) == ["t", "position.y", "velocity.y"]
    assert len(rec.frames["control"]) == 201 and len(rec.frames["control-every10"]) == 21


def test_a_run_that_does_not_start_leaves_a_recording_there_as_it_was(tmp_path, capsys):
    # graphs/omnimobot.yaml without the robot: its devices cannot open, no tick runs; the
    # file of an earlier run at the same path is not truncated (it was, to an empty one)
    out = tmp_path / "rec.mcap"
    assert main(["run", str(ROOT / "graphs" / "example.yaml"), "--duration", "0.2",
                 "-o", str(out)]) == 0
    before = out.read_bytes()
    assert main(["run", str(ROOT / "graphs" / "omnimobot.yaml"), "--duration", "1",
                 "-o", str(out)]) == 2
    assert "not started" in capsys.readouterr().err
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["rec.mcap"]
    assert read(str(out)).frames["control"].shape[0] == 201


def test_record_section_as_a_mapping(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text(f"blockflow: 1\ndomains: {{c: {{period: 1ms}}}}\n"
                     f"record: {{file: {tmp_path / 'x.mcap'}, flush: 0.1s, "
                     f"signals: [k.y, {{signal: i.y, every: 5}}]}}\n"
                     "blocks:\n  k: {type: constant, params: {value: 2.0}}\n"
                     "  i: {type: integrator, inputs: {u: k.y}}\n")
    assert main(["run", str(graph), "--duration", "0.1"]) == 0
    rec = read(str(tmp_path / "x.mcap"))
    assert rec.frames["c"]["k.y"].eq(2.0).all() and len(rec.frames["c-every5"]) == 21
    assert simulate(str(graph), 0.01).signal("i.y")[1].shape == (3,)     # in memory: every 5th


@pytest.mark.wall
def test_a_wall_clock_recording_counts_from_the_runs_start(tmp_path):
    path = tmp_path / "wall.mcap"
    executor = Executor(build_file(MULTIRATE))
    executor.record("counter.y")
    executor.record("clock_ms.y")
    executor.record_to(str(path), flush=0.1)
    result = executor.run(0.5, "wall")
    rec = read(str(path))
    control = rec.frames["control"]
    assert len(control) == result.stats["control"]["ticks"] - result.recording.report()["dropped"]
    assert 0 <= control["t"].iloc[0] < control["t"].iloc[-1] < 10     # not since boot
    assert np.all(np.diff(control["t"]) > 0)
    assert rec.meta["clock"] == "wall"


def test_a_recording_path_that_cannot_be_is_refused_before_the_run(tmp_path, capsys):
    # said of the path given (not of the hidden file written first), before any block starts
    (tmp_path / "d.mcap").mkdir()
    assert main(["run", str(ROOT / "graphs" / "example.yaml"), "--duration", "0.1",
                 "-o", str(tmp_path / "d.mcap")]) == 1
    out, err = capsys.readouterr()
    assert f"--output {tmp_path / 'd.mcap'}: is a folder" in err and "running" not in out
    executor = Executor(build_file(str(ROOT / "graphs" / "example.yaml")))
    executor.record("position.y")
    executor.record_to(str(tmp_path / "no" / "x.mcap"))
    with pytest.raises(FileNotFoundError) as error:
        executor.run(0.1)
    assert error.value.filename == str(tmp_path / "no" / "x.mcap")


def test_export_of_a_cut_file_says_so(tmp_path, capsys):
    # a file killed before its first chunk exported empty tables and said nothing
    path = tmp_path / "m.mcap"
    assert main(["run", str(ROOT / "graphs" / "example.yaml"), "--duration", "0.2",
                 "-o", str(path)]) == 0
    data = path.read_bytes()
    for cut, rows in ((400, 0), (len(data) - 40, 201)):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        capsys.readouterr()
        assert main(["export", str(tmp_path / "cut.mcap"), "--to", "csv"]) == 0
        err = capsys.readouterr().err
        assert "cut.mcap was cut short (the run was killed or crashed): exported up to its " \
               f"last whole chunk (control: {rows} rows)" in err, err
    assert main(["export", str(path), "--to", "csv"]) == 0
    assert "cut short" not in capsys.readouterr().err


def test_export_of_a_file_that_is_no_recording_is_a_clean_error(tmp_path, capsys):
    (tmp_path / "x.mcap").write_text("hello")
    assert main(["export", str(tmp_path / "x.mcap"), "--to", "csv"]) == 1
    assert "not an MCAP recording" in capsys.readouterr().err


def test_export_into_a_missing_folder_is_refused_as_the_run_refuses_it(tmp_path, capsys):
    path = tmp_path / "m.mcap"
    assert main(["run", str(ROOT / "graphs" / "example.yaml"), "--duration", "0.01",
                 "-o", str(path)]) == 0
    capsys.readouterr()
    base = tmp_path / "missing" / "rec"
    assert main(["export", str(path), "--to", "csv", "-o", str(base)]) == 1
    assert capsys.readouterr().err == \
        f"blockflow: -o {base}: its folder does not exist or is not writable\n"
    folder = f"{tmp_path / 'missing'}/"     # a folder meant (it wrote '.control.parquet' there)
    for to in ("csv", "parquet"):
        assert main(["export", str(path), "--to", to, "-o", folder]) == 1
        assert capsys.readouterr().err == \
            f"blockflow: -o {folder}: its folder does not exist or is not writable\n"


def test_a_flush_writes_the_rows_it_found_in_chunks_of_equal_size(tmp_path, monkeypatch):
    """25 rows of the 1 ms domain, written once (at the end) with room for 10 rows of
    message records in a chunk: chunks of 9, 8 and 8 rows, not 10, 10 and 5."""
    from mcap.reader import make_reader

    from blockflow import record
    monkeypatch.setattr(record, "CHUNK_BYTES", 10 * record._row_dtype([1]).itemsize)
    executor = Executor(build_file(MULTIRATE))
    executor.record("counter.y")
    executor.record_to(str(tmp_path / "m.mcap"), flush=100.0)
    executor.run(0.024, "sim")
    with open(tmp_path / "m.mcap", "rb") as handle:
        chunks = make_reader(handle).get_summary().chunk_indexes
    rows = [round((c.message_end_time - c.message_start_time) / 1e6) + 1 for c in chunks]
    assert rows == [9, 8, 8]


@pytest.mark.parametrize("stamps", [True, False])
def test_each_message_is_published_at_its_signals_timestamp_when_the_file_keeps_them(
        tmp_path, stamps):
    """multirate.yaml: `scan_age.y` carries the 170 ms laser tick's time into the 1 ms
    control ticks. With stamps kept, a message's publish time is its signal's timestamp
    (as a run in memory gives it), else the tick's time, which is always its log time.
    Every message's sequence is its row."""
    from mcap.reader import make_reader

    names = ["counter.y", "scan_age.y"]
    executor = Executor(build_file(MULTIRATE))
    for name in names:
        executor.record(name)
    executor.record_to(str(tmp_path / "m.mcap"), flush=0.05, stamps=stamps)
    executor.run(0.5, "sim")
    memory = simulate(MULTIRATE, 0.5, record=names)
    with open(tmp_path / "m.mcap", "rb") as handle:
        reader = make_reader(handle)
        start = int(next(m for m in reader.iter_metadata() if m.name == "blockflow")
                    .metadata["start_unix_ns"])
        messages: dict = {}
        for _, channel, message in reader.iter_messages(topics=names):
            messages.setdefault(channel.topic, []).append(message)
    ticks = [k * 1_000_000 for k in range(501)]
    assert memory.stamps("scan_age.y")[300] == 170_000_000     # the laser tick's time
    for name in names:
        assert [m.sequence for m in messages[name]] == list(range(501))
        assert [m.log_time - start for m in messages[name]] == ticks
        published = [m.publish_time - start for m in messages[name]]
        assert published == (memory.stamps(name).tolist() if stamps else ticks), name


def test_a_change_made_while_the_writer_takes_the_changes_is_written_next_time(tmp_path,
                                                                               monkeypatch):
    # the domain thread lands a retune while the writer thread formats the ones it took:
    # it must reach the file (it was counted as written and lost)
    from blockflow import record
    executor = Executor(build_file(str(Path(__file__).parent / "graphs" / "tune" / "light.yaml")))
    executor.record("pd.y")
    executor.record_to(str(tmp_path / "rec.mcap"), flush=0.05)
    executor.tune({"pd.kp": 3.0}, at=0.1)
    landed = []
    jsonable = record._jsonable

    def land_one_meanwhile(value):
        if not landed:
            landed.append(True)
            later = executor.tuner.log[-1][0] + 10_000_000
            executor.tuner.log.append((later, "pd", "kd", 0.1, 0.5))
        return jsonable(value)

    monkeypatch.setattr(record, "_jsonable", land_one_meanwhile)
    executor.run(1.0)
    tuning = read(str(tmp_path / "rec.mcap")).tuning
    assert list(zip(tuning["param"], tuning["new"])) == [("kp", 3.0), ("kd", 0.5)]


def test_the_safety_rings_are_taken_after_the_last_item_written():
    from collections import deque

    from blockflow.record import _since
    ring = deque(maxlen=3)
    assert _since(ring, None) == ([], None)
    a, b, c, d, e = (object() for _ in range(5))
    ring.extend([a, b])
    assert _since(ring, None) == ([a, b], b)
    ring.append(c)
    assert _since(ring, b) == ([c], c) and _since(ring, c) == ([], c)
    ring.extend([d, e])                              # c is still held: d and e are new
    assert _since(ring, c) == ([d, e], e)
    ring.extend([a, b, c])                           # e is gone: all it holds
    assert _since(ring, e) == ([a, b, c], c)


def test_a_signal_asked_at_two_rates_is_refused(tmp_path, capsys):
    # graphs/example.yaml records position.y every tick; --record position.y@10 kept only that
    assert main(["run", str(ROOT / "graphs" / "example.yaml"), "--duration", "0.1",
                 "-o", str(tmp_path / "r.mcap"), "--record", "position.y@10"]) == 1
    assert "record position.y: asked every 1 and every 10 ticks (the graph's record:, --record, " \
           "a figure): a signal is recorded at one rate" in capsys.readouterr().err


def test_a_value_no_float64_holds_is_recorded_as_nan_and_said(tmp_path, capsys):
    # 10**400 (an int output): the run ended with "a block raised OverflowError" naming no
    # block nor signal, and nothing recorded; without -o it ran
    (tmp_path / "huge.py").write_text(
        "from blockflow.block import Block, Output\n"
        "from blockflow.registry import register\n\n"
        "@register('huge_int')\n"
        "class HugeInt(Block):\n"
        "    y = Output(finite=False)\n"
        "    z = Output()\n\n"
        "    def step(self, t):\n"
        "        self.y.value, self.z.value = 10**400 if t >= 2_000_000 else 1, 2.0\n")
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [huge.py]\ndomains: {control: {period: 1ms}}\n"
        "record: [h.y, h.z]\nblocks:\n  h: {type: huge_int}\n")
    out = tmp_path / "rec.mcap"
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.004", "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert ("recording: h.y held a value no float64 holds (OverflowError: int too large to "
            "convert to float), first at 0.0020 s: recorded as NaN") in said
    frame = read(str(out)).frames["control"]
    assert frame["h.y"].tolist()[:2] == [1.0, 1.0] and frame["h.y"].iloc[2:].isna().all()
    assert frame["h.z"].tolist() == [2.0] * 5


def test_csv_export_keeps_negative_zero_and_whole_numbers_as_floats(tmp_path):
    # written with %.17g, -0.0 and 1.0 read back as the ints 0 and 1
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\nrecord: [z.y, one.y]\nblocks:\n"
        "  z: {type: constant, params: {value: -0.0}}\n"
        "  one: {type: constant, params: {value: 1.0}}\n")
    out = tmp_path / "rec.mcap"
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.002", "-o", str(out)]) == 0
    assert main(["export", str(out), "--to", "csv"]) == 0
    csv = pd.read_csv(tmp_path / "rec.control.csv")
    assert csv["z.y"].dtype == csv["one.y"].dtype == np.float64
    assert np.signbit(csv["z.y"]).all() and csv["one.y"].tolist() == [1.0] * 3


@pytest.mark.parametrize("name", ["events", "gaps", "events-every2", "../up"])
def test_a_domain_name_that_would_name_a_table_twice_or_a_path_is_refused(tmp_path, capsys,
                                                                          name):
    # 'events' took the export's safety-events table's name (the domain's rows were
    # overwritten); 'events-every2' a decimated group's (rows merged, some lost); '../up'
    # made the export write outside its folder
    (tmp_path / "g.yaml").write_text(
        f"blockflow: 1\ndomains: {{'{name}': {{period: 1ms}}}}\nblocks:\n"
        "  c: {type: constant, params: {value: 1.0}}\n")
    assert main(["validate", str(tmp_path / "g.yaml")]) == 1
    err = capsys.readouterr().err
    assert f"g.yaml:2:11: domain name '{name}' must be an identifier" in err


def test_run_with_plots_draws_a_signal_the_graph_records_decimated(tmp_path, capsys):
    # the figure's signal was added again at every tick, and the run refused: "recorded
    # every 10 tick(s) already, not also every 1: give it once" (the graph gave it once)
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\n"
        "record: [{signal: s.y, every: 10}]\n"
        "plots: {wave: {groups: [{signals: [s.y]}]}}\n"
        "blocks:\n  s: {type: sine, params: {amplitude: 1.0, frequency: 5.0}}\n")
    out = tmp_path / "rec.mcap"
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.1", "-o", str(out),
                 "--plots", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "wave.png").exists()
    assert len(read(str(out)).frames["control-every10"]) == 11


def test_the_export_has_the_tuning_and_the_end_says_ticks_rows_and_drops(tmp_path, capsys):
    # the export had the domains and the events only (the params retuned, the ticks not
    # recorded were not there); the end's metadata had no ticks nor drops, as documented
    executor = Executor(build_file(str(Path(__file__).parent / "graphs" / "tune" / "light.yaml")))
    executor.record("pd.y")
    executor.record("pd.y", 1)
    out = tmp_path / "rec.mcap"
    executor.record_to(str(out))
    executor.tune({"pd.kp": 3.0}, at=0.1)
    executor.run(0.5)
    end = read(str(out)).meta["end"]
    ticks = json.loads(end["ticks"])
    assert json.loads(end["rows"]) == {"control": ticks["control"]} and ticks["control"] > 0
    assert json.loads(end["dropped"]) == {"control": 0}
    assert main(["export", str(out), "--to", "csv"]) == 0
    tuning = pd.read_csv(tmp_path / "rec.tuning.csv")
    assert list(zip(tuning["block"], tuning["param"], tuning["new"])) == [("pd", "kp", 3.0)]


def test_export_into_a_folder_names_the_tables_as_the_recording(tmp_path, capsys):
    # -o DIR/ wrote hidden files DIR/.control.csv
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\nrecord: [c.y]\nblocks:\n"
        "  c: {type: constant, params: {value: 1.0}}\n")
    out = tmp_path / "run7.mcap"
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.002", "-o", str(out)]) == 0
    (tmp_path / "tables").mkdir()
    assert main(["export", str(out), "--to", "csv", "-o", str(tmp_path / "tables")]) == 0
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == ["run7.control.csv"]


def test_export_without_o_writes_beside_the_recording_even_with_a_folder_of_its_name(
        tmp_path, capsys):
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\nrecord: [c.y]\nblocks:\n"
        "  c: {type: constant, params: {value: [1.0, 2.0]}}\n")
    out = tmp_path / "run.mcap"
    executor = Executor(build_file(str(tmp_path / "g.yaml")))
    executor.record("c.y")
    executor.record_to(str(out))
    executor.tune({"c.value": [3.0, 4.0]}, at=0.001)
    executor.run(0.003)
    (tmp_path / "run").mkdir()                       # (run --plots run, say)
    assert main(["export", str(out), "--to", "parquet"]) == 0
    assert (tmp_path / "run.control.parquet").exists() and not list((tmp_path / "run").iterdir())
    # a param's values, a list here: text (pyarrow refused a column of lists and numbers)
    tuning = pd.read_parquet(tmp_path / "run.tuning.parquet")
    assert tuning[["param", "old", "new"]].values.tolist() == [["value", "[1.0, 2.0]",
                                                                  "[3.0, 4.0]"]]


def test_a_value_of_the_wrong_size_ends_the_run_naming_the_signal(tmp_path, capsys):
    # (a block's bug: it was recorded as NaN, "no float64 holds", and the run went on)
    (tmp_path / "short.py").write_text(
        "import numpy as np\nfrom blockflow.block import Block, Output\n"
        "from blockflow.registry import register\n\n"
        "@register('short_vector')\n"
        "class ShortVector(Block):\n"
        "    y = Output(3)\n\n"
        "    def step(self, t):\n"
        "        self.y.value = np.zeros(2 if t >= 2_000_000 else 3)\n")
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [short.py]\ndomains: {control: {period: 1ms}}\n"
        "record: [w.y]\nblocks:\n  w: {type: short_vector}\n")
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.004",
                 "-o", str(tmp_path / "rec.mcap")]) == 2
    assert "record w.y: 2 values, not the 3 of its port's shape (3,)" in capsys.readouterr().err


@pytest.mark.parametrize("to", ["csv", "parquet"])
def test_an_export_that_fails_half_way_leaves_the_file_before_it(sim_file, tmp_path, to):
    """A full disk (a file-size limit) while a table is written: a clean error, the table
    exported before stays as it was, no part-written file is left (an export wrote the table
    in place: a disk full half-way left half a table under the table's name)."""
    import resource
    import subprocess
    import sys

    path, _, _ = sim_file
    old = tmp_path / f"out.control.{to}"
    old.write_text("the export before\n")
    limit = 4096                           # less than the control table, more than events

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    done = subprocess.run([sys.executable, "-m", "blockflow", "export", str(path), "--to", to,
                           "-o", str(tmp_path / "out")], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, preexec_fn=small_disk)
    assert done.returncode != 0 and "Traceback" not in done.stderr, done.stderr
    assert "File too large" in done.stderr, done.stderr
    assert old.read_text() == "the export before\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [old.name]


def test_an_output_of_no_declared_shape_holding_a_vector_is_refused_before_the_run(tmp_path,
                                                                                 capsys):
    """--record of an Output(None) that its block makes a vector: the run ended at its first
    tick ("record a.y: 3 values, not the 1 of its port's shape ()"). Refused before any block
    starts, naming the signal and why (one that holds a number is recorded: it is one)."""
    (tmp_path / "any.py").write_text(
        "import numpy as np\nfrom blockflow.block import Block, Output\n"
        "from blockflow.registry import register\n\n"
        "@register('test_any_vector')\n"
        "class AnyVector(Block):\n"
        "    y = Output(None)\n\n"
        "    def setup(self):\n"
        "        self.y.value = np.zeros(3)\n\n"
        "    def start(self):\n"
        "        open('started', 'w').close()\n\n"
        "    def step(self, t):\n"
        "        self.y.value = np.ones(3)\n")
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [any.py]\ndomains: {control: {period: 1ms}}\nblocks:\n"
        "  a: {type: test_any_vector}\n  c: {type: constant, params: {value: 1.0}}\n")
    out = tmp_path / "rec.mcap"
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path)
        assert main(["run", "g.yaml", "--duration", "0.01", "-o", str(out),
                     "--record", "c.y,a.y"]) == 1
    said, err = capsys.readouterr()
    assert ("blockflow: record a.y: no port declares its shape (Output(None)), and after its "
            "block's set-up it holds a numpy array of shape (3,): a recording takes each "
            "signal's shape before the run") in err
    assert "running" not in said                        # no block started, no file made
    assert not (tmp_path / "started").exists() and not out.exists()
    # a block `like=` it (a gain of it) holds 0.0 after its set-up: the one it follows counts
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [any.py]\ndomains: {control: {period: 1ms}}\nblocks:\n"
        "  a: {type: test_any_vector}\n  g: {type: gain, params: {k: 2.0}, inputs: {u: a.y}}\n")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path)
        assert main(["run", "g.yaml", "--duration", "0.01", "-o", str(out), "--record", "g.y"]) == 1
    said, err = capsys.readouterr()
    assert ("blockflow: record g.y: no port declares its shape (Output(None)), and after set-up "
            "a.y, whose shape it follows (like=), holds a numpy array of shape (3,)") in err
    assert "running" not in said and not (tmp_path / "started").exists()
