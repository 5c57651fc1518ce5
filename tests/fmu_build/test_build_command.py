"""`cogmech build` writes the FMU, its validation report and its ROM, and says how it went."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmu_build.rom import StaticModalROM


@pytest.mark.slow
def test_build_command_writes_fmu_report_and_rom(tmp_path):
    cogmech = Path(sys.executable).with_name("cogmech")
    result = subprocess.run(
        [str(cogmech), "build", "beam", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stdout + result.stderr
    fmu = tmp_path / "pinball_beam.fmu"
    report = json.loads((tmp_path / "pinball_beam.validation.json").read_text())
    rom = StaticModalROM.load(tmp_path / "pinball_beam.rom.npz")
    assert report["passed"] is True
    assert report["n_modes"] == rom.n_modes
    assert report["guid"] == read_model_description(fmu).guid
    seconds = report["build_seconds"]
    assert 0 < seconds["fmu"] < seconds["total"]
    assert f"modes: {rom.n_modes}" in result.stdout and "validation: passed" in result.stdout
    assert "FOM: 1260 DOFs, Lagrange degree 1" in result.stdout
    assert "gravity 9.81 m/s2 (with the self-weight)" in result.stdout
    assert set(report["max_relative_error_per_gravity"]) == {"0", "9.81"}


def test_build_help_does_not_import_dolfinx_and_offers_the_element_degree():
    code = (
        "import sys; from cosim.cli import main\n"
        "try:\n    main(['build', '--help'])\nexcept SystemExit:\n    pass\n"
        "assert 'dolfinx' not in sys.modules, 'cogmech build --help imported dolfinx'"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "--degree {1,2}" in result.stdout
