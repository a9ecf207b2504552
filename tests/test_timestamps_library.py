"""The timestamp rule for every block of the library beyond the core blocks (which
tests/blocks/test_timestamps.py covers): an output carries the timestamp of the newest input
it was computed from; sources and plants (whose outputs are measurements of their state)
carry the clock's time t. Device blocks are covered where their devices are emulated."""

import numpy as np
import pytest

from blockflow import registry
from blockflow.block import make

MS = 1_000_000
T = 50 * MS
CLOCK = None

SCAN = {"ranges": np.full(8, 0.8), "angles": np.linspace(-0.4, 0.4, 8)}
OBSTACLES = np.array([[1.0, 0.1], [np.nan, np.nan]])

# type, params, {input: value}, inputs the outputs are computed from (CLOCK: stamped with t)
CASES = [
    ("inverse_jacobi", {}, {"twist": [0.3, 0.1, 0.2], "phi_lr": [0.1, 0.2, 0.3]}, ["twist", "phi_lr"]),
    ("inverse_jacobi", {"frame": "global"}, {"twist": [0.3, 0.1, 0.2], "phi_lr": [0.1, 0.2, 0.3],
                                             "phi_gl": 0.4}, ["twist", "phi_lr", "phi_gl"]),
    ("direct_jacobi", {}, {"qd": [1, 1, 1, 0, 0, 0], "phi_lr": [0, 0, 0]}, ["qd", "phi_lr"]),
    ("local_to_global", {}, {"twist": [1, 0, 0], "phi_gl": 0.5}, ["twist", "phi_gl"]),
    ("global_to_local", {}, {"twist": [1, 0, 0], "phi_gl": 0.5}, ["twist", "phi_gl"]),
    ("odometry", {}, {"twist": [1, 0, 0]}, ["twist"]),
    ("joint_controller", {}, {"qd_soll": [1] * 6, "q": [0] * 6, "qd": [0] * 6}, ["qd_soll", "q", "qd"]),
    ("motor_model", {}, {"tau": [0.1] * 6, "qd": [1] * 6}, ["tau", "qd"]),
    ("voltage_to_pwm", {}, {"voltage": [5, -5, 0, 1, 2, 3]}, ["voltage"]),
    ("encoder", {}, {"counts": [10] * 6}, ["counts"]),
    ("homing", {}, {"tau": [0.1] * 6}, ["tau"]),
    ("offset", {}, {"q": [0.1] * 6}, ["q"]),
    ("robot_plant", {}, {"duty_a": [0.1] * 6, "duty_b": [0] * 6}, CLOCK),
    ("pendulum_plant", {}, {"accel": [0.1, 0.0]}, CLOCK),
    ("hall_sensor_sim", {}, {"phi": [0.01, 0.02], "present": 1.0}, ["phi", "present"]),
    ("hall_calibration", {}, {"counts": [2100, 2100, 2100, 2100]}, ["counts"]),
    ("pendulum_control", {}, {"base_pos": [0, 0, 0], "phi": [0.01, 0], "tip_ref": [0, 0]},
     ["base_pos", "phi", "tip_ref", "w", "base_vel", "enable"]),
    ("trajectory", {"vx": {"times": [0, 1], "values": [0, 1]}}, {}, CLOCK),
    ("collision_detection", {}, SCAN, ["ranges", "angles"]),
    ("safety_velocity_desired", {}, {"command": [0.5, 0.0], "obstacles": OBSTACLES, "count": 1.0},
     ["command", "obstacles", "count", "age", "offset"]),
    ("commanded_point", {}, {"pose": [0.1, 0.2, 0.3], "point": [0.5, 0.1], "select": 1.0},
     ["pose", "point", "select"]),
    ("to_scanner_frame", {}, {"u": [0.5, 0.1, 0.2]}, ["u"]),
    ("from_scanner_frame", {}, {"u": [0.5, 0.1, 0.2]}, ["u"]),
    ("rotate", {}, {"u": [0.01, 0.02], "angle": [1.0, 2.0, 0.5]}, ["u", "angle"]),
    ("watchdog_relay", {}, {"u": 1.0, "watchdog": 1.0}, ["u", "watchdog"]),
    ("operator_panel", {}, {}, CLOCK),
]

# covered by the tests of their emulated devices or of their own timing
ELSEWHERE = {
    "flink_ain", "flink_counter", "flink_din", "flink_dout", "flink_pwm", "hall_adc",  # tests/io/test_flink_blocks.py
    "joystick",                    # tests/io/test_joystick.py
    "laser_scanner",               # tests/blocks/test_laser_blocks.py: the scan's receive time
    "laser_scanner_sim",           # tests/blocks/test_laser_blocks.py: stamped one tick later
    "transition_laser_data",       # tests/blocks/test_laser_blocks.py: scan age from stamps
    "scenario",                    # a figures block: its outputs feed nothing but the summary
    "world_clearance",             # a figures block without outputs (tests/test_sim_avoidance.py)
}
CORE = {"constant", "step", "profile", "gain", "sum", "product", "mux", "demux", "saturation",
        "switch", "integrator", "differentiator", "unit_delay", "lowpass", "pd", "rate_limiter",
        "transition",
        # tests/blocks/test_timestamps.py (the core modules)
        "transfer_function", "discrete_transfer_function", "state_space", "highpass", "pid",
        "sine", "ramp", "chirp", "pulse", "clock", "noise", "from_file",
        "dead_zone", "quantizer", "backlash", "relay", "lookup_table", "lookup_table_2d",
        "zero_order_hold", "moving_average", "min", "max", "abs", "expression"}


@pytest.mark.parametrize("type_name, params, values, sources", CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_output_timestamp_rule(type_name, params, values, sources):
    block, inputs = make(type_name, params, **values)
    pattern = [7, 13, 11, 5, 3, 17]                  # the newest neither first nor last
    stamps = {}
    for i, (name, signal) in enumerate(inputs.items()):
        signal.timestamp = pattern[i % len(pattern)] * MS
        stamps[name] = signal.timestamp
    block.step(T)
    if block.update is not None:
        block.update(T)
        block.step(T + MS)
    expected_now = T + MS if block.update is not None else T
    expected = expected_now if sources is CLOCK else max(stamps[n] for n in sources if n in stamps)
    for output in block.output_signals:
        assert output.timestamp == expected, output.name


def test_every_library_block_is_covered_somewhere():
    library = {name for name, cls in registry.all_types().items()
               if cls.__module__.startswith("blockflow.")}
    covered = {case[0] for case in CASES} | ELSEWHERE | CORE
    assert library - covered == set(), "add a timestamp case for these blocks"
