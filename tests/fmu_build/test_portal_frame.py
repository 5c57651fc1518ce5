"""The portal frame's full-order model: geometry, loads, sensors, stiffness split, damping.

Numbers from outside the code: member volumes from the centre-line dimensions
(columns 2 a^2 (H - a/2), beam a^2 (S + a), a = 0.04 m), the resultant and centroid of a
uniform patch traction, a linear field read exactly by P1 point evaluation, and the damping
ratios of the FOM's quadratic eigenproblem (SLEPc), which must equal the 5 % the Rayleigh
coefficients were calibrated for.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmu_build.frame_mesh import BEAM, COLUMNS
from fmu_build.modal import damped_eigenvalues, lowest_modes
from fmu_build.portal_frame import FrameFOM, FrameOptions

# DOLFINx solves, or many jitted agent steps: left out of make test-fast
pytestmark = pytest.mark.slow

A, H, S = 0.04, 1.0, 1.0


@pytest.fixture(scope="module")
def frame() -> FrameFOM:
    return FrameFOM(FrameOptions())


def test_default_mesh_is_near_the_papers_1365_dofs(frame):
    assert abs(frame.n_dofs_total - 1365) / 1365 < 0.05


def test_member_volumes_follow_the_centre_line_dimensions(frame):
    import dolfinx.fem
    import ufl

    dx = ufl.Measure("dx", domain=frame.mesh, subdomain_data=frame.cell_tags)
    one = dolfinx.fem.Constant(frame.mesh, 1.0)
    columns = dolfinx.fem.assemble_scalar(dolfinx.fem.form(one * dx(COLUMNS)))
    beam = dolfinx.fem.assemble_scalar(dolfinx.fem.form(one * dx(BEAM)))
    assert columns == pytest.approx(2 * A * A * (H - A / 2), rel=1e-12)
    assert beam == pytest.approx(A * A * (S + A), rel=1e-12)


@pytest.mark.parametrize(
    "index, direction, centroid",
    [
        (0, (1, 0, 0), (-A / 2, H + A / 2 - 0.125, A / 2)),  # q_L: left outer face, top 0.25 m, +x
        (1, (0, -1, 0), (S / 2, H + A / 2, A / 2)),  # q_D: beam top face at midspan, down
        (2, (-1, 0, 0), (S + A / 2, H + A / 2 - 0.125, A / 2)),  # q_R: right outer face, top 0.25 m, -x
    ],
)
def test_patch_loads_have_unit_resultant_at_the_patch_centre(frame, index, direction, centroid):
    full = np.zeros(frame.n_dofs_total)
    full[frame.free] = frame.load_vectors[:, index]
    f = full.reshape(-1, 3)
    x = frame.V.tabulate_dof_coordinates()
    assert np.allclose(f.sum(axis=0), direction, atol=1e-12)
    axis = int(np.flatnonzero(direction)[0])
    weights = f[:, axis]
    assert np.allclose((x * weights[:, None]).sum(axis=0) / weights.sum(), centroid, atol=1e-12)


def test_accelerometers_read_the_documented_components_at_the_documented_points(frame):
    # P1 reproduces a linear field exactly: u = (x, y, z) + (10, 20, 30) at every node
    x = frame.V.tabulate_dof_coordinates()[:, :3]
    field = (x + np.array([10.0, 20.0, 30.0])).ravel()[frame.free]
    points, components = frame.options.sensor_points, frame.options.sensor_components
    expected = points[np.arange(3), components] + np.array([10.0, 20.0, 30.0])[components]
    assert np.allclose(frame.sensor_rows @ field, expected, rtol=1e-12)
    assert np.allclose(points, [[0, 0.5, 0.02], [0.25, 1.0, 0.02], [1.0, 0.5, 0.02]])


def test_column_and_beam_stiffness_add_up_to_the_whole_frame(frame):
    import ufl

    from fmu_build.fem import assemble_csr, stiffness_form

    whole = assemble_csr(stiffness_form(frame.V, frame.options.material, ufl.dx(domain=frame.mesh)))
    whole = whole[frame.free][:, frame.free]
    difference = whole - frame.stiffness(1.0, 1.0)
    assert abs(difference).max() <= 1e-12 * abs(whole).max()


def test_rayleigh_damping_gives_five_percent_in_the_first_two_fom_modes(frame):
    # independent of the calibration formula: the quadratic eigenproblem of (K, C, M)
    eigenvalues = damped_eigenvalues(frame.stiffness(1.0, 1.0), frame.damping(1.0, 1.0), frame.mass, 4)
    upper = eigenvalues[eigenvalues.imag > 0]  # one of each conjugate pair, by ascending |lambda|
    ratios = -upper.real / np.abs(upper)
    assert np.allclose(ratios[:2], 0.05, atol=1e-8)
    omega2, _ = lowest_modes(frame.stiffness(1.0, 1.0), frame.mass, 2)
    assert np.allclose(np.abs(upper[:2]), np.sqrt(omega2), rtol=1e-8)


def test_stiffness_multipliers_scale_the_frequencies_as_expected(frame):
    # scaling every member by k scales K by k: omega by sqrt(k) (an exact consequence of linearity)
    base, _ = lowest_modes(frame.stiffness(1.0, 1.0), frame.mass, 3)
    stiff, _ = lowest_modes(frame.stiffness(1.2, 1.2), frame.mass, 3)
    assert np.allclose(stiff / base, 1.2, rtol=1e-8)
    # a stiffer beam alone raises every frequency, but less than stiffening everything
    beam_only, _ = lowest_modes(frame.stiffness(1.0, 1.2), frame.mass, 3)
    assert np.all(beam_only > base) and np.all(beam_only < stiff)
