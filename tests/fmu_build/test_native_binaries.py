"""The FMUs outside Python: a plain C program dlopens their binaries, and `fmpy compile`
rebuilds a working binary from the shipped sources alone."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmu_rebuild import rebuilt_from_sources
from fmu_slave import open_fmu
from repo_paths import TESTS

from fmu_build.package import fmi2_headers_dir
from fmu_build.rom import NewmarkState, simulate_window


def _close(actual, reference, relative=1e-10):
    actual, reference = np.asarray(actual), np.asarray(reference)
    scale = np.abs(reference).max(axis=0)
    assert np.all(scale > 0)
    assert (np.abs(actual - reference) / scale).max() <= relative


@pytest.fixture(scope="module")
def loader(tmp_path_factory):
    """tests/c/fmu_loader.c, compiled with gcc against the standard's FMI 2.0 headers (fmpy's c-code)."""
    program = tmp_path_factory.mktemp("loader") / "fmu_loader"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-I",
            str(fmi2_headers_dir()),
            str(TESTS / "c" / "fmu_loader.c"),
            "-o",
            str(program),
            "-ldl",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return program


def _library(fmu: Path, into: Path) -> tuple[Path, object]:
    md = read_model_description(fmu)
    identifier = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as archive:
        archive.extract(f"binaries/linux64/{identifier}.so", into)
    return into / "binaries" / "linux64" / f"{identifier}.so", md


def _run(loader, library, md, step, n_steps, reals=(), integers=(), outputs=()):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(loader), str(library), md.guid, repr(step), str(n_steps)]
    for name, value in reals:
        args += ["r", str(vr[name]), repr(float(value))]
    for name, value in integers:
        args += ["i", str(vr[name]), str(int(value))]
    args += ["--", *(str(vr[name]) for name in outputs)]
    result = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    table = np.loadtxt(result.stdout.splitlines(), ndmin=2)
    return table[:, 0], table[:, 1:]


def test_c_program_steps_the_beam_like_the_reference(loader, beam_fmu, beam_rom, tmp_path):
    library, md = _library(beam_fmu, tmp_path)
    names = [c.name for c in beam_rom.outputs]
    for support, position in [(0, 0.95), (1, 0.35), (2, 0.05)]:
        _, outputs = _run(
            loader,
            library,
            md,
            0.1,
            3,
            reals=[("mass_position", position)],
            integers=[("support", support)],
            outputs=names,
        )
        _close(outputs, np.tile(beam_rom.response(support, position), (3, 1)))


def test_c_program_steps_the_frame_like_the_reference(loader, frame_fmu, frame_rom, tmp_path):
    library, md = _library(frame_fmu, tmp_path)
    names = [c.name for c in frame_rom.outputs]
    amplitudes = np.array([0.0, 981.0, 0.0])
    times, outputs = _run(
        loader, library, md, 0.01, 100, reals=[("k_c", 0.8), ("k_b", 1.2), ("q_D", 981.0)], outputs=names
    )
    reference, _ = simulate_window(frame_rom, NewmarkState.at_rest(frame_rom.n_modes), 0.01, 100, 0.8, 1.2, amplitudes)
    np.testing.assert_allclose(times, 0.01 * np.arange(1, 101), rtol=1e-12)
    _close(outputs, reference)


@pytest.mark.slow
@pytest.mark.parametrize("fixture", ["beam_fmu", "frame_fmu"])
def test_fmpy_compile_rebuilds_a_working_binary_from_the_sources(request, fixture, tmp_path):
    original = request.getfixturevalue(fixture)
    rebuilt = rebuilt_from_sources(original, tmp_path / original.name)
    identifier = read_model_description(rebuilt).coSimulation.modelIdentifier
    assert f"binaries/linux64/{identifier}.so" in zipfile.ZipFile(rebuilt).namelist()

    # the rebuilt FMU computes what the original does
    def run(path, directory):
        fmu = open_fmu(path, directory)
        names = [v.name for v in fmu.model_description.modelVariables if v.causality == "output"]
        inputs = {"mass_position": 0.7, "support": 2} if "support" in fmu.vr else {"k_c": 1.1, "q_R": 2943.0}
        fmu.set(**inputs)
        rows = []
        for k in range(20):
            fmu.slave.doStep(0.01 * k, 0.01)
            rows.append(fmu.get(names))
        return np.array(rows)

    shutil.rmtree(tmp_path / "a", ignore_errors=True)
    _close(run(rebuilt, tmp_path / "a"), run(original, tmp_path / "b"))


@pytest.mark.parametrize("fixture", ["beam_fmu", "frame_fmu"])
def test_fmpy_simulate_runs_the_default_experiment(request, fixture):
    """fmpy's own master (simulate_fmu) with the FMU's DefaultExperiment, as another importer would."""
    from fmpy import simulate_fmu

    path = request.getfixturevalue(fixture)
    md = read_model_description(path)
    if fixture == "beam_fmu":
        rom = request.getfixturevalue("beam_rom")
        result = simulate_fmu(path, start_values={"mass_position": 0.65, "support": 2})
        expected = np.tile(rom.response(2, 0.65), (len(result), 1))
    else:
        rom = request.getfixturevalue("frame_rom")
        result = simulate_fmu(path, start_values={"q_R": 2943.0, "k_b": 0.9})
        samples, _ = simulate_window(
            rom, NewmarkState.at_rest(rom.n_modes), 0.01, 100, 1.0, 0.9, np.array([0.0, 0.0, 2943.0])
        )
        expected = np.vstack([np.zeros((1, len(rom.outputs))), samples])  # t = 0: equilibrium at rest, no load
    step = float(md.defaultExperiment.stepSize)
    np.testing.assert_allclose(result["time"], step * np.arange(len(result)), atol=1e-12)
    actual = np.column_stack([result[c.name] for c in rom.outputs])
    assert actual.shape == expected.shape
    scale = np.abs(expected).max(axis=0)
    assert (np.abs(actual - expected) / scale).max() <= 1e-10
