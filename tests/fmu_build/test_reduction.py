"""The modal ROMs against their full-order models and against theory.

Beam: modes are mass-normalised eigenvectors; the ROM meets the 0.5 % tolerance at the
validation positions and at positions it was not selected on; the mode count is the
smallest that does. Frame: the basis is M-orthonormal; K_r is affine in (k_c, k_b) (checked
against a FOM stiffness assembled in one piece from a cellwise modulus); the ROM's poles
have 5 % damping in modes 1 and 2 (python-control); its frequency response at the 10 Hz
load equals the FOM's harmonic solution; its acceleration windows meet the 1 % tolerance;
the Newmark integrator matches an analytic oscillator and the rom.py reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmu_build import pinball_beam, portal_frame
from fmu_build.newmark import NewmarkIntegrator, NewmarkStates
from fmu_build.rom import GRAVITY, NewmarkState, StaticModalROM, simulate_window
from fmu_build.validation import beam_positions, simulate_windows

# DOLFINx solves, or many jitted agent steps: left out of make test-fast
pytestmark = pytest.mark.slow

# --- beam -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def beam():
    options = pinball_beam.BeamOptions()
    rom, report = pinball_beam.build_rom(options)
    return pinball_beam.BeamFOM(options), rom, report


def beam_errors(rom: StaticModalROM, fom, positions, signal_floor=0.01, gravity=GRAVITY) -> np.ndarray:
    """max over supports of the report's error measure, per position and quantity, at ``gravity`` (m/s^2)."""
    worst = np.zeros((len(positions), 2))
    for s, support in enumerate(pinball_beam.SUPPORTS):
        fom_out = fom.sensor_response(support, positions, gravity=gravity)
        rom_out = np.stack([rom.response(s, x, gravity=gravity) for x in positions])
        for q, block in enumerate((slice(0, 3), slice(3, 6))):
            norms = np.linalg.norm(fom_out[:, block], axis=1)
            reference = np.maximum(norms, signal_floor * norms.max())
            worst[:, q] = np.maximum(
                worst[:, q], np.linalg.norm(rom_out[:, block] - fom_out[:, block], axis=1) / reference
            )
    return worst


def test_beam_modes_are_mass_normalised_eigenvectors(beam):
    fom = beam[0]
    free = fom.free_dofs("doubly_clamped")
    omega2, modes = fom.modes("doubly_clamped", 12)
    phi = modes[free]
    M = fom.mass_matrix[free][:, free]
    K = fom.stiffness[free][:, free]
    assert np.allclose(phi.T @ (M @ phi), np.eye(12), atol=1e-10)
    assert np.allclose(phi.T @ (K @ phi), np.diag(omega2), atol=1e-9 * omega2.max())
    assert np.all(np.diff(omega2) > 0)
    assert np.allclose(modes[fom.clamped["doubly_clamped"]], 0.0)


def test_beam_rom_meets_the_tolerance_in_its_report(beam):
    _, rom, report = beam
    assert report["passed"]
    # supports x (10 grid + 20 random) x quantities x gravities (0 and 9.81 m/s^2)
    assert len(report["cases"]) == 3 * 30 * 2 * 2
    assert {c["gravity_m_s2"] for c in report["cases"]} == {0.0, GRAVITY}
    assert max(c["relative_error"] for c in report["cases"]) <= 0.005
    assert sum(not c["on_grid"] for c in report["cases"]) == 3 * 20 * 2 * 2
    assert report["modes"] == rom.n_modes and rom.supports == pinball_beam.SUPPORTS


@pytest.mark.parametrize("gravity", [0.0, GRAVITY, 1.62])
def test_beam_rom_holds_at_positions_it_was_not_selected_on(beam, gravity):
    # with the self-weight the FOM solves both loads at once; the ROM adds its stored
    # self-weight response to the modal patch response
    fom, rom, _ = beam
    positions = np.random.default_rng(7).uniform(0.05, 0.95, 25)
    assert beam_errors(rom, fom, positions, gravity=gravity).max() <= 0.005


def test_beam_rom_self_weight_response_is_the_foms_exactly(beam):
    # stored, not reduced: no mode truncation error on the self-weight
    fom, rom, _ = beam
    for s, support in enumerate(pinball_beam.SUPPORTS):
        fom_self_weight = fom.sensor_response(support, [0.5]) - fom.sensor_response(support, [0.5], gravity=0.0)
        np.testing.assert_allclose(GRAVITY * rom.self_weight_response[s], fom_self_weight[0], rtol=1e-9)


