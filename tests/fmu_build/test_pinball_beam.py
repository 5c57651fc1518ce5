"""The Pinball beam's full-order model against beam theory and against independent assemblies.

Euler-Bernoulli references (E = 70 GPa, I = W H^3 / 12, cantilever clamped at x = 0):
first bending frequency f1 = 1.8751^2 / (2 pi) sqrt(E I / (rho A L^4)) = 8.225 Hz; static
deflection and bottom-fibre strain under a uniform patch load from integrating the point
load influence functions; under the self-weight q = rho g A, w(x) = -q x^2 (6 L^2 - 4 L x
+ x^2) / (24 E I) (tip: -q L^4 / (8 E I)) and the bottom strain -q (L - x)^2 H / (4 E I).
The paper's default mesh (20 x 4 x 3 trilinear hexahedra, 1260 DOFs) is strongly
shear-locked: its cantilever tip deflection is about 0.095 of the beam value and its first
frequency about 3.2 times the beam value (docs/fmu_build.md has the convergence table).
The patch-load tests check the bounds and the convergence; the self-weight tests check
degree 2 against beam theory and the default mesh's locking ratio.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmu_build.fem import point_rows
from fmu_build.pinball_beam import OUTPUT_NAMES, SUPPORTS, BeamFOM, BeamOptions
from fmu_build.rom import GRAVITY

# DOLFINx solves, or many jitted agent steps: left out of make test-fast
pytestmark = pytest.mark.slow

E, RHO, L, W, H = 70e9, 2700.0, 1.0, 0.04, 0.01
INERTIA = W * H**3 / 12  # m^4, bending about the width axis
FORCE = 1.0 * GRAVITY  # N, the 1 kg mass
SELF_WEIGHT = RHO * GRAVITY * W * H  # N/m, q of the beam's own weight
SENSORS = (0.25, 0.5, 0.75)  # m


def eb_first_frequency() -> float:
    return 1.875104**2 / (2 * np.pi) * np.sqrt(E * INERTIA / (RHO * W * H * L**4))


def eb_cantilever_deflection(x: float, patch: tuple[float, float]) -> float:
    """Deflection (m, up) at x of a cantilever clamped at 0 under the downward patch load."""
    a = np.linspace(*patch, 4001)
    influence = np.where(x <= a, x**2 * (3 * a - x) / 6, a**2 * (3 * x - a) / 6) / (E * INERTIA)
    return -np.trapezoid(influence, a) * FORCE / (patch[1] - patch[0])


def eb_cantilever_bottom_strain(x: float, patch: tuple[float, float]) -> float:
    """Bottom-fibre axial strain at x: hogging moment M(x), eps = -M (H/2) / (E I)."""
    a = np.linspace(*patch, 4001)
    moment = np.trapezoid(np.where(a > x, a - x, 0.0), a) * FORCE / (patch[1] - patch[0])
    return -moment * (H / 2) / (E * INERTIA)


@pytest.fixture(scope="module")
def paper_beam() -> BeamFOM:
    return BeamFOM(BeamOptions())


@pytest.fixture(scope="module")
def quadratic_beam() -> BeamFOM:
    return BeamFOM(BeamOptions(degree=2))


def tip_deflection(fom: BeamFOM) -> float:
    u = fom.displacements("left_clamped", [0.95], gravity=0.0)
    return float((point_rows(fom.V, [[L, W / 2, H / 2]], [2]) @ u)[0, 0])


def first_frequency(fom: BeamFOM) -> float:
    omega2, _ = fom.modes("left_clamped", 1)
    return float(np.sqrt(omega2[0]) / (2 * np.pi))


def test_default_mesh_has_the_papers_1260_dofs(paper_beam):
    assert paper_beam.n_dofs == 1260
    assert paper_beam.sensor_rows.shape == (len(OUTPUT_NAMES), 1260)


@pytest.mark.parametrize("position", [0.05, 0.35, 0.5, 0.2718, 0.9123])
def test_patch_load_has_the_weight_and_centroid_of_the_mass(paper_beam, position):
    # a uniform traction's consistent load reproduces the resultant and its first moment
    # exactly, because the basis reproduces linear fields -- also for off-grid patches
    f = paper_beam.load_vectors([position])[:, 0].reshape(-1, 3)
    x = paper_beam.V.tabulate_dof_coordinates()[:, 0]
    assert np.allclose(f[:, :2], 0.0)
    assert f[:, 2].sum() == pytest.approx(-FORCE, rel=1e-12)
    assert (x * f[:, 2]).sum() / f[:, 2].sum() == pytest.approx(position, rel=1e-12)


def test_patch_load_equals_an_assembled_surface_traction(paper_beam):
    import dolfinx.fem
    import dolfinx.mesh
    import ufl

    from fmu_build.fem import assemble_vector

    position = 0.45  # patch [0.4, 0.5]: its edges are mesh lines, so a facet tag is exact
    mesh = paper_beam.mesh
    facets = dolfinx.mesh.locate_entities_boundary(
        mesh, 2, lambda x: np.isclose(x[2], H) & (x[0] >= 0.4 - 1e-9) & (x[0] <= 0.5 + 1e-9)
    )
    tags = dolfinx.mesh.meshtags(mesh, 2, facets, np.ones_like(facets))
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=tags)
    traction = ufl.as_vector((0.0, 0.0, -FORCE / (0.1 * W)))
    assembled = assemble_vector(ufl.inner(traction, ufl.TestFunction(paper_beam.V)) * ds(1))
    assert np.allclose(paper_beam.load_vectors([position])[:, 0], assembled, rtol=0, atol=1e-12 * FORCE)


def test_default_mesh_is_stiffer_than_beam_theory(paper_beam):
    # a displacement finite element model is stiffer than the continuum, and the
    # continuum is within ~2 % of Euler-Bernoulli at L/H = 100
    assert tip_deflection(paper_beam) / eb_cantilever_deflection(L, (0.9, 1.0)) < 1.0
    assert first_frequency(paper_beam) / eb_first_frequency() > 1.0


def test_degree_two_converges_to_beam_theory(paper_beam, quadratic_beam):
    eb_tip, eb_f1 = eb_cantilever_deflection(L, (0.9, 1.0)), eb_first_frequency()
    errors = {
        name: (abs(tip_deflection(fom) / eb_tip - 1), abs(first_frequency(fom) / eb_f1 - 1))
        for name, fom in (("paper", paper_beam), ("quadratic", quadratic_beam))
    }
    # 3D clamp restraint and the coarse mesh leave ~1 % (deflection) and ~0.6 % (frequency)
    assert errors["quadratic"][0] < 0.02 and errors["quadratic"][1] < 0.01
    assert errors["quadratic"][0] < errors["paper"][0] / 10
    assert errors["quadratic"][1] < errors["paper"][1] / 10


def test_linear_refinement_reduces_the_locking():
    coarse, fine = BeamFOM(BeamOptions()), BeamFOM(BeamOptions(cells=(40, 8, 6)))
    eb_tip = eb_cantilever_deflection(L, (0.9, 1.0))
    assert abs(tip_deflection(fine) / eb_tip - 1) < abs(tip_deflection(coarse) / eb_tip - 1)
    assert abs(first_frequency(fine) / eb_first_frequency() - 1) < abs(
        first_frequency(coarse) / eb_first_frequency() - 1
    )


def test_strain_sensors_read_the_bending_moment(quadratic_beam):
    # statically determinate cantilever: bottom strain = -M c / (E I) away from load and clamp
    strain = quadratic_beam.sensor_response("left_clamped", [0.95], gravity=0.0)[0, 3:]
    expected = [eb_cantilever_bottom_strain(x, (0.9, 1.0)) for x in (0.25, 0.5, 0.75)]
    assert np.allclose(strain, expected, rtol=5e-3)


def test_displacement_sensors_read_upward_deflection(quadratic_beam):
    displacement = quadratic_beam.sensor_response("left_clamped", [0.95], gravity=0.0)[0, :3]
    expected = [eb_cantilever_deflection(x, (0.9, 1.0)) for x in (0.25, 0.5, 0.75)]
    assert np.all(displacement < 0)
    assert np.allclose(displacement, expected, rtol=0.03)


def test_supports_mirror_each_other(paper_beam):
    # the mesh is symmetric about x = L/2: mirroring the load position swaps the
    # sensors at 0.25 and 0.75 and exchanges left and right clamping (the self-weight,
    # included here, is symmetric itself)
    positions = np.array([0.05, 0.25, 0.3141])
    mirror = [2, 1, 0, 5, 4, 3]
    left = paper_beam.sensor_response("left_clamped", positions)
    right = paper_beam.sensor_response("right_clamped", L - positions)
    both = paper_beam.sensor_response("doubly_clamped", positions)
    both_mirrored = paper_beam.sensor_response("doubly_clamped", L - positions)

    def per_quantity_scale(outputs):  # some channels are physically zero: compare at the quantity's scale
        return np.repeat([np.abs(outputs[:, :3]).max(), np.abs(outputs[:, 3:]).max()], 3)

    # K's condition number (~1e9 for these thin cells) limits the agreement to ~1e-8;
    # a wrong support would differ by tens of percent
    assert np.allclose(left, right[:, mirror], rtol=0, atol=1e-6 * per_quantity_scale(left))
    assert np.allclose(both, both_mirrored[:, mirror], rtol=0, atol=1e-6 * per_quantity_scale(both))


def test_clamping_removes_the_end_face_dofs(paper_beam):
    nodes_per_face = 5 * 4  # (ny + 1) x (nz + 1)
    sizes = {s: len(paper_beam.clamped[s]) for s in SUPPORTS}
    assert sizes == {
        "left_clamped": 3 * nodes_per_face,
        "doubly_clamped": 6 * nodes_per_face,
        "right_clamped": 3 * nodes_per_face,
    }
    # a cantilever's free part carries no moment: sensors beyond the load read no strain
    strain = paper_beam.sensor_response("left_clamped", [0.05], gravity=0.0)[0, 3:]
    loaded = paper_beam.sensor_response("left_clamped", [0.95], gravity=0.0)[0, 3:]
    assert np.abs(strain).max() < 1e-4 * np.abs(loaded).max()


# --- self-weight ------------------------------------------------------------------------


def test_self_weight_is_the_beams_weight_at_its_centroid(paper_beam):
    # the consistent body force reproduces the resultant rho g V and its first moment exactly
    w = paper_beam.self_weight_load.reshape(-1, 3)
    x = paper_beam.V.tabulate_dof_coordinates()[:, 0]
    assert np.allclose(w[:, :2], 0.0)
    assert w[:, 2].sum() == pytest.approx(-RHO * L * W * H, rel=1e-12)  # N per m/s^2
    assert (x * w[:, 2]).sum() / w[:, 2].sum() == pytest.approx(L / 2, rel=1e-12)


def eb_self_weight_cantilever(x) -> tuple[np.ndarray, np.ndarray]:
    """Deflection (m, up) and bottom-fibre strain at x of a cantilever clamped at 0 under q = rho g A."""
    x = np.asarray(x, dtype=float)
    deflection = -SELF_WEIGHT * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * E * INERTIA)
    strain = -SELF_WEIGHT * (L - x) ** 2 / 2 * (H / 2) / (E * INERTIA)
    return deflection, strain


def self_weight_tip_deflection(fom: BeamFOM) -> float:
    u = fom.solve("left_clamped", GRAVITY * fom.self_weight_load)
    return float((point_rows(fom.V, [[L, W / 2, H / 2]], [2]) @ u)[0])


def test_degree_two_self_weight_deflection_and_strain_match_beam_theory(quadratic_beam):
    # w_tip = q L^4 / (8 E I); the 3D clamp restraint leaves ~1-3 % near the clamp
    assert self_weight_tip_deflection(quadratic_beam) / (-SELF_WEIGHT * L**4 / (8 * E * INERTIA)) == pytest.approx(
        1.0, abs=0.02
    )
    response = GRAVITY * quadratic_beam.self_weight_response("left_clamped")
    deflection, strain = eb_self_weight_cantilever(SENSORS)
    assert np.allclose(response[:3], deflection, rtol=0.03)
    assert np.allclose(response[3:], strain, rtol=0.01)  # the moment is statically determinate


def test_default_mesh_self_weight_shows_its_known_locking_ratio(paper_beam):
    # docs/fmu_build.md: the 20 x 4 x 3 trilinear mesh deflects 0.0955 of beam theory under
    # the patch load; the locking does not depend on the load, so the self-weight shows it too
    ratio = self_weight_tip_deflection(paper_beam) / (-SELF_WEIGHT * L**4 / (8 * E * INERTIA))
    assert ratio == pytest.approx(0.0955, abs=0.001)


def test_patch_and_self_weight_superpose_to_one_solve_with_both_loads(paper_beam):
    # one solve with both loads (an independently assembled traction + body force) against
    # the separate responses: the model is linear, and the two loads are the ones assembled
    import dolfinx.mesh
    import ufl

    from fmu_build.fem import assemble_vector

    mesh = paper_beam.mesh
    facets = dolfinx.mesh.locate_entities_boundary(
        mesh, 2, lambda x: np.isclose(x[2], H) & (x[0] >= 0.4 - 1e-9) & (x[0] <= 0.5 + 1e-9)
    )
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=dolfinx.mesh.meshtags(mesh, 2, facets, np.ones_like(facets)))
    v = ufl.TestFunction(paper_beam.V)
    both = (
        ufl.inner(ufl.as_vector((0.0, 0.0, -FORCE / (0.1 * W))), v) * ds(1)
        + ufl.inner(ufl.as_vector((0.0, 0.0, -RHO * GRAVITY)), v) * ufl.dx
    )
    load = assemble_vector(both)
    for support in SUPPORTS:
        one_solve = paper_beam.sensor_rows @ paper_beam.solve(support, load)
        patch = paper_beam.sensor_response(support, [0.45], gravity=0.0)[0]
        self_weight = GRAVITY * paper_beam.self_weight_response(support)
        scale = np.repeat([np.abs(one_solve[:3]).max(), np.abs(one_solve[3:]).max()], 3)
        assert np.abs(self_weight[:3]).max() > 0.05 * scale[0]  # not a vacuous sum: both loads count
        assert np.allclose(patch + self_weight, one_solve, rtol=0, atol=1e-9 * scale)
        assert np.allclose(paper_beam.sensor_response(support, [0.45])[0], one_solve, rtol=0, atol=1e-9 * scale)
