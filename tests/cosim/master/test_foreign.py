"""FMUs the project did not build, driven by experiment files alone; the inspect and run commands."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys

import pytest
from repo_paths import REPO

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary, windows

COGMECH = [sys.executable, "-m", "cosim.cli"]


@pytest.mark.parametrize("heater", ["on", "off"])  # a String parameter, set before initialization
def test_a_pythonfmu_export_follows_its_exact_solution(tmp_path, thermal_mass_fmu, heater):
    path = tmp_path / "thermal.toml"
    path.write_text(f"""
[[fmu]]
path = "{thermal_mass_fmu}"
instance = "room"
parameters = {{ heat_capacity = 800.0, heater = "{heater}" }}

[context]
switching_probability = 0.2
[context.values]
winter = {{ ambient_temperature = 268.15 }}
summer = {{ ambient_temperature = 303.15 }}

[[action]]
name = "heater"
input = "heater_power"
levels = [0.0, 150.0, 600.0]

[[sensor]]
name = "temperature"
output = "room.temperature"
noise = 0.0

[window]
samples = 4

[schedule]
prelearning = 10
active = 15
""")
    with pytest.warns(UserWarning, match="InitialUnknowns"):  # pythonfmu's model structure is incomplete
        run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    ambient = {"winter": 268.15, "summer": 303.15}
    decay = math.exp(-0.5 * 10.0 / 800.0)  # the FMU's default step 0.5 s, G = 10 W/K, C = 800 J/K
    for _seed, rows in log.groupby("seed"):
        temperature = 293.15
        for i, row in zip(rows.index, rows.itertuples()):
            steady = ambient[row.context] + (row.action_heater_value / 10.0 if heater == "on" else 0.0)
            for k in range(4):
                temperature = steady + (temperature - steady) * decay
                assert recorded[i, k, 0] == pytest.approx(temperature, rel=1e-12)
    assert read_summary(run_dir)["failures"] == []


@pytest.mark.slow
def test_the_example_experiment_runs_through_the_cli_as_written(tmp_path, drain_tank_fmu):
    shutil.copy(REPO / "examples" / "foreign" / "drain_tank.toml", tmp_path)
    shutil.copy(drain_tank_fmu, tmp_path / "drain_tank.fmu")
    result = subprocess.run(
        [
            *COGMECH,
            "run",
            str(tmp_path / "drain_tank.toml"),
            "--seeds",
            "0-1",
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    log = read_step_log(tmp_path / "run")
    assert len(log) == 2 * 500
    assert set(log["action_pump_value"]) == {0.0, 1.0} and set(log["action_valve_value"]) == {0.0, 1.0, 2.0, 3.0}
    assert set(log["context"]) == {"dry", "normal", "flood"}


def test_inspect_lists_every_variable_with_its_attributes_and_the_capabilities(drain_tank_fmu):
    result = subprocess.run([*COGMECH, "inspect", str(drain_tank_fmu)], capture_output=True, text=True, check=True)
    lines = result.stdout.splitlines()
    row = next(line for line in lines if line.split()[:1] == ["valve_setting"])
    assert row.split()[:5] == ["valve_setting", "input", "discrete", "Integer", "1"]
    row = next(line for line in lines if line.split()[:1] == ["inflow"])
    assert row.split()[:6] == ["inflow", "input", "continuous", "Real", "m3/s", "0"]
    assert "pump flow rate while the pump is on" in row
    assert "  canGetAndSetFMUstate = True" in lines and "  canBeInstantiatedOnlyOncePerProcess = False" in lines
    assert "  default step size: 0.05 s" in lines
    assert (
        sum(
            1
            for line in lines
            if line.startswith("  ") and len(line.split()) > 3 and line.split()[1] in ("input", "output", "parameter")
        )
        == 14
    )


def test_inspect_reports_a_file_that_is_not_an_fmu(tmp_path):
    bogus = tmp_path / "model.fmu"
    bogus.write_text("text")
    result = subprocess.run([*COGMECH, "inspect", str(bogus)], capture_output=True, text=True)
    assert result.returncode == 2 and "model.fmu: not a readable FMU" in result.stderr


def test_run_reports_a_bad_experiment_without_a_traceback(tmp_path, drain_tank_fmu):
    path = tmp_path / "bad.toml"
    path.write_text(
        f'[[fmu]]\npath = "{drain_tank_fmu}"\n[[action]]\nname = "v"\ninput = "valve"\nlevels = [1]\n'
        '[[sensor]]\noutput = "level"\n'
    )
    result = subprocess.run(
        [*COGMECH, "run", str(path), "--out", str(tmp_path / "run")], capture_output=True, text=True
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "action[0].input" in result.stderr and "valve_setting" in result.stderr


def test_the_run_and_inspect_commands_load_no_heavy_library_until_they_run():
    code = (
        "import argparse, sys\n"
        "from cosim.cli import inspect, run\n"
        "for module in (inspect, run):\n"
        "    module.add_arguments(argparse.ArgumentParser())\n"
        "heavy = ('fmpy', 'jax', 'dolfinx', 'pyarrow', 'pandas', 'pydantic', 'numpy')\n"
        "heavy = [m for m in heavy if m in sys.modules]\n"
        "print('heavy:' + ','.join(heavy))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "heavy:"


def test_seed_lists_and_ranges_parse():
    from cosim.cli.run import parse_seeds

    assert parse_seeds("0-7") == list(range(8))
    assert parse_seeds("0,1,2") == [0, 1, 2]
    assert parse_seeds("3,5-6") == [3, 5, 6]
    for bad in ("3-1", "a", "1,1", ""):
        with pytest.raises(Exception, match="--seeds"):
            parse_seeds(bad)
