"""The FMUs are valid FMI 2.0 Co-Simulation FMUs and declare what they implement."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from dataclasses import replace

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu_build.codegen import generate_model_data
from fmu_build.package import source_files

FIXTURES = ["beam_fmu", "frame_fmu"]


@pytest.mark.parametrize("fixture", FIXTURES)
def test_fmpy_validation_reports_no_problems(request, fixture):
    assert validate_fmu(str(request.getfixturevalue(fixture))) == []


@pytest.mark.parametrize("fixture", FIXTURES)
def test_fmpy_validate_command_reports_no_problems(request, fixture):
    result = subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "validate", str(request.getfixturevalue(fixture))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and "No problems found" in result.stdout, result.stdout + result.stderr


@pytest.mark.parametrize("fixture", FIXTURES)
def test_capabilities_and_contents_are_declared(request, fixture):
    path = request.getfixturevalue(fixture)
    md = read_model_description(path)
    cs = md.coSimulation
    assert (cs.canGetAndSetFMUstate, cs.canSerializeFMUstate, cs.canHandleVariableCommunicationStepSize) == (
        True,
        True,
        True,
    )
    assert not cs.canBeInstantiatedOnlyOncePerProcess and not cs.needsExecutionTool
    assert md.modelExchange is None
    files = zipfile.ZipFile(path).namelist()
    assert f"binaries/linux64/{cs.modelIdentifier}.so" in files
    shipped = {f.removeprefix("sources/") for f in files if f.startswith("sources/") and f.endswith(".c")}
    assert set(md.buildConfigurations[0].sourceFileSets[0].sourceFiles) == shipped == set(source_files())
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"


def test_beam_variables_match_the_rom(beam_fmu, beam_rom):
    md = read_model_description(beam_fmu)
    variables = {v.name: v for v in md.modelVariables}
    position = variables["mass_position"]
    assert (position.causality, position.unit) == ("input", "m")
    assert (float(position.min), float(position.max)) == beam_rom.position_range
    support = variables["support"]
    assert (support.type, support.causality, int(support.min), int(support.max)) == ("Integer", "input", 0, 2)
    for k, name in enumerate(beam_rom.supports):
        assert f"{k} {name}" in support.description
    assert variables["mass"].unit == "kg" and float(variables["mass"].start) == beam_rom.mass
    gravity = variables["gravity"]
    assert (gravity.causality, gravity.variability, gravity.unit) == ("parameter", "fixed", "m/s2")
    assert (float(gravity.start), float(gravity.min)) == (9.81, 0.0) and gravity.max is None
    assert "self-weight" in gravity.description
    assert variables["load_gravity"].variability == "constant"  # the patch's mass-to-force factor
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [(v.name, v.unit, v.description) for v in outputs] == [
        (c.name, c.unit, c.description) for c in beam_rom.outputs
    ]


def test_frame_variables_match_the_rom(frame_fmu, frame_rom):
    md = read_model_description(frame_fmu)
    variables = {v.name: v for v in md.modelVariables}
    for name in ("k_c", "k_b"):
        assert (float(variables[name].min), float(variables[name].max)) == frame_rom.stiffness_range
    for name in frame_rom.loads:
        assert (variables[name].causality, variables[name].unit) == ("input", "N")
    assert float(variables["load_frequency"].start) == frame_rom.load_frequency == 10.0
    assert variables["load_frequency"].unit == "Hz"
    assert float(variables["integration_step"].start) == frame_rom.integration_step
    assert float(md.defaultExperiment.stepSize) == 0.01
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [(v.name, v.unit) for v in outputs] == [(c.name, c.unit) for c in frame_rom.outputs]


def test_guid_is_a_hash_of_the_model_data(synthetic_frame):
    rom, path = synthetic_frame
    guid = read_model_description(path).guid
    assert generate_model_data(rom, "portal_frame").guid == guid  # reproducible
    nudged = rom.stiffness_beam.copy()
    nudged[0, 0] = np.nextafter(nudged[0, 0], np.inf)  # one ulp of one entry
    assert generate_model_data(replace(rom, stiffness_beam=nudged), "portal_frame").guid != guid
