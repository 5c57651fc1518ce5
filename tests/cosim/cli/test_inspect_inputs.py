"""`cogmech inspect` on inputs a new user hands it: no internal error, nothing misleading.

Every input is generated here from the example SSP and the hand-written foreign FMUs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from repo_paths import REPO

COGMECH = [sys.executable, "-m", "cosim.cli"]


def inspect(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([*COGMECH, "inspect", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.fixture
def pumped_tank(tmp_path, drain_tank_fmu, pump_station_fmu) -> Path:
    system = shutil.copytree(REPO / "examples" / "ssp" / "pumped_tank", tmp_path / "pumped_tank")
    shutil.copy(drain_tank_fmu, system / "resources")
    shutil.copy(pump_station_fmu, system / "resources")
    return system


def zipped(directory: Path, name: str = "demo.ssp", extra=()) -> Path:
    ssp = directory.parent / name
    with zipfile.ZipFile(ssp, "w") as archive:
        for path in sorted(directory.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(directory).as_posix())
        for info, data in extra:
            archive.writestr(info, data)
    return ssp


def edited(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_output_into_a_closed_pipe_ends_quietly(pump_station_fmu):
    # `cogmech inspect FMU | head -1`: the reader leaves early. It leaves before the first line
    # here: after one line the whole listing may already sit in the pipe's buffer, and then
    # nothing breaks (exit 0, as for `cat FILE | head -1`)
    inspect_ = subprocess.Popen(
        [*COGMECH, "inspect", str(pump_station_fmu)], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert inspect_.stdout is not None
    inspect_.stdout.close()
    _, stderr = inspect_.communicate(timeout=120)
    assert inspect_.returncode == 141 and stderr == b""


def test_an_ssv_of_ssp_2_0_is_refused_naming_the_file_and_what_is_read(pumped_tank):
    # SSP 2.0 names Real ssv:Float64: the SSP 1.0 schema check fails (fmpy says "SystemStructure.ssd")
    pumps = pumped_tank / "resources" / "pumps.ssv"
    edited(pumps, 'version="1.0" name="pumps"', 'version="2.0" name="pumps"')
    edited(pumps, '<ssv:Real value="0.25"/>', '<ssv:Float64 value="0.25"/>')
    result = inspect(pumped_tank)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"cogmech inspect: {pumps}: parameter set 'pumps' (line 3) is SSP 2.0; this master reads SSP 1.0 parameter sets"
    ]


def test_an_ssv_that_fails_the_schema_or_is_not_xml_is_named_in_one_line(pumped_tank):
    tank = pumped_tank / "resources" / "tank.ssv"
    original = tank.read_text()
    edited(tank, '<ssv:Real value="0.8" unit="m2"/>', '<ssv:Float64 value="0.8"/>')
    result = inspect(pumped_tank)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"{tank}: not a valid SSP 1.0 parameter set: ERROR (line 5" in result.stderr
    assert "SystemStructure.ssd" not in result.stderr
    tank.write_text(original[: len(original) // 2])  # cut off mid-element
    result = inspect(pumped_tank)
    assert result.returncode == 2 and f"{tank}: not well-formed XML" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_system_of_systems_without_components_is_described(tmp_path):
    system = tmp_path / "empty"
    system.mkdir()
    (system / "SystemStructure.ssd").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'version="1.0" name="empty"><ssd:System name="top"><ssd:Elements><ssd:System name="inner"/>'
        "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>\n"
    )
    result = inspect(system)
    assert result.returncode == 0, result.stderr
    assert "components (0), named as the experiment names their instances:" in result.stdout.splitlines()


def _only_scheduled_execution(source: Path, target: Path) -> Path:
    """pump_station as the Reference FMU Clocks.fmu declares itself: ScheduledExecution, no CoSimulation."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for entry in old.infolist():
            data = old.read(entry)
            if entry.filename == "modelDescription.xml":
                data = data.replace(b"<CoSimulation", b"<ScheduledExecution")
            new.writestr(entry, data)
    return target


def test_fmi3_interfaces_are_named_as_the_standard_names_them(tmp_path, pump_station_fmu):
    clocks = _only_scheduled_execution(pump_station_fmu, tmp_path / "Clocks.fmu")
    result = inspect(clocks)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[1].startswith("  model 'pump_station', FMI 3.0 ScheduledExecution, generated by")
    assert (
        "warning: this master drives CoSimulation only; this FMU declares ScheduledExecution, so it cannot be run "
        "here (re-export it with a CoSimulation interface)"
    ) in lines
    assert "no interface" not in result.stdout and "variables (15):" in lines
    assert "FMI 3.0 CoSimulation, generated by" in inspect(pump_station_fmu).stdout


