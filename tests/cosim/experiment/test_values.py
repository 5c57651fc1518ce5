"""Values an experiment file gives FMU variables are checked against the variables when it is
loaded: type, finiteness, declared range, and whether FMI lets the master set them mid-run."""

from __future__ import annotations

import subprocess
import sys

import pytest

from cosim.experiment.bindings import bind
from cosim.experiment.loader import load_experiment
from cosim.experiment.schema import ExperimentError

TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"

[context]
switching_probability = 0.1
[context.values]
on = {{ pump_on = {pump} }}
off = {{ pump_on = false }}

[[action]]
name = "valve"
input = "{action_input}"
levels = {levels}

[[sensor]]
output = "level"
"""


def bound(tmp_path, fmu, levels="[1, 2]", pump="true", action_input="valve_setting"):
    path = tmp_path / "tank.toml"
    path.write_text(TANK.format(fmu=fmu, levels=levels, pump=pump, action_input=action_input))
    experiment, _ = load_experiment(path)
    return bind(experiment, path)


CASES = {
    "boolean as a number": (
        {"pump": "1"},
        "context.values.on.pump_on: tank.pump_on is Boolean; got 1 (use true or false)",
    ),
    "infinite integer": (
        {"levels": "[1, inf]"},
        "action[0].levels[1]: tank.valve_setting is Integer; got inf (a finite",
    ),
    "nan integer": ({"levels": "[nan, 1]"}, "action[0].levels[0]: tank.valve_setting is Integer; got nan"),
    "fractional integer": ({"levels": "[1, 2.5]"}, "got 2.5 (a whole number)"),
    "above the declared max": (
        {"levels": "[1, 4]"},
        "action[0].levels[1]: tank.valve_setting = 4 is outside its declared range [0, 3]",
    ),
    "below the declared min": ({"levels": "[-1, 1]"}, "tank.valve_setting = -1 is outside its declared range [0, 3]"),
    "a fixed parameter as an action": (
        {"action_input": "area", "levels": "[0.5, 1.0]"},
        "action[0].input: tank.area is a fixed parameter, which FMI lets a master set only before initialization",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_value_the_variable_cannot_take_is_refused_naming_the_key(tmp_path, drain_tank_fmu, case):
    edits, message = CASES[case]
    with pytest.raises(ExperimentError) as refused:
        bound(tmp_path, drain_tank_fmu, **edits)
    assert message in str(refused.value)


def test_values_the_variables_can_take_bind(tmp_path, drain_tank_fmu):
    bindings = bound(tmp_path, drain_tank_fmu, levels="[0, 3]")
    assert bindings.actions[0].levels == (0, 3)
    assert [a[1] for c in bindings.contexts for a in c.assignments] == [True, False]


def test_the_cli_refuses_it_in_one_line(tmp_path, drain_tank_fmu):
    path = tmp_path / "bad.toml"
    path.write_text(TANK.format(fmu=drain_tank_fmu, levels="[1, 4]", pump="true", action_input="valve_setting"))
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "outside its declared range [0, 3]" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "run").exists()


def test_a_string_parameter_takes_text_before_initialization_only(tmp_path, thermal_mass_fmu):
    def bound_thermal(parameters: str, action_input: str = "heater_power"):
        path = tmp_path / "thermal.toml"
        path.write_text(
            f'[[fmu]]\npath = "{thermal_mass_fmu}"\ninstance = "room"\nparameters = {{ {parameters} }}\n'
            f'[[action]]\nname = "a"\ninput = "{action_input}"\nlevels = [0.0, 1.0]\n'
            '[[sensor]]\noutput = "temperature"\n'
        )
        experiment, _ = load_experiment(path)
        return bind(experiment, path)

    assert [value for _, value in bound_thermal('heater = "off"').fmus[0].parameters] == ["off"]
    with pytest.raises(ExperimentError, match="room.heater is a String; got 1"):
        bound_thermal("heater = 1")
    with pytest.raises(ExperimentError, match="room.heater is a String; FMI 2.0 variables of type"):
        bound_thermal('heater = "on"', action_input="heater")
