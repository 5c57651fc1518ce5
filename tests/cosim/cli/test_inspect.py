"""`cogmech inspect` on FMI 3.0 FMUs and SSP systems, its filters; fmpy's validation cached by content."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile

import pytest
from repo_paths import REPO

COGMECH = [sys.executable, "-m", "cosim.cli"]


def inspect(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*COGMECH, "inspect", *map(str, args)], capture_output=True, text=True)


def row(lines: list[str], name: str) -> list[str]:
    return next(line.split() for line in lines if line.split()[:1] == [name])


def test_an_fmi3_fmu_shows_its_version_binaries_array_shapes_and_enumeration_items(pump_station_fmu):
    result = inspect(pump_station_fmu)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "FMI 3.0 CoSimulation" in lines[1]
    assert "  binaries: x86_64-linux; sources included" in lines
    assert row(lines, "flow")[:5] == ["flow", "output", "continuous", "Float64[3]", "m3/s"]
    assert row(lines, "nominal_flow")[3:8] == ["Float64[3]", "m3/s", "0.01", "0.02", "0.04"]
    assert row(lines, "mode")[:5] == ["mode", "input", "discrete", "Enumeration(PumpMode)", "2"]
    assert "  PumpMode: eco = 1, boost = 2" in lines
    assert "  canGetAndSetFMUState = True" in lines and "  hasEventMode = False" in lines
    assert "variables (15):" in lines and not any(line.startswith("warning") for line in lines)


def test_filters_keep_the_causalities_asked_for_and_the_names_matching(pump_station_fmu, drain_tank_fmu):
    lines = inspect(pump_station_fmu, "--inputs", "--parameters", "--match", "*_*").stdout.splitlines()
    shown = [
        line.split()[0] for line in lines[lines.index("variables (8 of 15 shown):") + 2 :] if line.startswith("  ")
    ]
    shown = shown[: shown.index("PumpMode:")] if "PumpMode:" in shown else shown
    assert shown == [
        "pumps_running",
        "emergency_stop",
        "suction_level",
        "fail_time",
        "nominal_flow",
        "time_constant",
        "eco_factor",
        "min_suction_level",
    ]
    lines = inspect(drain_tank_fmu, "--outputs").stdout.splitlines()
    assert any(line.startswith("variables (4 of ") for line in lines) and row(lines, "level")[1] == "output"


def test_a_missing_binary_for_this_platform_is_a_warning(tmp_path, drain_tank_fmu):
    windows_only = tmp_path / "windows_only.fmu"
    with zipfile.ZipFile(drain_tank_fmu) as source, zipfile.ZipFile(windows_only, "w") as target:
        for item in source.infolist():
            name = item.filename.replace("binaries/linux64/drain_tank.so", "binaries/win64/drain_tank.dll")
            target.writestr(name, source.read(item))
    lines = inspect(windows_only).stdout.splitlines()
    assert "  binaries: win64; sources included" in lines
    assert (
        "warning: no binary for this platform (linux64); the FMU cannot run here unless built from its sources" in lines
    )


@pytest.fixture
def pumped_tank(tmp_path, drain_tank_fmu, pump_station_fmu):
    system = shutil.copytree(REPO / "examples" / "ssp" / "pumped_tank", tmp_path / "pumped_tank")
    shutil.copy(drain_tank_fmu, system / "resources")
    shutil.copy(pump_station_fmu, system / "resources")
    return system


def test_an_ssp_shows_its_components_connections_values_and_free_ends(pumped_tank):
    result = inspect(pumped_tank / "SystemStructure.ssd")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "  SSP system 'pumped_tank', top-level system 'plant'" in lines
    assert row(lines, "tank")[:3] == ["tank", "FMI", "2.0"] and row(lines, "station.pumps")[:3] == [
        "station.pumps",
        "FMI",
        "3.0",
    ]
    assert (
        "  station.pumps.total_flow -> tank.inflow" in lines and "  tank.level -> station.pumps.suction_level" in lines
    )
    assert "  tank.initial_level = 0.3" in lines and "  station.pumps.mode = 'eco'" in lines
    free_inputs = lines.index("free inputs (9), not connected inside the system:")
    assert [line.split()[0] for line in lines[free_inputs + 1 : free_inputs + 5]] == [
        "tank.valve_setting",
        "tank.pump_on",
        "station.pumps.pumps_running",
        "station.pumps.emergency_stop",
    ]
    assert row(lines, "station.pumps.suction_margin") == ["station.pumps.suction_margin", "Float64", "m"]
    only_outputs = inspect(pumped_tank, "--outputs", "--match", "tank.*").stdout.splitlines()
    assert only_outputs[2:] == [
        "free outputs (3), not connected inside the system:",
        "  tank.outflow      Real m3/s",
        "  tank.steps_taken  Integer  (FMU output, no SSD connector)",
        "  tank.overflowing  Boolean  (FMU output, no SSD connector)",
    ]


def test_an_unsupported_ssp_is_refused_without_a_traceback(pumped_tank):
    ssd = pumped_tank / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('version="1.0" name="pumped_tank"', 'version="2.0" name="pumped_tank"'))
    result = inspect(pumped_tank)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "SSP version 2.0; this master reads SSP 1.0" in result.stderr


def test_validation_runs_once_per_fmu_content_and_not_when_the_cache_is_off(tmp_path, thermal_mass_fmu, monkeypatch):
    import fmpy.validation

    from cosim.fmi import validation_cache

    calls = []
    original = fmpy.validation.validate_fmu
    monkeypatch.setattr(fmpy.validation, "validate_fmu", lambda path: calls.append(path) or original(path))
    cache = tmp_path / "cache"
    first = validation_cache.validation_problems(thermal_mass_fmu, cache)
    again = validation_cache.validation_problems(thermal_mass_fmu, cache)
    assert first == again and any("InitialUnknowns" in p for p in first) and len(calls) == 1
    changed = shutil.copy(thermal_mass_fmu, tmp_path / "changed.fmu")
    with zipfile.ZipFile(changed, "a") as archive:
        archive.writestr("documentation/notes.txt", "another FMU file, the same model description")
    assert validation_cache.validation_problems(changed, cache) == first and len(calls) == 2
    validation_cache.validation_problems(thermal_mass_fmu, cache, use_cache=False)
    monkeypatch.setenv("COGMECH_CACHE", "off")
    assert validation_cache.cache_directory() is None
    validation_cache.validation_problems(thermal_mass_fmu)
    assert len(calls) == 4


def test_the_validation_warning_is_shown_once_and_without_a_python_source_line(thermal_mass_fmu):
    code = (
        "from cosim.fmi.model_description import read_model_description\n"
        f"read_model_description({str(thermal_mass_fmu)!r})\n"
        f"read_model_description({str(thermal_mass_fmu)!r})\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)}
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("FMUValidationWarning") == 1
    first = result.stderr.splitlines()[0]
    assert first.startswith(f"{thermal_mass_fmu}!modelDescription.xml:") and "fmpy validation reports" in first
    assert "warn" not in result.stderr and "read_model_description(" not in result.stderr
