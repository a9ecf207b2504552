"""transition_laser_data: double buffer across the laser and control domains (Fig. 71) and the
obstacle motion between scans (4-7, 4-8), including the scan's age on arrival."""

import math
import sys
import threading
import time

import numpy as np
import pytest

from blockflow.block import make

DT = 0.0025                      # control domain, 400 Hz
DT_NS = 2_500_000
MS = 1_000_000


def transition(rows=4, **params):
    params.setdefault("scan_latency", 0.0)
    block, inputs = make("transition_laser_data", params, dt=DT,
                         detected=np.full((rows, 2), np.nan), detected_count=0.0)
    assert block.transition and set(block.source_inputs) == {"detected", "detected_count"}
    return block, inputs


def publish(block, inputs, points, timestamp, t=None):
    inputs["detected"].value[:] = np.nan
    if len(points):
        inputs["detected"].value[:len(points)] = points
    inputs["detected_count"].value = float(len(points))
    inputs["detected"].timestamp = inputs["detected_count"].timestamp = timestamp
    block.write(timestamp if t is None else t)


def run_ticks(block, inputs, t0, ticks, velocity):
    inputs["velocity"].value[:] = velocity
    t = t0
    for _ in range(ticks):
        inputs["velocity"].timestamp = t
        block.step(t)
        t += DT_NS
    return t


def current(block):
    return block.obstacles.value[:int(block.count.value)].copy()


def test_a_published_scan_reaches_the_control_side():
    block, inputs = transition()
    block.write(0)                   # the source has produced nothing yet (timestamp 0)
    run_ticks(block, inputs, 0, 3, (0, 0, 0))
    assert block.count.value == 0 and block.age.value == math.inf
    assert block.buffers_written == 0
    publish(block, inputs, [[0.8, 0.1], [0.5, -0.6]], timestamp=10 * MS)
    # the source's signal changes after write(): the control side must not see it
    inputs["detected"].value[:] = 99.0
    run_ticks(block, inputs, 10 * MS, 1, (0, 0, 0))
    np.testing.assert_allclose(current(block), [[0.8, 0.1], [0.5, -0.6]])
    assert np.isnan(block.obstacles.value[2:]).all()
    assert block.obstacles.timestamp == 10 * MS and block.count.timestamp == 10 * MS
    assert block.age.value == pytest.approx(0.0)


def test_obstacles_move_against_the_robot_between_scans_4_7():
    # v = (0.5, -0.2) m/s in {S'} for 40 ticks of 2.5 ms = 0.1 s: P = P0 - v * 0.1 (4-7)
    # (the first tick only starts the clock: 40 intervals need 41 ticks)
    block, inputs = transition(obstacle_model="point")
    publish(block, inputs, [[0.8, 0.1]], timestamp=1)
    t = run_ticks(block, inputs, 0, 41, (0.5, -0.2, 0.0))
    np.testing.assert_allclose(current(block), [[0.8 - 0.05, 0.1 + 0.02]], atol=1e-12)
    assert block.obstacles.timestamp == t - DT_NS      # the velocity's, newer than the scan
    assert block.age.value == pytest.approx(0.1)