def test_beam_mode_count_is_the_smallest_that_passes(beam):
    fom, rom, _report = beam
    n = rom.n_modes
    shorter = StaticModalROM(
        supports=rom.supports,
        omega2=rom.omega2[:, : n - 1],
        output_matrix=rom.output_matrix[:, :, : n - 1],
        load_breakpoints=rom.load_breakpoints,
        modal_load_density=rom.modal_load_density[:, : n - 1],
        outputs=rom.outputs,
        self_weight_response=rom.self_weight_response,
    )
    grid, random = beam_positions(fom.options)
    positions = np.concatenate([grid, random])
    # the selection holds at both gravities of the validation: one of them fails with a mode fewer
    assert max(beam_errors(shorter, fom, positions, gravity=g).max() for g in (0.0, GRAVITY)) > 0.005


def test_beam_rom_static_response_is_the_modal_sum(beam):
    # y = sum_i Y_i P_i(x) / omega_i^2 with P from the tabulated density: at the default
    # (degree 1) mesh the density is exact, so each mode's contribution equals
    # (S phi_i)(phi_i^T f) / omega_i^2 of the FOM load (sign-free: phi and -phi agree)
    fom, rom, _ = beam
    s = pinball_beam.SUPPORTS.index("right_clamped")
    omega2, modes = fom.modes("right_clamped", rom.n_modes)
    for x in (0.123, 0.5, 0.876):
        f = fom.load_vectors([x])[:, 0]  # the patch load alone
        expected = (fom.sensor_rows @ modes) * ((modes.T @ f) / omega2)[None, :]
        actual = rom.output_matrix[s] * (rom.modal_load(s, x) / rom.omega2[s])[None, :]
        scale = np.abs(expected).max(axis=1, keepdims=True)
        assert np.allclose(actual, expected, rtol=0, atol=1e-8 * scale)


def test_beam_build_raises_when_the_tolerance_cannot_be_met():
    with pytest.raises(RuntimeError, match="exceeds the tolerance"):
        pinball_beam.build_rom(pinball_beam.BeamOptions(cells=(10, 2, 2), tolerance=1e-16, initial_modes=200))


# --- Newmark ----------------------------------------------------------------------------


def test_newmark_matches_an_analytic_damped_oscillator():
    # m a + c v + k u = F sin(w t), from rest; exact solution = steady state + decaying transient
    wn, zeta, w, F, h = 2 * np.pi * 30.0, 0.05, 2 * np.pi * 10.0, 1.0, 1e-3
    k, c = wn**2, 2 * zeta * wn
    integrator = NewmarkIntegrator(np.eye(1), c * np.eye(1), k * np.eye(1), np.array([[F]]), 10.0, h)
    samples, _ = integrator.window(NewmarkStates.at_rest(1, 1), 0.01, 200, np.eye(1))
    t = 0.01 * np.arange(1, 201)
    # steady state u_p = X sin(w t - phi); the transient vanishes by t = 1 s (exp(-zeta wn) ~ 1e-4)
    X = F / np.sqrt((k - w**2) ** 2 + (c * w) ** 2)
    phi = np.arctan2(c * w, k - w**2)
    exact = -(w**2) * X * np.sin(w * t - phi)
    late = t > 1.0
    # trapezoidal rule: relative frequency error (w h)^2 / 12 ~ 3e-4 per unit phase
    assert np.abs(samples[0, late, 0] - exact[late]).max() <= 2e-3 * np.abs(exact).max()


# --- frame ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def frame():
    options = portal_frame.FrameOptions()
    rom, report = portal_frame.build_rom(options)
    return portal_frame.FrameFOM(options), rom, report


def test_frame_basis_is_mass_orthonormal(frame):
    fom, rom, _ = frame
    basis = portal_frame.reduced_basis(fom, rom.metadata["modes_per_point"])
    assert basis.shape[1] == rom.n_modes
    assert np.allclose(basis.T @ (fom.mass @ basis), np.eye(rom.n_modes), atol=1e-10)


def test_frame_reduced_stiffness_is_affine_in_the_multipliers(frame):
    import dolfinx.fem
    import ufl

    from fmu_build.fem import assemble_csr, strain, stress
    from fmu_build.frame_mesh import BEAM, COLUMNS

    fom, rom, _ = frame
    basis = portal_frame.reduced_basis(fom, rom.metadata["modes_per_point"])
    k_c, k_b = np.random.default_rng(3).uniform(0.7, 1.3, 2)
    # the same stiffness assembled in one piece, with a cellwise modulus multiplier
    cellwise = dolfinx.fem.functionspace(fom.mesh, ("DG", 0))
    multiplier = dolfinx.fem.Function(cellwise)
    for tag, value in ((COLUMNS, k_c), (BEAM, k_b)):
        cells = fom.cell_tags.indices[fom.cell_tags.values == tag]
        multiplier.x.array[cellwise.dofmap.list[cells, 0]] = value
    u, v = ufl.TrialFunction(fom.V), ufl.TestFunction(fom.V)
    whole = assemble_csr(ufl.inner(multiplier * stress(u, fom.options.material), strain(v)) * ufl.dx(domain=fom.mesh))
    projected = basis.T @ (whole[fom.free][:, fom.free] @ basis)
    assert np.allclose(rom.stiffness(k_c, k_b), projected, rtol=0, atol=1e-9 * np.abs(projected).max())


