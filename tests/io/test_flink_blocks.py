"""The fLink blocks against the emulated OmniMoBot FPGA (a register image file):
PWM high times, counter unwrapping, digital in/out bits, ADC counts, errors at start, and a
YAML graph run through the executor."""

import math

import pytest

from blockflow.block import make
from blockflow.graph import build_file
from blockflow.io.flink.device import FlinkError
from blockflow.sim.flink_emulator import FlinkEmulator
from blockflow.run import Executor, simulate

MS = 1_000_000
DT = 0.0025                              # the robot's control period: 400 Hz


@pytest.fixture
def fpga(tmp_path):
    path = str(tmp_path / "flink0.img")
    with FlinkEmulator(path) as emulator:
        emulator.device = path
        yield emulator


def started(type_name, params, fpga, **inputs):
    block, ins = make(type_name, {"device": fpga.device, **params}, dt=DT, name=type_name,
                      **inputs)
    block.start()
    return block, ins


# ---- PWM ---------------------------------------------------------------------------------
def test_pwm_high_times_for_duties(fpga):
    # base clock 33 MHz (emulator) / 33 kHz = period 1000 ticks; high time = round(D * 1000)
    pwm, ins = started("flink_pwm", {"frequency": 33_000}, fpga)
    assert pwm.period == 1000
    assert [fpga.pwm_period(c) for c in range(12)] == [1000] * 12
    ins["duty_a"].value[:] = [0.5, 0.0, 0.95, 1.2, -0.3, math.nan]
    ins["duty_b"].value[:] = [0.0, 0.25, 0.0, 0.0, 0.0, 0.0]
    pwm.step(5 * MS)
    a = [fpga.pwm_hightime(c) for c in (0, 2, 4, 6, 8, 10)]
    b = [fpga.pwm_hightime(c) for c in (1, 3, 5, 7, 9, 11)]
    # 0.5 -> 500; 0.95 -> 950; 1.2 -> the limit 0.95 -> 950; -0.3 and NaN -> 0
    assert a == [500, 0, 950, 950, 0, 0]
    assert b == [0, 250, 0, 0, 0, 0]
    assert pwm.clipped == 3                  # 1.2, -0.3, NaN
    pwm.close()


def test_pwm_never_drives_both_sides_of_a_bridge(fpga):
    pwm, ins = started("flink_pwm", {"frequency": 33_000}, fpga)
    ins["duty_a"].value[:] = [0.3, 0.1, 0, 0, 0, 0]
    ins["duty_b"].value[:] = [0.2, 0.0, 0, 0, 0, 0]
    pwm.step(0)
    assert (fpga.pwm_hightime(0), fpga.pwm_hightime(1)) == (0, 0)     # motor 0: both -> 0
    assert (fpga.pwm_hightime(2), fpga.pwm_hightime(3)) == (100, 0)
    assert pwm.conflicts == 1
    pwm.close()


def test_pwm_close_writes_zero_duty(fpga):
    pwm, ins = started("flink_pwm", {"frequency": 33_000}, fpga)
    ins["duty_a"].value[:] = 0.4
    pwm.step(0)
    assert fpga.pwm_hightime(10) == 400
    pwm.close()
    assert [fpga.pwm_hightime(c) for c in range(12)] == [0] * 12


def test_pwm_start_quiets_every_channel(fpga):
    fpga.set_hightime(7, 999)                # left over from an earlier run
    pwm, _ = started("flink_pwm", {"frequency": 33_000, "channels_a": [0], "channels_b": [1]},
                     fpga)
    assert fpga.pwm_hightime(7) == 0         # unused PWM outputs must not float (App. D)
    pwm.close()


def test_pwm_channel_mapping(fpga):
    pwm, ins = started("flink_pwm", {"frequency": 33_000, "channels_a": [11, 5],
                                     "channels_b": [4, 0]}, fpga)
    ins["duty_a"].value[:] = [0.1, 0.0]
    ins["duty_b"].value[:] = [0.0, 0.2]
    pwm.step(0)
    assert (fpga.pwm_hightime(11), fpga.pwm_hightime(0)) == (100, 200)
    pwm.close()


