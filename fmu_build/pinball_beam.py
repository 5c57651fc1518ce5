"""The Pinball beam: a DOLFINx full-order model (FOM) and its static modal ROM, one basis per support.

Geometry and axes: the beam occupies [0, L] x [0, W] x [0, H] with L = 1 m (span, x),
W = 0.04 m (width, y) and H = 0.01 m (thickness, z, upward). Aluminium, linear elastic,
small strain, static:

    K u = f(x_m) + g w,   K from  integral sigma(u) : eps(v) dx   (fem.stiffness_form)

Supports ("left_clamped", "doubly_clamped", "right_clamped"): every displacement component
is fixed on the end face x = 0, on both end faces, or on x = L. Two loads, both down (-z):

- the beam's own weight, the body force rho g over the whole beam, w = integral rho (-e_z) . v dx
  per m/s^2 of gravity g (fem.self_weight_form; the paper gives the beam a density, and a
  static problem feels it through gravity only);
- the weight m g_n of a mass (g_n = rom.GRAVITY, the paper's "load equivalent to a mass of
  1 kg") spread uniformly over the patch [x_m - l/2, x_m + l/2] x [0, W] of the top face
  (l = 0.1 m), whose consistent nodal vector is

    f(x_m) = (m g / l) integral_{x_m - l/2}^{x_m + l/2} r(xi) dxi,
    r_j(xi) = -(1/W) integral_0^W N_j,z(xi, y, H) dy,

with N_j the basis functions. For trilinear hexahedra r is piecewise linear in xi between
the node columns, so tabulating it there makes the load exact for any patch position
(``load_breakpoints``); for degree 2 it is piecewise quadratic, and is tabulated at
``load_subdivision`` points per cell, a piecewise-linear approximation of the load.

Sensors on the lower face (z = 0) along the centre line y = W/2 at x_s = 0.25, 0.5, 0.75 m:
vertical displacement u_z(x_s, W/2, 0) (m, positive upward) and axial strain read as a
strain gauge of length g: eps_xx ~ (u_x(x_s + g/2) - u_x(x_s - g/2)) / g at the same line.
With the default mesh the gauge spans the node column at x_s, so it reads the mean of the
two adjacent cells' eps_xx on that line.

ROM: the modes of K phi = omega^2 M phi on the free DOFs (SLEPc), mass-normalised, give
``StaticModalROM`` with output rows Y = S Phi and modal load density d = R Phi for the
patch; the self-weight's sensor response y_w = S K^-1 w of every support is stored as it
is, so the ROM adds no truncation error to it. The number of modes is the smallest that
meets the validation tolerance at every support, with and without the self-weight.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fmu_build.fem import (
    assemble_csr,
    assemble_vector,
    dofs_on,
    mass_form,
    point_rows,
    self_weight_form,
    stiffness_form,
)
from fmu_build.material import ALUMINIUM, Material
from fmu_build.modal import lowest_modes
from fmu_build.rom import GRAVITY, Channel, StaticModalROM
from fmu_build.validation import beam_positions, beam_report, reference_norms, relative_errors

SUPPORTS = ("left_clamped", "doubly_clamped", "right_clamped")
OUTPUT_NAMES = (
    "displacement_x025",
    "displacement_x050",
    "displacement_x075",
    "strain_x025",
    "strain_x050",
    "strain_x075",
)


@dataclass(frozen=True)
class BeamOptions:
    """The Pinball beam's geometry, material, discretisation, load, sensors and ROM tolerance."""

    length: float = 1.0  # m, span (x)
    width: float = 0.04  # m (y)
    thickness: float = 0.01  # m (z)
    material: Material = ALUMINIUM
    cells: tuple[int, int, int] = (20, 4, 3)  # hexahedra along x, y, z: 1260 DOFs at degree 1, as in the paper
    degree: int = 1  # Lagrange degree of the displacement field
    load_subdivision: int | None = None  # load-density samples per cell along x; None: 1 (degree 1), 4 (degree 2)
    mass: float = 1.0  # kg, load mass
    gravity: float = GRAVITY  # m/s^2, gravity on the beam's own mass (the FMU's default); 0: weightless
    patch_length: float = 0.1  # m, extent of the load along x (the patch covers the whole width)
    position_range: tuple[float, float] = (0.05, 0.95)  # m, admissible patch centres
    grid_positions: tuple[float, ...] = tuple(np.round(np.arange(0.05, 0.951, 0.1), 10))  # m, the agent's actions
    sensor_positions: tuple[float, float, float] = (0.25, 0.5, 0.75)  # m, along x on the lower face
    gauge_length: float = 0.01  # m, strain-gauge length centred on each sensor
    tolerance: float = 0.005  # max relative ROM-vs-FOM error at the sensors
    # a case whose FOM signal is below this fraction of the largest one (same support and
    # quantity) is measured against that floor: its physical value is zero (the free part
    # of a cantilever carries no moment, so its strain is ~1e-6 of the range) and a
    # relative error of round-off would mean nothing
    signal_floor: float = 0.01
    random_positions: int = 20  # off-grid patch centres in the validation
    seed: int = 20260  # of the off-grid positions
    initial_modes: int = 48  # first SLEPc request; doubled until the tolerance is met

    def __post_init__(self) -> None:
        if self.degree not in (1, 2):
            raise ValueError(f"BeamOptions.degree = {self.degree}; the beam supports Lagrange degree 1 or 2")
        lo, hi = self.position_range
        if lo - self.patch_length / 2 < -1e-12 or hi + self.patch_length / 2 > self.length + 1e-12:
            raise ValueError(f"BeamOptions.position_range {self.position_range} m lets the patch leave the beam")

    @property
    def samples_per_cell(self) -> int:
        if self.load_subdivision is not None:
            return self.load_subdivision
        return 1 if self.degree == 1 else 4


