"""The FMUs, stepped through fmpy's FMU2Slave, compute what the ROM's Python reference does.

Reference: fmu_build/rom.py (StaticModalROM.response, newmark_step), to 1e-10 relative
(relative to the largest magnitude of each channel over the run); plus checks against
physics that the code under test does not contain: Euler-Bernoulli beam theory, linear
scaling in load and 1/E, and the harmonic steady state of the damped modal system.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmu_slave import open_fmu
from synthetic_roms import AREA, RHO, midspan_deflection, self_weight_deflection_and_strain

from fmu_build.rom import GRAVITY, NewmarkState, newmark_step

RELATIVE = 1e-10


def assert_matches(actual, reference):
    actual, reference = np.asarray(actual), np.asarray(reference)
    scale = np.abs(reference).max(axis=0)  # per channel, over the run
    assert np.all(scale > 0), "a reference channel is identically zero: the comparison would be vacuous"
    error = np.abs(actual - reference) / scale
    assert error.max() <= RELATIVE, (
        f"largest relative difference {error.max():.3e} at {np.unravel_index(error.argmax(), error.shape)}"
    )


def _rom_and_fmu(request, structure: str):
    """(ROM, FMU path) of the synthetic ROM or of the project's DOLFINx-built one."""
    if request.param == "synthetic":
        return request.getfixturevalue(f"synthetic_{structure}")
    return request.getfixturevalue(f"{structure}_rom"), request.getfixturevalue(f"{structure}_fmu")


@pytest.fixture(params=["synthetic", "project"])
def beam(request, tmp_path):
    rom, path = _rom_and_fmu(request, "beam")
    return rom, open_fmu(path, tmp_path)


@pytest.fixture(params=["synthetic", "project"])
def frame(request, tmp_path):
    rom, path = _rom_and_fmu(request, "frame")
    return rom, path, tmp_path


def test_beam_outputs_equal_the_reference_for_every_support_and_position(beam):
    rom, fmu = beam
    names = [c.name for c in rom.outputs]
    rng = np.random.default_rng(1)
    positions = np.concatenate(
        [np.round(np.arange(0.05, 0.951, 0.1), 12), rng.uniform(*rom.position_range, 7), rom.position_range]
    )
    actual, reference, t = [], [], 0.0
    for support in range(len(rom.supports)):
        for k, x in enumerate(positions):
            step = (0.1, 0.05, 0.3, 1e-3)[k % 4]  # any positive communication step
            fmu.set(support=support, mass_position=x)
            fmu.slave.doStep(t, step)
            t += step
            actual.append(fmu.get(names))
            reference.append(rom.response(support, x))
    assert_matches(actual, reference)


def test_beam_outputs_follow_a_change_of_input_before_the_step(beam):
    rom, fmu = beam
    names = [c.name for c in rom.outputs]
    fmu.set(support=1, mass_position=0.3)
    assert_matches([fmu.get(names)], [rom.response(1, 0.3)])


def test_beam_response_is_linear_in_the_mass_and_inverse_in_young_modulus(beam):
    rom, fmu = beam
    names = [c.name for c in rom.outputs]
    E0 = fmu.slave.getReal([fmu.vr["young_modulus"]])[0]
    fmu.set(support=0, mass_position=0.45, mass=2.5, young_modulus=2 * E0)
    patch, self_weight = rom.response(0, 0.45, mass=1.0, gravity=0.0), rom.response(0, 0.45, mass=0.0)
    assert_matches([fmu.get(names)], [(2.5 * patch + self_weight) / 2])


@pytest.mark.parametrize("gravity", [0.0, GRAVITY, 3.71])
def test_beam_response_is_the_patch_plus_gravity_times_the_self_weight(request, tmp_path, gravity):
    rom, path = request.getfixturevalue("beam_rom"), request.getfixturevalue("beam_fmu")
    names = [c.name for c in rom.outputs]
    fmu = open_fmu(path, tmp_path, gravity=gravity)
    for support, x in [(0, 0.95), (1, 0.35), (2, 0.05)]:
        fmu.set(support=support, mass_position=x)
        patch = rom.response(support, x, gravity=0.0)
        assert_matches([fmu.get(names)], [patch + gravity * rom.self_weight_response[support]])


