"""Sensor noise inside the structure FMUs (runtime/sensor_noise.c, docs/fmu.md "Sensor noise").

The parameters `sensor_noise` (level) and `sensor_noise_seed`: off at their start values,
the outputs exactly those of the FMU without them (benchmarks/fmu_equivalence.py compares
builds); on, every output at every communication step is y + level |y| z with z standard
normal, drawn by a counter-based generator from (seed, output, sample). The draws are
checked against a Python implementation of the generator written from its definition
(splitmix64's finaliser and Box-Muller), and the law against the normal distribution.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_slave import open_fmu

MASK = (1 << 64) - 1


def _mix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & MASK
    return x ^ (x >> 31)


def reference_draw(seed: int, channel: int, sample: int) -> float:
    """z(seed, channel, sample) as sensor_noise.h defines it."""
    key = _mix64(_mix64(_mix64(seed & MASK) ^ channel) ^ sample)
    u1 = ((_mix64(key) >> 11) + 1.0) * 2.0**-53
    u2 = (_mix64(key ^ 0x5851F42D4C957F2D) >> 11) * 2.0**-53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2 * math.pi * u2)


def _outputs(fmu) -> list[str]:
    return [v.name for v in fmu.model_description.modelVariables if v.causality == "output"]


def _beam_samples(path, folder, n_steps: int, **start) -> np.ndarray:
    fmu = open_fmu(path, folder, mass_position=0.65, support=2, **start)
    names = _outputs(fmu)
    rows = [fmu.get(names)]
    for k in range(n_steps):
        fmu.slave.doStep(0.1 * k, 0.1)
        rows.append(fmu.get(names))
    return np.array(rows)


def test_noise_is_off_by_default_and_at_level_zero(beam_fmu, tmp_path):
    clean = _beam_samples(beam_fmu, tmp_path / "a", 20)
    assert np.all(clean == clean[0])  # a static response: every sample the same
    at_zero = _beam_samples(beam_fmu, tmp_path / "b", 20, sensor_noise=0.0, sensor_noise_seed=9)
    np.testing.assert_array_equal(at_zero.view(np.uint64), clean.view(np.uint64))


def test_the_beams_noise_is_the_generators_draw_times_level_times_the_response(beam_fmu, tmp_path):
    clean = _beam_samples(beam_fmu, tmp_path / "a", 0)[0]
    noisy = _beam_samples(beam_fmu, tmp_path / "b", 30, sensor_noise=0.05, sensor_noise_seed=7)
    expected = np.array([[y + 0.05 * abs(y) * reference_draw(7, j, k) for j, y in enumerate(clean)] for k in range(31)])
    np.testing.assert_allclose(noisy, expected, rtol=1e-15, atol=0)


def test_the_noise_follows_the_masters_law_for_a_static_window(beam_fmu, tmp_path):
    """std = level x RMS over the window = level x |y| for the beam: z is standard normal,
    independent between outputs and samples."""
    from scipy import stats

    clean = _beam_samples(beam_fmu, tmp_path / "a", 0)[0]
    noisy = _beam_samples(beam_fmu, tmp_path / "b", 3000, sensor_noise=0.1, sensor_noise_seed=3)
    z = (noisy - clean) / (0.1 * np.abs(clean))
    assert abs(z.mean()) < 4 / math.sqrt(z.size)
    assert abs(z.std() - 1) < 0.02
    assert stats.kstest(z.ravel(), "norm").pvalue > 1e-3
    correlation = np.corrcoef(z.T)
    assert np.abs(correlation[~np.eye(len(clean), dtype=bool)]).max() < 0.1  # between outputs
    assert abs(np.corrcoef(z[:-1, 0], z[1:, 0])[0, 1]) < 0.1  # between samples


def test_seeds_give_other_noise_and_the_same_seed_the_same(beam_fmu, tmp_path):
    a = _beam_samples(beam_fmu, tmp_path / "a", 10, sensor_noise=0.05, sensor_noise_seed=1)
    b = _beam_samples(beam_fmu, tmp_path / "b", 10, sensor_noise=0.05, sensor_noise_seed=1)
    c = _beam_samples(beam_fmu, tmp_path / "c", 10, sensor_noise=0.05, sensor_noise_seed=2)
    np.testing.assert_array_equal(a, b)
    assert not np.any(a == c)


def test_a_set_between_steps_keeps_the_samples_draw(beam_fmu, tmp_path):
    fmu = open_fmu(beam_fmu, tmp_path / "a", mass_position=0.65, support=2, sensor_noise=0.05, sensor_noise_seed=4)
    names = _outputs(fmu)
    for k in range(3):
        fmu.slave.doStep(0.1 * k, 0.1)
    fmu.set(mass_position=0.25)
    moved = np.array(fmu.get(names))
    clean = open_fmu(beam_fmu, tmp_path / "b", mass_position=0.25, support=2).get(names)
    expected = [y + 0.05 * abs(y) * reference_draw(4, j, 3) for j, y in enumerate(clean)]
    np.testing.assert_allclose(moved, expected, rtol=1e-15, atol=0)


def test_the_frames_noise_is_per_sample_and_a_state_restores_it(frame_fmu, tmp_path):
    clean = open_fmu(frame_fmu, tmp_path / "a", q_D=981.0)
    noisy = open_fmu(frame_fmu, tmp_path / "b", q_D=981.0, sensor_noise=0.05, sensor_noise_seed=11)
    names = _outputs(clean)
    rows = []
    for k in range(40):
        for fmu in (clean, noisy):
            fmu.slave.doStep(0.01 * k, 0.01)
        y = np.array(clean.get(names))
        rows.append(y)
        expected = [v + 0.05 * abs(v) * reference_draw(11, j, k + 1) for j, v in enumerate(y)]
        np.testing.assert_allclose(noisy.get(names), expected, rtol=1e-14, atol=0)
    state = noisy.slave.getFMUstate()
    after = []
    for k in range(40, 50):
        noisy.slave.doStep(0.01 * k, 0.01)
        after.append(noisy.get(names))
    noisy.slave.setFMUstate(state)
    for k in range(40, 50):
        noisy.slave.doStep(0.01 * k, 0.01)
        assert noisy.get(names) == after[k - 40]


@pytest.mark.parametrize("structure", ["beam", "frame"])
def test_the_fmi3_fmus_noise_is_the_fmi2_fmus(beam_rom, frame_rom, structure, tmp_path):
    from benchmarks.fmu_equivalence import Driven
    from fmu_build.package import build_fmu

    rom = beam_rom if structure == "beam" else frame_rom
    identifier = "pinball_beam" if structure == "beam" else "portal_frame"
    rows = {}
    for version in (2, 3):
        path = build_fmu(rom, identifier, tmp_path / str(version), fmi_version=version)
        fmu = Driven(path, str(tmp_path / f"u{version}"), {"sensor_noise": 0.05})
        rows[version] = []
        for _ in range(50):
            fmu.step(0.01)
            rows[version].append(fmu.read())
    np.testing.assert_array_equal(np.array(rows[3]).view(np.uint64), np.array(rows[2]).view(np.uint64))