def test_pwm_frequency_must_be_twice_the_control_rate():
    # 400 Hz control -> at least 800 Hz (Appendix D); checked in setup, without hardware
    with pytest.raises(ValueError, match=r"PWM frequency 700 Hz is below twice the control "
                                         r"rate \(800 Hz"):
        make("flink_pwm", {"frequency": 700, "device": "/nonexistent"}, dt=DT)


def test_pwm_channel_params_are_checked():
    with pytest.raises(ValueError, match="channel 1 given twice"):
        make("flink_pwm", {"channels_a": [0, 1], "channels_b": [1, 2]}, dt=DT)
    with pytest.raises(ValueError, match="one channel per motor"):
        make("flink_pwm", {"channels_a": [0, 2], "channels_b": [1]}, dt=DT)


def test_pwm_channels_beyond_the_subdevice_fail_at_start(fpga):
    pwm, _ = make("flink_pwm", {"device": fpga.device, "channels_a": [0, 12],
                                "channels_b": [1, 13]}, dt=DT, name="pwm")
    with pytest.raises(FlinkError, match=r"^block 'pwm': fLink device .*: PWM subdevice #1 "
                                         r"has 12 channels \(0..11\); channel 12, 13 asked$"):
        pwm.start()


# ---- errors at start, not at setup ----------------------------------------------------------
@pytest.mark.parametrize("type_name", ["flink_pwm", "flink_counter", "flink_din", "flink_dout",
                                       "flink_ain", "hall_adc"])
def test_missing_device_fails_at_start_not_setup(tmp_path, type_name):
    path = str(tmp_path / "flink0")
    block, _ = make(type_name, {"device": path}, dt=DT, name="io")   # setup: no hardware
    with pytest.raises(FlinkError, match=f"^block 'io': fLink device {path} not found: "
                                         f"No such file or directory$"):
        block.start()
    block.close()                            # nothing opened: closing is harmless


# ---- counter -----------------------------------------------------------------------------
def test_counter_unwraps_at_2_to_the_32(fpga):
    fpga.set_count(0, 2**32 - 3)             # -3 as a signed 32-bit count
    fpga.set_count(1, 5)
    fpga.set_count(2, 2**31 - 1)             # the largest positive count
    counter, _ = started("flink_counter", {}, fpga)
    counter.step(2 * MS)
    assert counter.counts.value[:3].tolist() == [-3, 5, 2**31 - 1]
    assert counter.counts.timestamp == 2 * MS
    fpga.set_count(0, 2)                     # up by 5 through the wrap: 2^32 - 3 -> 2
    fpga.set_count(1, 2**32 - 5)             # down by 10 through zero: 5 -> -5
    fpga.set_count(2, 2**31 + 99)            # up by 100 through the sign change
    counter.step(4 * MS)
    assert counter.counts.value[:3].tolist() == [2, -5, 2**31 + 99]
    assert counter.counts.timestamp == 4 * MS
    counter.close()


def test_counter_accumulates_over_many_wraps(fpga):
    counter, _ = started("flink_counter", {"channels": [3]}, fpga)
    raw, step = 0, 2**31 - 1                 # the largest step that still unwraps
    counter.step(0)
    for tick in range(1, 7):
        raw = (raw + step) % 2**32
        fpga.set_count(3, raw)
        counter.step(tick * MS)
    assert counter.counts.value[0] == 6 * (2**31 - 1)      # three full turns of 2^32 and more
    counter.close()


def test_counter_with_16_bit_width(fpga):
    fpga.set_count(0, 0xFFFF)                # -1 in 16 bit
    counter, _ = started("flink_counter", {"channels": [0], "bits": 16}, fpga)
    counter.step(0)
    assert counter.counts.value[0] == -1
    fpga.set_count(0, 0x0003)                # +4 through the 16-bit wrap
    counter.step(MS)
    assert counter.counts.value[0] == 3
    counter.close()


