"""Newmark constant-average-acceleration integration of M a + C v + K u = sin(2 pi f t) B q.

The same rule as ``rom.newmark_step`` (the FMU's doStep), written for any (M, C, K) --
sparse full-order or dense reduced -- and batched over load cases, which are the columns
of the state arrays. At the start of every communication step the acceleration is
re-equilibrated, M a = f(t) - C v - K u; then ``count`` fixed sub-steps of ``h``:

    u* = u + h v + h^2/4 a,   v* = v + h/2 a,
    (M + h/2 C + h^2/4 K) a' = f(t + h) - C v* - K u*,
    u' = u* + h^2/4 a',  v' = v* + h/2 a'.

The two factorizations (M and the effective matrix) are made once per (C, K).
Full-order (sparse) matrices go through PETSc, reduced (dense) ones through numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fmu_build.rom import substeps


@dataclass
class NewmarkStates:
    """Displacements, velocities, accelerations (n, cases) at time ``t`` (s)."""

    t: float
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @classmethod
    def at_rest(cls, n: int, cases: int, t: float = 0.0) -> NewmarkStates:
        return cls(t, np.zeros((n, cases)), np.zeros((n, cases)), np.zeros((n, cases)))


class _DenseOperators:
    """Reduced matrices (tens of modes, well conditioned): numpy products with precomputed inverses.

    An explicit inverse of a small SPD matrix costs a few round-off digits, far below the
    validation tolerances, and one product per sub-step is much cheaper than a LAPACK solve
    call from Python.
    """

    def __init__(self, mass, damping, stiffness, effective):
        self.damping, self.stiffness = np.asarray(damping), np.asarray(stiffness)
        self._mass_inverse = np.linalg.inv(mass)
        self._effective_inverse = np.linalg.inv(effective)

    def solve_mass(self, rhs):
        return self._mass_inverse @ rhs

    def solve_effective(self, rhs):
        return self._effective_inverse @ rhs

    def restoring(self, v, u):
        """C v + K u."""
        return self.damping @ v + self.stiffness @ u


class _SparseOperators:
    """Full-order matrices: PETSc products and Cholesky factors (M and the effective matrix are SPD).

    PETSc's sparse-times-dense product and Cholesky solve are 2-3 times faster here than
    scipy's CSR product and SuperLU with a few right-hand sides, and the FOM windows
    dominate the build time.
    """

    def __init__(self, mass, damping, stiffness, effective, cases: int):
        import dolfinx_solver  # noqa: F401  (loads MPI before petsc4py)

        from petsc4py import PETSc

        from fmu_build.modal import petsc_matrix as petsc

        n = mass.shape[0]

        def cholesky(matrix):
            pc = PETSc.PC().create(PETSc.COMM_SELF)
            pc.setOperators(petsc(matrix))
            pc.setType(PETSc.PC.Type.CHOLESKY)
            pc.setFactorOrdering(PETSc.Mat.OrderingType.RCM)
            pc.setUp()
            return pc  # keeps its operator and factor alive

        def dense(rows):
            matrix = PETSc.Mat().createDense((rows, cases), comm=PETSc.COMM_SELF)
            matrix.setUp()
            matrix.assemble()
            return matrix, matrix.getDenseArray()  # the array is a view of PETSc's storage

        # C v + K u as one product [C K] [v; u]
        self._restoring = petsc(sp.hstack([damping, stiffness]))
        self._mass_pc, self._effective_pc = cholesky(mass), cholesky(effective)
        (self._x, self._x_array), (self._y, self._y_array) = dense(n), dense(n)
        self._vu, self._vu_array = dense(2 * n)
        self._n = n

    def _solve(self, pc, rhs):
        self._x_array[...] = rhs
        pc.getFactorMatrix().matSolve(self._x, self._y)
        return self._y_array.copy()

    def solve_mass(self, rhs):
        return self._solve(self._mass_pc, rhs)

    def solve_effective(self, rhs):
        return self._solve(self._effective_pc, rhs)

    def restoring(self, v, u):
        """C v + K u."""
        self._vu_array[: self._n] = v
        self._vu_array[self._n :] = u
        self._restoring.matMult(self._vu, self._y)
        return self._y_array.copy()


class NewmarkIntegrator:
    """Steps M a + C v + K u = sin(2 pi f t) F for constant C, K and load columns F (n, cases)."""

    def __init__(self, mass, damping, stiffness, loads: np.ndarray, load_frequency: float, integration_step: float):
        h = integration_step
        self.h = h
        self.loads = np.asarray(loads, dtype=float)
        self.omega_load = 2 * np.pi * load_frequency
        effective = mass + (h / 2) * damping + (h * h / 4) * stiffness
        if sp.issparse(stiffness):
            self._operators = _SparseOperators(mass, damping, stiffness, effective, self.loads.shape[1])
        else:
            self._operators = _DenseOperators(mass, damping, stiffness, effective)

    def force(self, t: float) -> np.ndarray:
        return np.sin(self.omega_load * t) * self.loads

    def step(self, state: NewmarkStates, communication_step: float) -> NewmarkStates:
        """Advance every load case by one communication step."""
        h, ops = self.h, self._operators
        count = substeps(communication_step, h)
        u, v = state.u.copy(), state.v.copy()
        a = ops.solve_mass(self.force(state.t) - ops.restoring(v, u))
        for k in range(count):
            u_pred = u + h * v + (h * h / 4) * a
            v_pred = v + (h / 2) * a
            a = ops.solve_effective(self.force(state.t + (k + 1) * h) - ops.restoring(v_pred, u_pred))
            u = u_pred + (h * h / 4) * a
            v = v_pred + (h / 2) * a
        return NewmarkStates(state.t + count * h, u, v, a)

    def window(
        self, state: NewmarkStates, sample_step: float, n_samples: int, output_rows
    ) -> tuple[np.ndarray, NewmarkStates]:
        """Samples (cases, n_samples, m) of ``output_rows @ a`` at the ends of n_samples steps."""
        samples = []
        for _ in range(n_samples):
            state = self.step(state, sample_step)
            samples.append((output_rows @ state.a).T)
        return np.stack(samples, axis=1), state