def test_fmu_inputs_and_outputs_without_an_ssd_connector_are_listed_as_free(pumped_tank):
    lines = inspect(pumped_tank, "--inputs", "--match", "station.*").stdout.splitlines()
    # pump_station's inputs (tests/foreign/pump_station.xml): the SSD declares connectors for three of five
    assert lines[2:] == [
        "free inputs (4), not connected inside the system:",
        "  station.pumps.pumps_running   Int32",
        "  station.pumps.emergency_stop  Boolean",
        "  station.pumps.mode            Enumeration  (FMU input, no SSD connector)",
        "  station.pumps.fail_time       Float64 s  (FMU input, no SSD connector)",
    ]
    outputs = inspect(pumped_tank, "--outputs", "--match", "station.*").stdout.splitlines()
    flow = next(line.split() for line in outputs if line.split()[:1] == ["station.pumps.flow"])
    assert flow[1:] == ["Float64[3]", "m3/s", "(FMU", "output,", "no", "SSD", "connector)"]


def test_messages_name_files_inside_an_ssp_by_their_place_in_it(pumped_tank, tmp_path):
    # a component whose FMU is not one: the message names demo.ssp!resources/..., not a temporary file
    broken = pumped_tank / "resources" / "drain_tank.fmu"
    broken.write_text("not a zip archive")
    ssp = zipped(pumped_tank)
    shutil.rmtree(pumped_tank)
    result = inspect(ssp.name, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith(
        "cogmech inspect: demo.ssp: component 'tank': demo.ssp!resources/drain_tank.fmu: not a readable FMU"
    )
    assert "/tmp" not in result.stderr.replace(str(tmp_path), "")


def test_a_component_whose_fmu_is_missing_is_named_in_one_line(pumped_tank):
    (pumped_tank / "resources" / "drain_tank.fmu").unlink()
    result = inspect(pumped_tank)
    assert result.returncode == 2, result.stderr
    assert result.stderr == (
        f"cogmech inspect: {pumped_tank}: component 'tank': {pumped_tank}/resources/drain_tank.fmu: no such FMU\n"
    )


def test_an_experiment_file_is_pointed_to_run(tmp_path):
    result = inspect(tmp_path / "tank.toml")
    assert result.returncode == 2 and "an experiment file; inspect takes an FMU (.fmu) or an SSP" in result.stderr


def test_a_valid_ssp_names_its_components_inside_the_archive(pumped_tank, tmp_path):
    ssp = zipped(pumped_tank)
    result = inspect(ssp.name, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "  tank           FMI 2.0  'drain_tank'  demo.ssp!resources/drain_tank.fmu" in result.stdout.splitlines()


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("../planted", "demo.ssp: entry '../planted' leads outside the SSP ('..'); refused"),
        ("/planted", "demo.ssp: entry '/planted' has an absolute path; refused"),
        ("resources/link", "demo.ssp: entry 'resources/link' is a symbolic link; refused"),
    ],
)
def test_an_ssp_archive_with_unsafe_entries_is_refused_as_an_ssp(pumped_tank, tmp_path, entry, message):
    import stat

    info = zipfile.ZipInfo(entry)
    info.external_attr = ((stat.S_IFLNK | 0o777) if entry.endswith("link") else (stat.S_IFREG | 0o644)) << 16
    zipped(pumped_tank, extra=[(info, b"/etc/passwd")])
    result = inspect("demo.ssp", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == f"cogmech inspect: {message}"
    assert not (tmp_path.parent / "planted").exists() and not Path("/planted").exists()


def test_a_large_fmu_validated_for_the_first_time_is_announced(tmp_path, pump_station_fmu):
    import os

    from cosim.fmi import model_description

    large = tmp_path / "large.fmu"
    with zipfile.ZipFile(pump_station_fmu) as old, zipfile.ZipFile(large, "w") as new:
        for entry in old.infolist():
            new.writestr(entry, old.read(entry))
        new.writestr("resources/table.bin", os.urandom(model_description.LONG_VALIDATION_BYTES + 1))
    env = {**os.environ, "COGMECH_CACHE": str(tmp_path / "cache")}
    run = lambda: subprocess.run([*COGMECH, "inspect", str(large)], capture_output=True, text=True, env=env)  # noqa: E731
    first, again = run(), run()
    assert first.returncode == 0, first.stderr
    assert first.stderr.startswith(f"cogmech: validating {large} (8 MiB) with fmpy; this takes a while once")
    assert again.stderr == ""  # cached