class BeamFOM:
    """Assembled full-order model: K, M, sensor rows, load-density rows, supports."""

    def __init__(self, options: BeamOptions | None = None) -> None:
        import dolfinx_solver  # noqa: F401

        import dolfinx.fem
        import dolfinx.mesh
        from mpi4py import MPI

        self.options = options = options or BeamOptions()
        L, W, H = options.length, options.width, options.thickness
        self.mesh = dolfinx.mesh.create_box(
            MPI.COMM_SELF, [[0.0, 0.0, 0.0], [L, W, H]], list(options.cells), dolfinx.mesh.CellType.hexahedron
        )
        self.V = dolfinx.fem.functionspace(self.mesh, ("Lagrange", options.degree, (3,)))
        self.stiffness = assemble_csr(stiffness_form(self.V, options.material))
        self.mass_matrix = assemble_csr(mass_form(self.V, options.material))
        self.n_dofs = self.stiffness.shape[0]
        tol = 1e-9 * L
        left = dofs_on(self.V, lambda x: np.isclose(x[0], 0.0, atol=tol))
        right = dofs_on(self.V, lambda x: np.isclose(x[0], L, atol=tol))
        self.clamped = {
            "left_clamped": left,
            "doubly_clamped": np.union1d(left, right),
            "right_clamped": right,
        }
        self.self_weight_load = assemble_vector(self_weight_form(self.V, options.material, (0.0, 0.0, -1.0)))
        self.sensor_rows = self._sensor_rows()
        self.load_breakpoints = np.linspace(0.0, L, options.cells[0] * options.samples_per_cell + 1)
        self.load_density_rows = self._load_density_rows()
        self._factors: dict[str, spla.SuperLU] = {}

    # --- operators -------------------------------------------------------------------

    def _sensor_rows(self) -> sp.csr_matrix:
        o = self.options
        y, z, half = o.width / 2, 0.0, o.gauge_length / 2
        displacement = point_rows(self.V, [[x, y, z] for x in o.sensor_positions], np.full(3, 2))
        ahead = point_rows(self.V, [[x + half, y, z] for x in o.sensor_positions], np.zeros(3, int))
        behind = point_rows(self.V, [[x - half, y, z] for x in o.sensor_positions], np.zeros(3, int))
        return sp.vstack([displacement, (ahead - behind) / o.gauge_length]).tocsr()

    def _load_density_rows(self) -> sp.csr_matrix:
        """Rows r(xi_k): minus the width average of u_z on the top face at each breakpoint, 1/m * m = 1."""
        o = self.options
        ny = o.cells[1]
        # Gauss-Legendre with degree+1 points per cell across the width integrates the
        # polynomial-in-y basis functions exactly
        nodes, weights = np.polynomial.legendre.leggauss(o.degree + 1)
        edges = np.linspace(0.0, o.width, ny + 1)
        ys = ((edges[:-1, None] + edges[1:, None]) / 2 + (np.diff(edges)[:, None] / 2) * nodes[None, :]).ravel()
        wy = ((np.diff(edges)[:, None] / 2) * weights[None, :]).ravel()
        xs = self.load_breakpoints
        points = np.array([[x, y, o.thickness] for x in xs for y in ys])
        raw = point_rows(self.V, points, np.full(len(points), 2), -np.tile(wy, len(xs)) / o.width)
        summation = sp.kron(sp.identity(len(xs)), np.ones((1, len(ys))), format="csr")
        return (summation @ raw).tocsr()

    def free_dofs(self, support: str) -> np.ndarray:
        if support not in self.clamped:
            raise ValueError(f"unknown support {support!r}; expected one of {SUPPORTS}")
        return np.setdiff1d(np.arange(self.n_dofs), self.clamped[support])

    def load_vectors(self, positions, mass: float | None = None) -> np.ndarray:
        """Consistent nodal load vectors (n_dofs, P), N, for patch centres ``positions`` (m)."""
        from fmu_build.rom import integrate_piecewise_linear

        o = self.options
        force = (o.mass if mass is None else mass) * GRAVITY
        density = self.load_density_rows.T.toarray()  # (n_dofs, K)
        half = o.patch_length / 2
        columns = [
            integrate_piecewise_linear(self.load_breakpoints, density, x - half, x + half)
            for x in np.atleast_1d(positions)
        ]
        return force / o.patch_length * np.stack(columns, axis=1)

    def solve(self, support: str, loads: np.ndarray) -> np.ndarray:
        """Static nodal displacements (m) under nodal ``loads`` (n_dofs, ...) (N), clamped at ``support``."""
        free = self.free_dofs(support)
        if support not in self._factors:
            self._factors[support] = spla.splu(self.stiffness[free][:, free].tocsc())
        u = np.zeros_like(loads)
        u[free] = self._factors[support].solve(loads[free])
        return u

    def displacements(
        self, support: str, positions, mass: float | None = None, gravity: float | None = None
    ) -> np.ndarray:
        """Static nodal displacements (n_dofs, P), m, one column per patch centre, with the self-weight.

        ``mass`` (kg) and ``gravity`` (m/s^2; 0: the patch load alone) default to the options'.
        One solve per column with both loads in the right-hand side.
        """
        gravity = self.options.gravity if gravity is None else gravity
        loads = self.load_vectors(positions, mass) + gravity * self.self_weight_load[:, None]
        return self.solve(support, loads)

    def sensor_response(
        self, support: str, positions, mass: float | None = None, gravity: float | None = None
    ) -> np.ndarray:
        """Sensor outputs (P, 6) in the order of OUTPUT_NAMES, patch and self-weight (``displacements``)."""
        return (self.sensor_rows @ self.displacements(support, positions, mass, gravity)).T

    def self_weight_response(self, support: str) -> np.ndarray:
        """Sensor outputs (6,) under the self-weight alone, per m/s^2 of gravity."""
        return self.sensor_rows @ self.solve(support, self.self_weight_load)

    def modes(self, support: str, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Lowest ``count`` squared circular frequencies (rad^2/s^2) and mass-normalised modes (n_dofs, count)."""
        free = self.free_dofs(support)
        omega2, modes_free = lowest_modes(self.stiffness[free][:, free], self.mass_matrix[free][:, free], count)
        modes = np.zeros((self.n_dofs, count))
        modes[free] = modes_free
        return omega2, modes

    def describe(self) -> dict:
        o = self.options
        return {
            "dofs": int(self.n_dofs),
            "cells": list(o.cells),
            "cell_type": "hexahedron",
            "element": f"Lagrange degree {o.degree} (vector)",
            "load_breakpoints": len(self.load_breakpoints),
            "beam_mass_kg": float(-self.self_weight_load.sum()),  # the resultant of w, per m/s^2
        }


def channels(options: BeamOptions) -> tuple[Channel, ...]:
    o = options
    displacement = tuple(
        Channel(
            f"displacement_x{round(100 * x):03d}",
            "m",
            f"vertical displacement (positive upward) of the lower surface at x = {x} m "
            f"on the centre line y = {o.width / 2} m",
        )
        for x in o.sensor_positions
    )
    strain = tuple(
        Channel(
            f"strain_x{round(100 * x):03d}",
            "1",
            f"axial strain eps_xx of the lower surface at x = {x} m on the centre line, "
            f"read over a {o.gauge_length * 1000:g} mm gauge centred there",
        )
        for x in o.sensor_positions
    )
    return displacement + strain


@dataclass
class _SupportBasis:
    omega2: np.ndarray
    output_rows: np.ndarray  # (6, n) S Phi
    load_density: np.ndarray  # (n, K) R Phi


def _truncation_errors(
    basis: _SupportBasis, modal_loads: np.ndarray, self_weight: np.ndarray, fom_outputs: np.ndarray, reference
) -> np.ndarray:
    """Max relative error for every truncation n = 1..N (N,), from prefix sums of modal contributions.

    The ROM's outputs at truncation n are the first n modal contributions of the patch plus
    the stored ``self_weight`` outputs (6,), which do not depend on n.
    """
    contributions = basis.output_rows[None, :, :] * (modal_loads / basis.omega2[None, :])[:, None, :]  # (P, 6, N)
    prefix = np.cumsum(contributions, axis=-1) + self_weight[None, :, None]
    errors = relative_errors(np.moveaxis(prefix, -1, 0), fom_outputs[None], reference[None])  # (N, P, 2)
    return errors.reshape(errors.shape[0], -1).max(axis=1)


def _support_basis(fom: BeamFOM, support: str, count: int) -> _SupportBasis:
    omega2, modes = fom.modes(support, count)
    return _SupportBasis(omega2, fom.sensor_rows @ modes, (fom.load_density_rows @ modes).T)


def _modes_needed(
    fom: BeamFOM, support: str, positions: np.ndarray, fom_outputs: dict[float, np.ndarray], self_weight: np.ndarray
) -> tuple[int, _SupportBasis]:
    """The fewest modes from which every larger truncation meets the tolerance, and a basis with at least that many.

    ``fom_outputs`` maps each validation gravity (m/s^2) to the FOM outputs (P, 6) at
    ``positions``; ``self_weight`` is the FOM's self-weight response (6,) per m/s^2.
    SLEPc is asked for ``initial_modes`` first and the request doubled until the count is
    found within it.
    """
    from fmu_build.rom import integrate_piecewise_linear

    options = fom.options
    half = options.patch_length / 2
    force = options.mass * GRAVITY
    references = {g: reference_norms(outputs, options.signal_floor) for g, outputs in fom_outputs.items()}
    max_count = len(fom.free_dofs(support)) - 1
    count = min(options.initial_modes, max_count)
    while True:
        basis = _support_basis(fom, support, count)
        modal_loads = np.stack(
            [
                force
                / options.patch_length
                * integrate_piecewise_linear(fom.load_breakpoints, basis.load_density, x - half, x + half)
                for x in positions
            ]
        )
        errors = np.max(
            [
                _truncation_errors(basis, modal_loads, g * self_weight, fom_outputs[g], references[g])
                for g in fom_outputs
            ],
            axis=0,
        )
        if np.any(errors <= options.tolerance):
            failing = np.nonzero(errors > options.tolerance)[0]
            needed = int(failing.max() + 2) if failing.size else 1
            if needed <= count:
                return needed, basis
        if count == max_count:
            raise RuntimeError(
                f"pinball beam, support {support}: the ROM error {errors[-1]:.3g} with all {count} modes "
                f"exceeds the tolerance {options.tolerance}; refine BeamOptions.cells or relax tolerance"
            )
        count = min(2 * count, max_count)


def build_rom(options: BeamOptions | None = None) -> tuple[StaticModalROM, dict]:
    """FOM -> modes per support -> StaticModalROM with the fewest modes that meet the tolerance; and its report.

    The validation holds with the self-weight at ``options.gravity`` and without it (the
    FMU's ``gravity = 0``).
    """
    options = options or BeamOptions()
    started = time.perf_counter()
    fom = BeamFOM(options)
    assembled = time.perf_counter()
    grid, random = beam_positions(options)
    positions = np.concatenate([grid, random])
    gravities = validation_gravities(options)
    fom_outputs = {s: {g: fom.sensor_response(s, positions, gravity=g) for g in gravities} for s in SUPPORTS}
    self_weight = {s: fom.self_weight_response(s) for s in SUPPORTS}
    selected = {s: _modes_needed(fom, s, positions, fom_outputs[s], self_weight[s]) for s in SUPPORTS}
    needed = {s: count for s, (count, _) in selected.items()}
    n = max(needed.values())  # one mode count for all supports: extend the short bases
    bases = {s: basis if basis.omega2.size >= n else _support_basis(fom, s, n) for s, (_, basis) in selected.items()}
    modes_found = time.perf_counter()

    rom = StaticModalROM(
        supports=SUPPORTS,
        omega2=np.stack([bases[s].omega2[:n] for s in SUPPORTS]),
        output_matrix=np.stack([bases[s].output_rows[:, :n] for s in SUPPORTS]),
        load_breakpoints=fom.load_breakpoints.copy(),
        modal_load_density=np.stack([bases[s].load_density[:n] for s in SUPPORTS]),
        outputs=channels(options),
        self_weight_response=np.stack([self_weight[s] for s in SUPPORTS]),
        patch_length=options.patch_length,
        mass=options.mass,
        gravity=options.gravity,
        position_range=tuple(options.position_range),
        metadata={"structure": "pinball_beam", **fom.describe(), "modes": n},
    )
    report = beam_report(rom, fom_outputs, grid, random, options, fom.describe())
    report["modes_needed_per_support"] = needed
    report["timings_s"] = {
        "assembly": assembled - started,
        "modes_and_selection": modes_found - assembled,
        "total": time.perf_counter() - started,
    }
    if not report["passed"]:
        worst = max(report["cases"], key=lambda c: c["relative_error"])
        raise RuntimeError(f"pinball beam ROM fails its validation: worst case {worst}")
    return rom, report


def validation_gravities(options: BeamOptions) -> tuple[float, ...]:
    """The gravities (m/s^2) the ROM is validated at: without the self-weight, and with it."""
    return (0.0, options.gravity) if options.gravity != 0 else (0.0,)