# ---- digital I/O -------------------------------------------------------------------------
def test_digital_inputs(fpga):
    fpga.set_input(0, True)                  # e-stop OK
    fpga.set_input(2, True)                  # emergency reset pressed
    din, _ = started("flink_din", {}, fpga)
    assert [fpga.is_output(c) for c in (0, 1, 2)] == [False] * 3
    din.step(7 * MS)
    assert (din.estop_ok.value, din.approval.value, din.emergency_reset.value) == (1.0, 0.0, 1.0)
    assert {s.timestamp for s in din.output_signals} == {7 * MS}
    fpga.set_input(0, False)
    fpga.set_input(1, True)
    din.step(9 * MS)
    assert (din.estop_ok.value, din.approval.value, din.emergency_reset.value) == (0.0, 1.0, 1.0)
    din.close()


def test_digital_input_invert(fpga):
    din, _ = started("flink_din", {"channels": {"stop_pressed": 6}, "invert": ["stop_pressed"]},
                     fpga)
    din.step(0)
    assert din.stop_pressed.value == 1.0     # active low: pin low = pressed
    fpga.set_input(6, True)
    din.step(MS)
    assert din.stop_pressed.value == 0.0
    din.close()


def test_digital_outputs_and_close(fpga):
    dout, ins = started("flink_dout", {}, fpga)
    assert [fpga.is_output(c) for c in (3, 4, 5)] == [True] * 3
    assert [fpga.pin(c) for c in (3, 4, 5)] == [False] * 3
    ins["watchdog"].value, ins["led_emergency"].value, ins["led_power"].value = 1.0, 0.0, 1.0
    dout.step(0)
    assert [fpga.pin(c) for c in (3, 4, 5)] == [True, False, True]
    ins["watchdog"].value = 0.0              # the safety system toggles the watchdog
    dout.step(MS)
    assert [fpga.pin(c) for c in (3, 4, 5)] == [False, False, True]
    assert dout.writes == 2
    dout.step(2 * MS)                        # nothing changed: no write
    assert dout.writes == 2
    dout.close()
    assert [fpga.pin(c) for c in (3, 4, 5)] == [False] * 3


def test_outputs_leave_the_inputs_of_the_same_word_alone(fpga):
    fpga.set_input(0, True)
    fpga.set_input(1, True)
    dout, ins = started("flink_dout", {}, fpga)
    ins["led_power"].value = 1.0
    dout.step(0)
    din, _ = started("flink_din", {}, fpga)
    din.step(MS)
    assert (din.estop_ok.value, din.approval.value) == (1.0, 1.0)
    assert fpga.pin(5) and not fpga.is_output(0)
    dout.close()
    din.close()


def test_digital_output_invert(fpga):
    dout, ins = started("flink_dout", {"channels": {"lamp": 7}, "invert": ["lamp"]}, fpga)
    assert fpga.pin(7)                       # inactive = high for an active-low output
    ins["lamp"].value = 1.0
    dout.step(0)
    assert not fpga.pin(7)
    dout.close()
    assert fpga.pin(7)


@pytest.mark.parametrize("channels, invert, message", [
    ({"reset": 0}, [], "'reset' cannot name a port"),
    ({"step": 0}, [], "'step' cannot name a port"),
    ({"2fast": 0}, [], "'2fast' cannot name a port"),
    ({"a": 1, "b": 1}, [], "channel 1 given twice"),
    ({"a": 1}, ["b"], "invert: b not in channels"),
])
def test_digital_channel_names_are_checked(channels, invert, message):
    for type_name in ("flink_din", "flink_dout"):
        with pytest.raises(ValueError, match=message):
            make(type_name, {"channels": channels, "invert": invert}, dt=DT)


# ---- analog in ---------------------------------------------------------------------------
def test_hall_adc_counts(fpga):
    # the Hall board's means without the rod (Appendix D IV): 2020, 2013, 2044, 2028
    for channel, value in enumerate([2020, 2013, 2044, 2028, 111, 222]):
        fpga.set_analog(channel, value)
    hall, _ = started("hall_adc", {}, fpga)
    hall.step(3 * MS)
    assert hall.counts.value.tolist() == [2020, 2013, 2044, 2028]
    assert hall.counts.timestamp == 3 * MS
    fpga.set_analog(1, 5000)                 # not a 12-bit reading
    hall.step(4 * MS)
    assert hall.counts.value[1] == 4095 and hall.out_of_range == 1
    hall.close()