def test_obstacles_turn_against_the_robot_4_8():
    # w = 1 rad/s for 100 intervals of 2.5 ms: rotated by -0.25 rad (4-8):
    # (1, 0) -> (cos 0.25, -sin 0.25) = (0.968912, -0.247404); the same in both models, as
    # the point lies on its tangent's normal
    block, inputs = transition(obstacle_model="point")
    tangent, t_inputs = transition()
    publish(tangent, t_inputs, [[1.0, 0.0]], timestamp=1)
    run_ticks(tangent, t_inputs, 0, 101, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(current(tangent), [[0.968912, -0.247404]], atol=1e-6)
    publish(block, inputs, [[1.0, 0.0]], timestamp=1)
    run_ticks(block, inputs, 0, 101, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(current(block), [[0.968912, -0.247404]], atol=1e-6)


def test_a_scan_is_advanced_by_its_age_on_arrival():
    # robot drives at 1 m/s along x of {S'} from t = 0; a scan arrives stamped 300 ms, measured
    # scan_latency = 170 ms before, at 130 ms. Used at the tick of 300 ms (after its motion
    # was integrated), the robot has moved 0.17 m since: (1.0, 0.2) -> (0.83, 0.2).
    block, inputs = transition(scan_latency="170ms", obstacle_model="point")
    t = run_ticks(block, inputs, 0, 120, (1.0, 0.0, 0.0))       # ticks 0 .. 297.5 ms
    publish(block, inputs, [[1.0, 0.2]], timestamp=300 * MS)
    run_ticks(block, inputs, t, 1, (1.0, 0.0, 0.0))
    np.testing.assert_allclose(current(block), [[0.83, 0.2]], atol=1e-9)
    assert block.age.value == pytest.approx(0.17)
    assert block.obstacles.timestamp == 300 * MS


def test_age_with_rotation_equals_stepping_4_7_and_4_8_since_the_measurement():
    # turning and driving: loading a scan measured 170 ms ago must give the same as if it had
    # arrived then and been advanced tick by tick by (4-7, 4-8).
    v = (0.4, 0.3, 1.5)
    late, inputs = transition(scan_latency="170ms")
    early, early_inputs = transition()
    t = run_ticks(late, inputs, 0, 40, v)
    run_ticks(early, early_inputs, 0, 40, v)          # t = 0 .. 97.5 ms
    publish(early, early_inputs, [[0.9, -0.3], [0.2, 0.7]], timestamp=t - DT_NS)
    t_late = run_ticks(late, inputs, t, 68, v)        # .. 267.5 ms
    run_ticks(early, early_inputs, t, 68, v)
    publish(late, inputs, [[0.9, -0.3], [0.2, 0.7]], timestamp=t - DT_NS + 170 * MS)
    run_ticks(late, inputs, t_late, 1, v)
    run_ticks(early, early_inputs, t_late, 1, v)
    np.testing.assert_allclose(current(late), current(early), atol=1e-12)
    # and the motion is real: about 0.17 s * 0.5 m/s and 0.255 rad
    assert np.abs(current(late) - [[0.9, -0.3], [0.2, 0.7]]).max() > 0.05


def test_tangent_model_keeps_the_distance_of_a_wall_while_sliding_along_it():
    # wall foot (0.8, 0), normal (1, 0). Sliding along the wall, v = (0, 0.5) for 0.2 s:
    # the point moves to (0.8, -0.1) (4-7), 0.806 m away, but the wall is still 0.8 m away:
    # the tangent model gives the foot (p . n) n = (0.8, 0). Then towards it, v = (0.5, 0)
    # for 0.2 s: (0.7, 0). Past the line (v = (5, 0) for 0.2 s, p . n = -0.3): held at the
    # robot (distance 1e-9 in direction n), so safety_velocity_desired allows only leaving.
    point, p_inputs = transition(obstacle_model="point")
    tangent, t_inputs = transition()
    for block, inputs in ((point, p_inputs), (tangent, t_inputs)):
        publish(block, inputs, [[0.8, 0.0]], timestamp=1)
        run_ticks(block, inputs, 0, 81, (0.0, 0.5, 0.0))
    np.testing.assert_allclose(current(point), [[0.8, -0.1]], atol=1e-12)
    np.testing.assert_allclose(current(tangent), [[0.8, 0.0]], atol=1e-12)
    t = run_ticks(tangent, t_inputs, 81 * DT_NS, 80, (0.5, 0.0, 0.0))
    np.testing.assert_allclose(current(tangent), [[0.7, 0.0]], atol=1e-12)
    run_ticks(tangent, t_inputs, t, 80, (5.0, 0.0, 0.0))
    np.testing.assert_allclose(current(tangent), [[1e-9, 0.0]], atol=1e-15)


def test_obstacles_the_new_scan_could_not_see_are_kept():
    # old set: (-0.5, 0.3) in {S'} is (-0.7075, 0.3) from the scanner, at 157 deg, outside its
    # +-120 deg field: kept; (0.5, 0.3) is at 56 deg, seen, so the new scan's word counts:
    # gone; (-1.6, 0.0) is unseen but beyond memory_radius 1.5 m: gone. The new scan's own
    # points come first.
    block, inputs = transition(obstacle_model="point")
    publish(block, inputs, [[0.5, 0.3], [-0.5, 0.3], [-1.6, 0.0]], timestamp=1)
    run_ticks(block, inputs, 0, 1, (0, 0, 0))
    publish(block, inputs, [[0.9, -0.2]], timestamp=MS)
    run_ticks(block, inputs, DT_NS, 1, (0, 0, 0))
    np.testing.assert_allclose(current(block), [[0.9, -0.2], [-0.5, 0.3]])
    assert block.unseen_kept == 1
    # seen or not is judged from where the new scan was measured. Standing still, a scan
    # gives (0.0907, 0.4096) and (-0.33, 0.3); then the robot drives 0.17 m along x in 170 ms,
    # and an empty scan arrives that was measured before it moved. The first point was then
    # (0.0907 - 0.2075, 0.4096) from the scanner, at 105.9 deg: seen (so it is gone), though
    # now, at (-0.0793, 0.4096), it is at 125 deg; the second was at 150.8 deg: kept, now at
    # (-0.5, 0.3).
    late, l_inputs = transition(obstacle_model="point", scan_latency="170ms")
    t = run_ticks(late, l_inputs, 0, 80, (0.0, 0.0, 0.0))
    publish(late, l_inputs, [[0.0907, 0.4096], [-0.33, 0.3]], timestamp=t)
    t = run_ticks(late, l_inputs, t, 1, (0.0, 0.0, 0.0))
    measured = t - DT_NS
    t = run_ticks(late, l_inputs, t, 68, (1.0, 0.0, 0.0))
    np.testing.assert_allclose(current(late), [[-0.0793, 0.4096], [-0.5, 0.3]], atol=1e-12)
    publish(late, l_inputs, [], timestamp=measured + 170 * MS)
    run_ticks(late, l_inputs, t, 1, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(current(late), [[-0.5, 0.3]], atol=1e-12)
    # keep_unseen off: the new scan replaces everything (the thesis)
    forget, f_inputs = transition(obstacle_model="point", keep_unseen=False)
    publish(forget, f_inputs, [[-0.5, 0.3]], timestamp=1)
    run_ticks(forget, f_inputs, 0, 1, (0, 0, 0))
    publish(forget, f_inputs, [[0.9, -0.2]], timestamp=MS)
    run_ticks(forget, f_inputs, DT_NS, 1, (0, 0, 0))
    np.testing.assert_allclose(current(forget), [[0.9, -0.2]])


def test_a_corrupted_buffer_is_counted_and_skipped():
    block, inputs = transition()
    publish(block, inputs, [[0.8, 0.1]], timestamp=1)
    run_ticks(block, inputs, 0, 1, (0, 0, 0))
    publish(block, inputs, [[0.6, 0.0]], timestamp=MS)
    buffer = block._published
    buffer.positions.flags.writeable = True
    buffer.positions[0, 0] = 0.61                      # as if written while being read
    run_ticks(block, inputs, DT_NS, 1, (0, 0, 0))
    assert block.checksum_mismatches == 1
    np.testing.assert_allclose(current(block), [[0.8, 0.1]])   # still the old, intact one
    publish(block, inputs, [[0.5, 0.0]], timestamp=2 * MS)
    run_ticks(block, inputs, 2 * DT_NS, 1, (0, 0, 0))
    np.testing.assert_allclose(current(block), [[0.5, 0.0]])
    assert block.summary()["checksum_mismatches"] == 1


@pytest.mark.wall
@pytest.mark.slow
def test_two_threads_never_read_a_buffer_while_it_is_written():
    # laser side and control side in two real threads on the wall clock, 10,000 ticks each,
    # GIL switches forced every microsecond. Each written scan is (k, row) in every row: a
    # torn read would mix two k. The block verifies every buffer's checksum when it reads it.
    rows, ticks = 16, 10_000
    block, inputs = transition(rows=rows, obstacle_model="point")
    inputs["velocity"].value[:] = 0.0
    source = inputs["detected"].value
    errors, seen = [], set()
    start, writing = threading.Barrier(2), threading.Event()
    writing.set()

    def laser_domain():
        start.wait()
        for k in range(1, ticks + 1):
            for r in range(rows):                      # the source mutates its signal in place
                source[r, 0] = k
                source[r, 1] = r
            inputs["detected_count"].value = float(rows)
            inputs["detected"].timestamp = time.monotonic_ns()
            block.write(inputs["detected"].timestamp)
            time.sleep(0)                              # let the other thread in between, too
        writing.clear()

    def control_domain():
        start.wait()
        reads = 0
        while reads < ticks or writing.is_set():
            reads += 1
            block.step(time.monotonic_ns())
            time.sleep(0)
            n = int(block.count.value)
            if n:
                out = block.obstacles.value
                if n != rows or len(set(out[:, 0])) != 1 or (out[:, 1] != np.arange(rows)).any():
                    errors.append(out.copy())
                seen.add(out[0, 0])

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=laser_domain), threading.Thread(target=control_domain)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=120)
    finally:
        sys.setswitchinterval(old)
    assert block.buffers_written == ticks
    assert block.checksum_mismatches == 0 and not errors
    # the reads really interleaved with the writes: many different scans were seen
    assert len(seen) > 100, len(seen)
    print(f"buffers written {block.buffers_written}, used {block.buffers_used}, "
          f"distinct scans seen {len(seen)}, checksum mismatches {block.checksum_mismatches}")


def test_bad_detected_shape_is_an_error():
    with pytest.raises(ValueError, match="'detected'"):
        make("transition_laser_data", {}, detected=np.zeros(6))


# ---- laser_scanner -----------------------------------------------------------------------

WORLD = """
walls:
  - [[-1.0, -1.5], [2.0, -1.5], [2.0, 1.5], [-1.0, 1.5], [-1.0, -1.5]]
boxes:
  - {center: [1.2, 0.4], size: [0.3, 0.3]}
"""


def sensor_truth(world_file, pose, mount=(-0.2075, 0.0, math.pi)):
    """Ranges the URG-04LX should report (mm resolution) for steps 44..725 from the robot pose."""
    from blockflow.sim.world import World
    x, y, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    sx, sy = x + c * mount[0] - s * mount[1], y + s * mount[0] + c * mount[1]
    angles = (np.arange(44, 726) - 384) * 2 * math.pi / 1024
    d = np.rint(World.from_file(world_file).cast(sx, sy, phi + mount[2] + angles) * 1000) / 1000
    return np.where((d >= 0.02) & (d <= 5.6), d, np.nan), angles


@pytest.fixture
def world_file(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text(WORLD)
    return str(path)


def emulator_threads():
    return [t for t in threading.enumerate() if t.name.startswith("urg")]


def test_laser_scanner_sim_delivers_each_scan_one_tick_later(world_file):
    # the emulated sensor follows the pose input; the scan measured at one laser tick comes
    # out at the next, stamped with that tick's time (it is one period, 170 ms, old); no
    # thread, no pty: the client reads the emulated unit in memory on simulated time
    before = len(emulator_threads())
    block, inputs = make("laser_scanner_sim", {"world": world_file}, dt=0.17,
                         pose=np.array([0.0, 0.0, math.pi]))
    assert block.ranges.shape == (682,) and block.angles.shape == (682,)
    block.start()
    try:
        block.step(0)
        assert np.isnan(block.ranges.value).all() and block.scans == 0
        assert len(emulator_threads()) == before
        inputs["pose"].value = np.array([0.3, -0.2, math.pi - 0.4])
        block.step(170 * MS)
        truth, angles = sensor_truth(world_file, (0.0, 0.0, math.pi))
        np.testing.assert_allclose(block.ranges.value, truth, atol=1e-9)
        np.testing.assert_allclose(block.angles.value, angles, atol=1e-12)
        assert block.ranges.timestamp == block.angles.timestamp == 170 * MS
        # by hand: the scanner sits at (0.2075, 0) looking along +x (robot heading pi, mount
        # (-0.2075, 0, pi)); its 0 deg ray (step 384) meets the wall x = 2 at 1.7925 m
        assert block.ranges.value[384 - 44] == pytest.approx(1.7925, abs=0.0005)
        block.step(340 * MS)
        truth, _ = sensor_truth(world_file, (0.3, -0.2, math.pi - 0.4))
        np.testing.assert_allclose(block.ranges.value, truth, atol=1e-9)
        assert block.ranges.timestamp == 340 * MS
        assert block.summary()["scans"] == 2 and block.failures == 0
        # the unit's clock: the handshake's first try at 115200 timed out (1 s, the unit
        # powers on at 19200) in the first tick, so it runs ahead of the ticks, by simulated
        # time only; each tick asked for exactly one scan
        assert block.emulator.clock.now() > 1.0 and block.emulator.device.scans_sent == 3
    finally:
        block.close()
    assert len(emulator_threads()) == before


def run_sim_scanner(world_file, ticks, **params):
    block, inputs = make("laser_scanner_sim", {"world": world_file, **params}, dt=0.17,
                         pose=np.array([0.0, 0.0, math.pi]))
    block.start()
    out = []
    try:
        for k in range(ticks):
            inputs["pose"].value = np.array([0.05 * k, 0.0, math.pi])
            block.step(k * 170 * MS)
            out.append(block.ranges.value.copy())
    finally:
        block.close()
    return np.array(out)


def test_laser_scanner_sim_with_noise_is_repeatable(world_file):
    # one scan, so one noise draw, per tick: the same seed gives the same scans
    a = run_sim_scanner(world_file, 4, noise_mm=10, seed=3)
    b = run_sim_scanner(world_file, 4, noise_mm=10, seed=3)
    c = run_sim_scanner(world_file, 4, noise_mm=10, seed=4)
    exact = run_sim_scanner(world_file, 4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[1:], c[1:], equal_nan=True)
    assert 0.001 < np.nanmax(np.abs(a[1:] - exact[1:])) < 0.06


@pytest.mark.wall
def test_laser_scanner_streaming_through_the_threaded_driver(world_file):
    # the real block: the UrgDriver's thread reads MD scans streamed over a pty by the
    # emulator on the wall clock, as from the robot's device; the block takes the newest
    from blockflow.sim.urg import UrgEmulator
    x, y, phi = 0.1, 0.2, math.pi
    emu = UrgEmulator(world_file, pose=(x + 0.2075, y, 0.0), scan_period=0.02)
    block, _ = make("laser_scanner", {"port": emu.serve_pty()}, dt=0.17)
    block.start()
    try:
        deadline = time.monotonic() + 10
        while block.scans == 0 and time.monotonic() < deadline:
            t = time.monotonic_ns()
            block.step(t)
            time.sleep(0.005)
        assert block.scans >= 1
        assert t - 200 * MS < block.ranges.timestamp <= t
        truth, _ = sensor_truth(world_file, (x, y, phi))
        np.testing.assert_allclose(block.ranges.value, truth, atol=1e-9)
        assert block.summary()["dropped"] == 0
    finally:
        block.close()
        emu.close()
    assert not [t for t in emulator_threads() if t.is_alive()]


def test_laser_scanner_sim_survives_a_corrupt_reply(world_file):
    # a scan reply with a bad checksum is dropped and counted, the next tick reconnects and
    # delivers again; nothing raises into the control loop
    block, _ = make("laser_scanner_sim", {"world": world_file}, dt=0.17,
                    pose=np.array([0.0, 0.0, math.pi]))
    block.start()
    try:
        block.step(0)
        block.emulator.corrupt_next(1)
        block.step(170 * MS)                 # delivers scan 0; the request for scan 1 fails
        assert block.scans == 1 and block.failures == 1
        block.step(340 * MS)                 # nothing to deliver; requests again
        block.step(510 * MS)
        assert block.scans == 2 and block.ranges.timestamp == 510 * MS
    finally:
        block.close()


@pytest.mark.parametrize("port", ["dev/no-such-urg", "tcp://no-such-host:10940"])
def test_a_relative_device_path_is_checked_at_start_and_a_tcp_port_is_not(port, tmp_path,
                                                                          monkeypatch):
    # 'dev/ttyACM0' (a typo) was not checked: only paths from / or . were; the driver then
    # said 'disconnected' for ever
    monkeypatch.chdir(tmp_path)
    block, _ = make("laser_scanner", {"port": port})
    try:
        if port.startswith("tcp"):
            block.start()                              # (the driver tries it in its thread)
        else:
            with pytest.raises(FileNotFoundError, match=f"laser port {port} not found"):
                block.start()
    finally:
        block.close()


def test_laser_scanner_without_its_device_never_raises_in_a_tick():
    # a device path that is not there fails at start (listed with the run's other missing
    # devices, blockflow/devices.py); the ticks still never raise: no scans, closes cleanly
    block, _ = make("laser_scanner", {"port": "/dev/no-such-urg"})
    with pytest.raises(FileNotFoundError, match="laser port /dev/no-such-urg not found"):
        block.start()
    try:
        for k in range(3):
            block.step(k * 170 * MS)
        assert block.scans == 0 and np.isnan(block.ranges.value).all()
        assert block.ranges.timestamp == 0   # never measured: transition_laser_data skips it
    finally:
        block.close()


def test_laser_scanner_bad_params(world_file):
    with pytest.raises(ValueError, match="world file not found: 'nowhere.yaml'"):
        make("laser_scanner_sim", {"world": "nowhere.yaml"})
    with pytest.raises(ValueError, match="type: laser_scanner_sim"):
        make("laser_scanner", {"port": f"emulator: {world_file}"})
    block, _ = make("laser_scanner_sim", {"world": world_file, "start": 100, "end": 200,
                                          "cluster": 3})
    assert block.ranges.shape == (34,)          # ceil(101 / 3)
    with pytest.raises(ValueError, match="step range 300..200 is empty"):
        make("laser_scanner", {"start": 300, "end": 200})


def test_a_missing_world_file_is_reported_with_its_place_in_the_graph():
    from blockflow.errors import ConfigError
    from blockflow.graph import build_file
    with pytest.raises(ConfigError, match=r"avoid_point.yaml:\d+:\d+: block 'laser' "
                                          r"\(laser_scanner_sim\): .*world file not found"):
        build_file("graphs/avoid_point.yaml", {"world": "nowhere.yaml"})


GRAPH = """
blockflow: 1
domains:
  control: {period: 2.5ms}
  laser: {period: 170ms}
blocks:
  ranges: {type: constant, domain: laser, params: {value: [0.5, 0.6]}}
  angles: {type: constant, domain: laser, params: {value: [0.0, 0.5]}}
  detection: {type: collision_detection, domain: laser, inputs: {ranges: ranges.y, angles: angles.y}}
  speed: {type: constant, domain: DOMAIN, params: {value: [0.1, 0.0, 0.0]}}
  obstacles:
    type: transition_laser_data
    domain: control
    inputs: {detected: detection.obstacles, detected_count: detection.count, velocity: speed.y}
"""


def test_graph_runs_write_in_the_laser_domain_and_step_after_the_velocity(tmp_path):
    # detected/detected_count are source inputs (written in the laser domain's tick, after
    # detection); velocity is an ordinary control-domain input (step after its producer)
    from blockflow.graph import build_file
    path = tmp_path / "g.yaml"
    path.write_text(GRAPH.replace("DOMAIN", "control"))
    graph = build_file(str(path))
    laser, control = graph.domains["laser"].calls, graph.domains["control"].calls
    obstacles = graph.blocks["obstacles"]
    assert obstacles.write in laser and laser.index(obstacles.write) > laser.index(
        graph.blocks["detection"].step)
    assert obstacles.step in control and obstacles.write not in control
    assert control.index(obstacles.step) > control.index(graph.blocks["speed"].step)


def test_graph_rejects_a_velocity_from_the_laser_domain(tmp_path):
    from blockflow.errors import ConfigError
    from blockflow.graph import build_file
    path = tmp_path / "g.yaml"
    path.write_text(GRAPH.replace("DOMAIN", "laser"))
    with pytest.raises(ConfigError, match="input 'velocity' reads 'speed.y' from domain 'laser'"):
        build_file(str(path))
