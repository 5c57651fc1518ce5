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
        "context.values.on.pump_on: tank.pump_on: expected a Boolean (true or false); got 1",
    ),
    "infinite integer": (
        {"levels": "[1, inf]"},
        "action[0].levels[1]: tank.valve_setting: expected a finite Integer; got inf",
    ),
    "nan integer": (
        {"levels": "[nan, 1]"},
        "action[0].levels[0]: tank.valve_setting: expected a finite Integer; got nan",
    ),
    "fractional integer": ({"levels": "[1, 2.5]"}, "tank.valve_setting: expected a whole number (Integer); got 2.5"),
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
    with pytest.raises(ExperimentError, match=r"room.heater: expected a String \(in quotes\); got 1"):
        bound_thermal("heater = 1")
    with pytest.raises(ExperimentError, match="room.heater is a String; FMI 2.0 variables of type"):
        bound_thermal('heater = "on"', action_input="heater")


def test_every_problem_of_a_file_is_reported_at_once_one_line_each(tmp_path, drain_tank_fmu):
    path = tmp_path / "tank.toml"
    text = TANK.format(fmu=drain_tank_fmu, levels="[1, 4]", pump="1", action_input="valve_setting")
    path.write_text(text + '\n[[sensor]]\noutput = "levle"\n')
    experiment, _ = load_experiment(path)
    with pytest.raises(ExperimentError) as refused:
        bind(experiment, path)
    lines = str(refused.value).splitlines()
    assert [line.split(": ")[1] for line in lines] == [
        "action[0].levels[1]",
        "context.values.on.pump_on",
        "sensor[1].output",
    ]
    assert all(line.startswith(f"{path}: ") for line in lines)
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 3, result.stderr


def test_values_a_script_gives_are_printed_as_plain_numbers(tmp_path, drain_tank_fmu):
    import numpy as np

    path = tmp_path / "tank.toml"
    path.write_text(TANK.format(fmu=drain_tank_fmu, levels="[1, 2]", pump="true", action_input="valve_setting"))
    experiment, _ = load_experiment(path)
    experiment.action[0].levels = [np.int64(1), np.float64(0.95)]  # an experiment edited in code
    with pytest.raises(ExperimentError) as refused:
        bind(experiment, path)
    assert str(refused.value).endswith("tank.valve_setting: expected a whole number (Integer); got 0.95")
    experiment.action[0].levels = [np.int64(1), np.float64(2.0)]
    assert bind(experiment, path).actions[0].levels == (1, 2)


PUMPS = """
[[fmu]]
path = "{fmu}"
instance = "pumps"
parameters = {{ {parameters} }}

[[action]]
name = "running"
input = "pumps_running"
levels = [0, 3]

[[sensor]]
output = "{sensor}"
"""


def pumps_bound(tmp_path, fmu, parameters="", sensor="total_flow"):
    path = tmp_path / "pumps.toml"
    path.write_text(PUMPS.format(fmu=fmu, parameters=parameters, sensor=sensor))
    experiment, _ = load_experiment(path)
    return bind(experiment, path)


def test_a_float32_value_beyond_its_range_is_refused(tmp_path, pump_station_fmu):
    # 3.4028235e38 is the largest finite single (IEEE 754); 1e39 would be written as inf
    with pytest.raises(
        ExperimentError, match=r"pumps.time_constant: expected a Float32 \(magnitude up to 3.402823e\+38\); got 1e\+39"
    ):
        pumps_bound(tmp_path, pump_station_fmu, "time_constant = 1e39")
    assert pumps_bound(tmp_path, pump_station_fmu, "time_constant = 3.4e38").fmus[0].parameters[0][1] == 3.4e38


def _with_xml(source, target, old, new):
    import zipfile

    with zipfile.ZipFile(source) as a, zipfile.ZipFile(target, "w") as b:
        for entry in a.infolist():
            data = a.read(entry)
            if entry.filename == "modelDescription.xml":
                assert old.encode() in data
                data = data.replace(old.encode(), new.encode())
            b.writestr(entry, data)
    return target


def test_an_array_too_large_or_with_a_start_not_a_number_is_refused_before_anything_is_allocated(
    tmp_path, pump_station_fmu
):
    huge = _with_xml(
        pump_station_fmu,
        tmp_path / "huge.fmu",
        '<Float64 name="flow" valueReference="10" causality="output" variability="continuous" unit="m3/s" '
        'description="flow of each pump">\n      <Dimension start="3"/>',
        '<Float64 name="flow" valueReference="10" causality="output" variability="continuous" unit="m3/s" '
        'description="flow of each pump">\n      <Dimension start="2000000000"/>',
    )
    path = tmp_path / "pumps.toml"
    path.write_text(PUMPS.format(fmu=huge, parameters="", sensor="flow[1]"))
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert (
        "sensor[0].output: FMU 'pump_station': array 'flow' has shape [2000000000] (2000000000 values); "
        "the master reads and writes arrays of up to 16777216 values"
    ) in result.stderr
    assert not (tmp_path / "run").exists()
    words = _with_xml(pump_station_fmu, tmp_path / "words.fmu", 'start="0.01 0.02 0.04"', 'start="0.01 lots 0.04"')
    with pytest.raises(
        ExperimentError, match=r"array 'nominal_flow' has start '0.01 lots 0.04', which is not 3 Float64"
    ):
        pumps_bound(tmp_path, words, '"nominal_flow[2]" = 0.03')
