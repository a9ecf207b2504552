"""Numbers in graphs, levels files and on the command line (issue 11, "Numbers"): every
duration finite and at most a year, a frequency only where a period is meant, safety level
outputs finite; each error positioned at the value (the graph cases are files under
tests/bad/, tested by tests/test_validation.py)."""

import math

import pytest

from blockflow.cli import main
from blockflow.errors import ConfigError
from blockflow.safety import load_levels
from blockflow.units import format_seconds, parse_duration, parse_seconds

LEVELS = """\
safety: 1
start: A
fault: {event: Fault}
outputs:
  led: {target: motor.led}
events:
  Fault: {}
  Go: {operator: true}
levels:
  A:
    number: 1
    outputs: {led: 1}
    events: {Fault: B}
  B:
    number: 2
    outputs: {led: 0}
    events: {Go: A}
"""


def levels_error(tmp_path, old, new) -> str:
    assert old in LEVELS
    path = tmp_path / "levels.yaml"
    path.write_text(LEVELS.replace(old, new))
    with pytest.raises(ConfigError) as info:
        load_levels(str(path))
    return str(info.value).replace(str(path), "levels.yaml")


def test_the_levels_file_loads(tmp_path):
    path = tmp_path / "levels.yaml"
    path.write_text(LEVELS.replace("    events: {Go: A}", "    events: {Go: A}\n"
                                   "    timeout: {after: 2.5s, event: Go}"))
    assert load_levels(str(path)) is not None


@pytest.mark.parametrize("after,message", [
    ("1e308", "1e+308 s is more than a year (the longest accepted)"),
    ("1.0e+308", "1e+308 s is more than a year (the longest accepted)"),
    (".nan", "a duration must be finite, got nan"),
    (".inf", "a duration must be finite, got inf"),
    ("1kHz", "'1kHz' is a frequency; a duration is meant here (write it with s, ms, us, ns or "
             "min, e.g. '1ms')"),
])
def test_a_level_timeout_is_a_finite_duration(tmp_path, after, message):
    error = levels_error(tmp_path, "    events: {Go: A}",
                         "    events: {Go: A}\n    timeout: {after: " + after + ", event: Go}")
    assert error == f"levels.yaml:18:22: levels.B.timeout.after: Value error, {message}"


@pytest.mark.parametrize("value", ["99999999999999999999999", ".nan", "-.inf", "[0, .inf]",
                                   "[0, 99999999999999999999999]"])
def test_a_level_output_is_a_finite_number(tmp_path, value):
    error = levels_error(tmp_path, "outputs: {led: 1}", "outputs: {led: " + value + "}")
    assert error.startswith("levels.yaml:12:20: level 'A': output 'led': expected a number, ")
    assert "Traceback" not in error


def test_the_largest_exact_integer_is_a_level_output(tmp_path):
    path = tmp_path / "levels.yaml"
    path.write_text(LEVELS.replace("outputs: {led: 1}", f"outputs: {{led: {2 ** 53}}}"))
    assert load_levels(str(path)) is not None


def test_durations_and_periods():
    assert parse_seconds("400Hz") == 1 / 400
    assert parse_seconds("2.5ms") == 0.0025
    assert parse_seconds(1000) == 1000.0              # a bare number is seconds
    assert parse_duration("10s") == 10.0
    assert parse_duration("1 min") == 60.0
    for bad in (math.nan, math.inf, -math.inf, 1e300, "1e400ms", 10 ** 400, "400 days"):
        with pytest.raises(ValueError):
            parse_seconds(bad)
    with pytest.raises(ValueError, match="is a frequency; a duration is meant here"):
        parse_duration("1kHz")
    with pytest.raises(ValueError, match="more than a year"):
        parse_seconds("0.00000001Hz")