def test_project_beam_at_zero_gravity_computes_exactly_what_a_weightless_beam_does(beam_fmu, beam_rom, tmp_path):
    """gravity = 0 gives bit for bit the patch-only outputs: an FMU of the same ROM without self-weight data."""
    from dataclasses import replace

    from fmu_build.package import build_fmu

    weightless = replace(beam_rom, self_weight_response=np.zeros_like(beam_rom.self_weight_response))
    patch_only = open_fmu(build_fmu(weightless, "pinball_beam", tmp_path / "weightless"), tmp_path / "a")
    switched_off = open_fmu(beam_fmu, tmp_path / "b", gravity=0.0)
    names = [c.name for c in beam_rom.outputs]
    for support in range(3):
        for x in np.linspace(0.05, 0.95, 13):
            for fmu in (patch_only, switched_off):
                fmu.set(support=support, mass_position=x)
            a, b = np.array(patch_only.get(names)), np.array(switched_off.get(names))
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), (support, x)


def test_synthetic_beam_midspan_deflection_matches_euler_bernoulli(synthetic_beam, tmp_path):
    rom, path = synthetic_beam
    patch = midspan_deflection(rom.mass * GRAVITY, rom.patch_length)
    self_weight, _ = self_weight_deflection_and_strain(np.array([0.5]), RHO * AREA * GRAVITY)
    fmu = open_fmu(path, tmp_path / "weightless", support=0, mass_position=0.5, gravity=0.0)
    assert fmu.get(["displacement_2"])[0] == pytest.approx(patch, rel=1e-4)  # sensor at x = 0.5 m
    fmu = open_fmu(path, tmp_path / "weighing", support=0, mass_position=0.5)  # default gravity 9.81 m/s^2
    assert fmu.get(["displacement_2"])[0] == pytest.approx(patch + self_weight[0], rel=1e-4)


def _reference_run(rom, schedule):
    """Outputs after each (step, k_c, k_b, amplitudes) of ``schedule``, with rom.newmark_step."""
    state = NewmarkState.at_rest(rom.n_modes)
    outputs = []
    for step, k_c, k_b, amplitudes in schedule:
        state = newmark_step(rom, state, step, k_c, k_b, np.asarray(amplitudes))
        outputs.append(rom.output_matrix @ state.a)
    return np.array(outputs)


def _fmu_run(fmu, rom, schedule):
    names = [c.name for c in rom.outputs]
    outputs, t = [], 0.0
    for step, k_c, k_b, amplitudes in schedule:
        fmu.set(k_c=k_c, k_b=k_b, **dict(zip(rom.loads, amplitudes)))
        fmu.slave.doStep(t, step)
        t += step
        outputs.append(fmu.get(names))
    return np.array(outputs)


def _schedule(rom, seed=2):
    """Two windows of steps of 1, 2 and 5 sub-steps with changes of stiffness and loads between them."""
    rng = np.random.default_rng(seed)
    h = rom.integration_step
    lo, hi = rom.stiffness_range
    schedule, k_c, k_b = [], 1.0, 1.0
    amplitudes = np.array([981.0, 0.0, 0.0][: len(rom.loads)])
    for k in range(150):
        if k % 25 == 0:
            k_c, k_b = rng.uniform(lo, hi, 2)
            amplitudes = rng.uniform(0, 3000, len(rom.loads)) * (rng.random(len(rom.loads)) < 0.6)
        schedule.append(((1, 2, 5, 10)[k % 4] * h, k_c, k_b, amplitudes.copy()))
    return schedule


def test_frame_outputs_equal_newmark_reference_with_input_changes_and_variable_steps(frame):
    rom, path, tmp_path = frame
    schedule = _schedule(rom)
    fmu = open_fmu(path, tmp_path)
    assert_matches(_fmu_run(fmu, rom, schedule), _reference_run(rom, schedule))


