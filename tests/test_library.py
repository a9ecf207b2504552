"""Every registered block type is documented, strict about its params and describable."""

import pytest

from blockflow import registry
from blockflow.cli import describe_block

TYPES = registry.all_types()
LIBRARY = {name: cls for name, cls in TYPES.items() if cls.__module__.startswith("blockflow.")}


def test_the_library_is_complete():
    expected = {"constant", "step", "profile", "gain", "sum", "product", "mux", "demux",
                "saturation", "switch", "integrator", "differentiator", "unit_delay", "lowpass",
                "pd", "rate_limiter", "transition",
                "inverse_jacobi", "direct_jacobi", "local_to_global", "global_to_local",
                "odometry", "joint_controller", "motor_model", "voltage_to_pwm", "encoder",
                "homing", "offset", "robot_plant",
                "pendulum_plant", "hall_sensor_sim", "hall_calibration", "pendulum_control",
                "trajectory",
                # issue 15: the blocks a control engineer reaches for first
                "transfer_function", "discrete_transfer_function", "state_space", "highpass",
                "pid", "sine", "ramp", "chirp", "pulse", "noise", "clock", "from_file",
                "dead_zone", "quantizer", "backlash", "relay", "lookup_table", "lookup_table_2d",
                "zero_order_hold", "moving_average", "min", "max", "abs", "expression"}
    assert expected <= set(LIBRARY), sorted(expected - set(LIBRARY))


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_block_is_documented_strict_and_describable(name):
    cls = LIBRARY[name]
    assert (cls.__doc__ or "").strip(), f"{name} has no docstring"
    assert cls.Params.model_config.get("extra") == "forbid", \
        f"{name}: a misspelt param must be an error (model_config extra='forbid')"
    text = describe_block(cls)
    assert text.startswith(name)


def test_the_source_index_names_the_module_of_every_library_type():
    """`registry.get` imports only the module the index names: it must be the right one."""
    library = {name: cls.__module__ for name, cls in TYPES.items()
               if cls.__module__.startswith("blockflow.")}
    assert registry.library_index() == library