def test_frame_rom_poles_have_five_percent_damping_in_modes_one_and_two(frame):
    import control

    fom, rom, _ = frame
    wn, zeta, _ = control.damp(portal_frame.state_space(rom, 1.0, 1.0), doprint=False)
    order = np.argsort(wn)
    wn, zeta = wn[order], zeta[order]
    assert np.allclose(zeta[[0, 2]], 0.05, atol=1e-6)  # conjugate pairs: entries 0-1 and 2-3
    assert np.allclose(wn[[0, 2]], fom.calibration_omega, rtol=1e-6)
    summary = portal_frame.modal_summary(rom)
    assert [m["damping_ratio"] for m in summary[:2]] == pytest.approx([0.05, 0.05], abs=1e-6)


def test_frame_rom_frequency_response_at_the_load_frequency_equals_the_fom(frame):
    import scipy.sparse.linalg as spla

    fom, rom, _ = frame
    w = 2 * np.pi * rom.load_frequency
    for k_c, k_b in [(1.0, 1.0), (0.74, 1.27)]:
        rom_response = portal_frame.state_space(rom, k_c, k_b)(1j * w)  # (outputs, loads), m/s^2 per N
        dynamic = (fom.stiffness(k_c, k_b) - w**2 * fom.mass + 1j * w * fom.damping(k_c, k_b)).tocsc()
        fom_response = -(w**2) * (fom.sensor_rows @ spla.spsolve(dynamic, fom.load_vectors.astype(complex)))
        error = np.linalg.norm(rom_response - fom_response, axis=0) / np.linalg.norm(fom_response, axis=0)
        assert error.max() < 1e-3


def test_frame_rom_meets_the_tolerance_in_its_report(frame):
    _, _rom, report = frame
    assert report["passed"]
    assert len(report["cases"]) == 35 * 2 * 3  # (25 levels + 10 random) x windows x loads
    assert max(c["relative_l2_error"] for c in report["cases"]) <= 0.01
    assert {c["window"] for c in report["cases"]} == {"from_rest", "continued"}


def test_frame_rom_reference_simulation_holds_at_a_new_point(frame):
    # rom.simulate_window is the FMU's semantics; compare it with the FOM at a point the
    # basis was not selected on, each load alone, from rest and continued
    fom, rom, _ = frame
    o = fom.options
    k_c, k_b = 1.234, 0.777
    amplitudes = fom.amplitudes()
    fom_windows = simulate_windows(
        fom.mass, fom.damping(k_c, k_b), fom.stiffness(k_c, k_b), fom.load_vectors * amplitudes, fom.sensor_rows, o
    )
    for j in range(3):
        state = NewmarkState.at_rest(rom.n_modes)
        load = np.zeros(3)
        load[j] = amplitudes[j]
        for w in range(2):
            samples, state = simulate_window(rom, state, o.sample_step, o.window_samples, k_c, k_b, load)
            reference = fom_windows[w, j]
            assert np.linalg.norm(samples - reference) / np.linalg.norm(reference) <= 0.01


def test_validation_integrates_the_rom_exactly_as_the_reference(frame):
    _, rom, _ = frame
    k_c, k_b, amplitudes = 0.9, 1.1, np.array([0.0, 100 * GRAVITY, 0.0])
    reference, _ = simulate_window(rom, NewmarkState.at_rest(rom.n_modes), 0.01, 50, k_c, k_b, amplitudes)
    integrator = NewmarkIntegrator(
        np.eye(rom.n_modes),
        rom.damping(k_c, k_b),
        rom.stiffness(k_c, k_b),
        (amplitudes @ rom.load_shapes)[:, None],
        rom.load_frequency,
        rom.integration_step,
    )
    samples, _ = integrator.window(NewmarkStates.at_rest(rom.n_modes, 1), 0.01, 50, rom.output_matrix)
    assert np.allclose(samples[0], reference, rtol=0, atol=1e-10 * np.abs(reference).max())


def test_frame_build_raises_when_the_tolerance_cannot_be_met():
    options = portal_frame.FrameOptions(stiffness_levels=(1.0,), random_points=0, modes_per_point=(1,), tolerance=1e-6)
    with pytest.raises(RuntimeError, match="meets the tolerance"):
        portal_frame.build_rom(options)