def test_frame_fixed_parameters_are_honoured(synthetic_frame, tmp_path):
    from dataclasses import replace

    rom, path = synthetic_frame
    changed = replace(
        rom,
        load_frequency=7.5,
        integration_step=5e-4,
        rayleigh_alpha=2 * rom.rayleigh_alpha,
        rayleigh_beta=0.5 * rom.rayleigh_beta,
    )
    fmu = open_fmu(
        path,
        tmp_path,
        load_frequency=7.5,
        integration_step=5e-4,
        rayleigh_alpha=changed.rayleigh_alpha,
        rayleigh_beta=changed.rayleigh_beta,
    )
    schedule = [(0.01, 0.9, 1.1, (500.0, 200.0, 0.0))] * 30
    assert_matches(_fmu_run(fmu, changed, schedule), _reference_run(changed, schedule))


def test_frame_reaches_the_analytic_harmonic_steady_state(synthetic_frame, tmp_path):
    """After the transient, the acceleration amplitude is |S H(i w) b| w^2 q, H = (K - w^2 I + i w C)^-1."""
    rom, path = synthetic_frame
    q = 981.0
    fmu = open_fmu(path, tmp_path, q_L=q)
    omega = 2 * np.pi * rom.load_frequency
    K, C = rom.stiffness(1, 1), rom.damping(1, 1)
    transfer = np.linalg.solve(K - omega**2 * np.eye(rom.n_modes) + 1j * omega * C, rom.load_shapes[0])
    amplitude = np.abs(rom.output_matrix @ transfer) * omega**2 * q
    # the slowest free mode decays as exp(-zeta omega_1 t): after 8 s it is below 1e-4 of its start
    decay = np.min(np.real(np.linalg.eigvals(C)) / 2)  # a lower bound on zeta_i omega_i
    assert np.exp(-decay * 8.0) < 1e-3
    names = [c.name for c in rom.outputs]
    t, samples = 0.0, []
    for k in range(900):
        fmu.slave.doStep(t, 0.01)
        t += 0.01
        if k >= 800:  # the last second: ten load periods at 100 Hz
            samples.append(fmu.get(names))
    # amplitude of the 10 Hz component over exactly ten periods (sin and cos are orthogonal there)
    phase = omega * 0.01 * np.arange(801, 901)
    samples = np.array(samples)
    measured = np.hypot(
        2 * np.mean(samples * np.sin(phase)[:, None], axis=0), 2 * np.mean(samples * np.cos(phase)[:, None], axis=0)
    )
    # Newmark's average acceleration rule shifts the response by ~(omega h)^2 / 12 = 3e-4 at h = 1 ms
    np.testing.assert_allclose(measured, amplitude, rtol=5e-3)


def test_instances_in_one_process_are_independent(synthetic_frame, tmp_path):
    """canBeInstantiatedOnlyOncePerProcess is false: interleaved instances do not share state."""
    rom, path = synthetic_frame
    first = open_fmu(path, tmp_path / "a")
    second = open_fmu(path, tmp_path / "b")
    schedule_first = [(0.01, 0.8, 1.2, (981.0, 0.0, 0.0))] * 40
    schedule_second = [(0.02, 1.3, 0.7, (0.0, 0.0, 2943.0))] * 40
    names = [c.name for c in rom.outputs]
    outputs = {id(first): [], id(second): []}
    t = {id(first): 0.0, id(second): 0.0}
    for row_first, row_second in zip(schedule_first, schedule_second):
        for fmu, (step, k_c, k_b, amplitudes) in ((first, row_first), (second, row_second)):
            fmu.set(k_c=k_c, k_b=k_b, **dict(zip(rom.loads, amplitudes)))
            fmu.slave.doStep(t[id(fmu)], step)
            t[id(fmu)] += step
            outputs[id(fmu)].append(fmu.get(names))
    assert_matches(outputs[id(first)], _reference_run(rom, schedule_first))
    assert_matches(outputs[id(second)], _reference_run(rom, schedule_second))