def test_analog_in_channels(fpga):
    fpga.set_analog(7, 17)
    ain, _ = started("flink_ain", {"channels": [7, 0]}, fpga)
    ain.step(0)
    assert ain.counts.value.tolist() == [17, 0]
    ain.close()


def test_analog_resolution_is_checked_at_start(fpga):
    ain, _ = make("flink_ain", {"device": fpga.device, "resolution": 1024}, dt=DT, name="adc")
    with pytest.raises(FlinkError, match="^block 'adc': analog input subdevice #4 has "
                                         "resolution 4096, expected 1024$"):
        ain.start()


def test_hall_adc_takes_four_channels():
    with pytest.raises(ValueError):
        make("hall_adc", {"channels": [0, 1, 2]}, dt=DT)


# ---- through a YAML graph and the executor ------------------------------------------------
GRAPH = """\
blockflow: 1
name: flink-loop
params:
  fpga: /nonexistent/flink0
domains:
  control: {period: 2.5ms}
blocks:
  buttons: {type: flink_din, params: {device: "${fpga}"}}
  lamps:
    type: flink_dout
    params: {device: "${fpga}"}
    inputs: {watchdog: buttons.estop_ok, led_emergency: buttons.emergency_reset,
             led_power: buttons.approval}
  hall: {type: hall_adc, params: {device: "${fpga}"}}
  encoders: {type: flink_counter, params: {device: "${fpga}"}}
  half: {type: constant, params: {value: [0.5, 0, 0, 0, 0, 0]}}
  nothing: {type: constant, params: {value: [0, 0, 0, 0, 0, 0]}}
  motors:
    type: flink_pwm
    params: {device: "${fpga}", frequency: 33000}
    inputs: {duty_a: half.y, duty_b: nothing.y}
"""


def test_validation_does_not_open_the_devices(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(GRAPH)
    graph = build_file(str(path))            # what `blockflow validate` does
    assert set(graph.blocks) >= {"buttons", "lamps", "hall", "encoders", "motors"}


def test_missing_device_stops_a_run_with_the_blocks_name(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(GRAPH)
    result = simulate(str(path), duration=0.01)
    assert result.failed_block == "buttons"
    assert isinstance(result.error, FlinkError)
    assert str(result.error).startswith("block 'buttons': fLink device /nonexistent/flink0 not found")
    assert result.stats["control"]["ticks"] == 0


def test_graph_runs_against_the_emulator(tmp_path, fpga):
    path = tmp_path / "loop.yaml"
    path.write_text(GRAPH)
    fpga.set_input(1, True)                  # approval pressed -> power LED
    fpga.set_count(2, 2**32 - 1)
    fpga.set_analog(3, 2028)
    executor = Executor(build_file(str(path), {"fpga": fpga.device}))
    seen = []                                # the hardware's side after every tick
    executor.on_tick.append(lambda domain, t: seen.append(
        (t, fpga.pin(3), fpga.pin(5), fpga.pwm_hightime(0), fpga.pwm_hightime(1))))
    for reference in ("buttons.approval", "encoders.counts", "hall.counts"):
        executor.record(reference)
    result = executor.run(0.01)
    _, approval = result.signal("buttons.approval")
    assert approval.tolist() == [1.0] * 5
    # sources carry the tick time at which they read the hardware
    assert result.stamps("buttons.approval").tolist() == [0, 2_500_000, 5_000_000, 7_500_000,
                                                          10_000_000]
    assert [s[0] for s in seen] == result.stamps("hall.counts").tolist()
    _, counts = result.signal("encoders.counts")
    assert counts[-1].tolist() == [0, 0, -1, 0, 0, 0]
    _, hall = result.signal("hall.counts")
    assert hall[-1].tolist() == [0, 0, 0, 2028]
    # every tick: watchdog low (e-stop not OK), power LED on, motor 0 at 0.5 of 1000 ticks
    assert [s[1:] for s in seen] == [(False, True, 500, 0)] * 5
    # the run ended: close() wrote zero duty and drove the outputs low
    assert (fpga.pwm_hightime(0), fpga.pwm_period(0), fpga.pin(5)) == (0, 1000, False)
    assert result.blocks["motors"].summary()["conflicts"] == 0