def test_a_bare_period_is_shown_as_read(tmp_path, capsys):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 1000}, fast: {period: 400Hz}}\n"
                    "blocks:\n  c: {type: constant, domain: control, params: {value: 1}}\n"
                    "  d: {type: constant, domain: fast, params: {value: 1}}\n")
    assert main(["validate", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok (control 1 blocks @ 1000 s, " \
                                      f"fast 1 blocks @ 2.5 ms)\n"
    assert format_seconds(0.17) == "170 ms"


@pytest.mark.parametrize("duration,message", [
    ("1kHz", "argument --duration: '1kHz' is a frequency; a duration is meant here"),
    ("1e9", "argument --duration: '1e9' is 1e+09 s, more than a year"),
    ("nan", "argument --duration: expected a duration such as '2.5ms' or '10s', got 'nan'"),
])
def test_the_run_duration_on_the_command_line(duration, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "graphs/sim.yaml", "--duration", duration])
    assert info.value.code != 0
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


def graph_with(tmp_path, blocks: str):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n" + blocks)
    return path


def test_a_limit_may_be_infinite(tmp_path):
    from blockflow.graph import build_file

    path = graph_with(tmp_path, "  c: {type: constant, params: {value: [-5, 5]}}\n"
                                "  s:\n    type: saturation\n"
                                "    params: {lower: [0, -.inf], upper: .inf}\n"
                                "    inputs: {u: c.y}\n"
                                "  r:\n    type: rate_limiter\n"
                                "    params: {rising: .inf, falling: 1}\n"
                                "    inputs: {u: c.y}\n")
    graph = build_file(str(path))
    block = graph.blocks["s"]
    block.step(0)
    assert list(block.y.value) == [0.0, 5.0]


def test_a_nan_start_pose_is_refused_at_validation(tmp_path, capsys):
    path = graph_with(tmp_path, "  p:\n    type: robot_plant\n"
                                "    params: {initial_pose: [0, .nan, 0]}\n")
    assert main(["validate", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:6:32: block 'p' (robot_plant): params: initial_pose.1: "
                          f"Input should be a finite number")


def test_a_bad_value_from_a_reference_names_the_parameter(tmp_path, capsys):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\nparams:\n  k: .nan\n  rate: 1ms\n"
                    "domains: {control: {period: \"${rate}\"}}\nblocks:\n"
                    "  c: {type: constant, params: {value: 1}}\n"
                    "  g: {type: gain, params: {k: \"${k}\"}, inputs: {u: c.y}}\n")
    assert main(["validate", str(path)]) == 1
    assert capsys.readouterr().err == (      # where the value is written, and where it is used
        f"{path}:3:6: block 'g' (gain): params: k: Input should be a finite number; or Input "
        f"should be a valid list (the value of ${{k}}, used at {path}:8:31)\n")
    assert main(["validate", "--set", "k=2", "--set", "rate=1e300", str(path)]) == 1
    assert capsys.readouterr().err == (
        f"--set rate=1e300:1:6: domains.control.period: Value error, 1e+300 s is more "
        f"than a year (the longest accepted) (the value of ${{rate}}, used at {path}:5:29)\n")


def test_a_frequency_param_is_written_with_or_without_hz(tmp_path, capsys):
    """A period accepted '400Hz' while a frequency param refused '10Hz' ('Input should be a
    valid number'); a duration where a frequency is meant is said as such."""
    from blockflow.graph import build_file

    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                    "  a: {type: sine, params: {amplitude: 1.0, frequency: 10Hz}}\n"
                    "  b: {type: sine, params: {amplitude: 1.0, frequency: 1.5 kHz}}\n"
                    "  c: {type: sine, params: {amplitude: 1.0, frequency: 7}}\n"
                    "  pd: {type: pd, params: {f0: 2Hz, D: 0.7}, inputs: {ref: a.y, actual: c.y}}\n")
    graph = build_file(str(path))
    assert [graph.blocks[n].p.frequency for n in "abc"] == [10.0, 1500.0, 7.0]
    assert graph.blocks["pd"].p.f0 == 2.0
    path.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                    "  a: {type: sine, params: {amplitude: 1.0, frequency: 100ms}}\n"
                    "  b: {type: sine, params: {amplitude: 1.0, frequency: 3 rpm}}\n")
    assert main(["validate", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:4:55: block 'a' (sine): params: frequency: Value error, '100ms' is a " \
           f"duration; a frequency is meant here (write it with Hz or kHz, e.g. '10Hz')" in err
    assert "unknown unit 'rpm' in '3 rpm' (use Hz or kHz)" in err
