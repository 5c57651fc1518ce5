"""Modal analysis: the generalized eigenproblem K phi = omega^2 M phi (SLEPc) and M-orthonormal bases.

Modes are mass-normalised, ``phi_i^T M phi_j = delta_ij``, so that a modal reduction has
``M_r = I`` and ``K_r = diag(omega^2)``; the ROMs in ``rom.py`` rely on it.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (loads MPI before petsc4py)

import numpy as np
import scipy.sparse as sp
from petsc4py import PETSc
from slepc4py import SLEPc


def petsc_matrix(matrix: sp.spmatrix) -> PETSc.Mat:
    """A sequential PETSc AIJ copy of a scipy sparse matrix."""
    csr = sp.csr_matrix(matrix)
    csr.sort_indices()
    return PETSc.Mat().createAIJ(
        size=csr.shape,
        csr=(csr.indptr.astype(PETSc.IntType), csr.indices.astype(PETSc.IntType), csr.data),
        comm=PETSc.COMM_SELF,
    )


def lowest_modes(
    stiffness: sp.spmatrix, mass: sp.spmatrix, count: int, tolerance: float = 1e-10
) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest eigenpairs of K phi = omega^2 M phi, by shift-and-invert at 0.

    K must be non-singular (supports applied) and M positive definite. Returns
    ``omega2`` (count,) in rad^2/s^2, ascending, and mass-normalised ``modes`` (n, count).
    """
    size = stiffness.shape[0]
    if not 1 <= count < size:
        raise ValueError(f"asked for {count} modes of a {size}-DOF model; ask for 1 to {size - 1}")
    K, M = petsc_matrix(stiffness), petsc_matrix(mass)
    eps = SLEPc.EPS().create(PETSc.COMM_SELF)
    eps.setOperators(K, M)
    eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
    eps.setDimensions(nev=count, ncv=min(size, max(2 * count, count + 32)))
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    eps.setTarget(0.0)
    eps.setTolerances(tol=tolerance, max_it=1000)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.setShift(0.0)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    ksp.getPC().setType(PETSc.PC.Type.LU)
    eps.solve()
    converged = eps.getConverged()
    if converged < count:
        raise RuntimeError(f"SLEPc converged {converged} of the {count} requested modes; relax the tolerance")
    omega2 = np.empty(converged)
    modes = np.empty((size, converged))
    vector = K.createVecRight()
    for i in range(converged):
        omega2[i] = eps.getEigenpair(i, vector).real
        modes[:, i] = vector.getArray()
    for obj in (eps, K, M, vector):
        obj.destroy()
    order = np.argsort(omega2)[:count]
    omega2, modes = omega2[order], modes[:, order]
    modes /= np.sqrt(np.einsum("ij,ij->j", modes, mass @ modes))
    return omega2, modes


def m_orthonormal_basis(snapshots: np.ndarray, mass: sp.spmatrix, relative_tolerance: float) -> np.ndarray:
    """M-orthonormal basis of the span of ``snapshots`` (n, s), by POD in the M inner product.

    Directions whose singular value is below ``relative_tolerance`` times the largest are
    dropped (method of snapshots: eigen-decomposition of the Gram matrix S^T M S).
    """
    scales = np.sqrt(np.einsum("ij,ij->j", snapshots, mass @ snapshots))
    if np.any(scales == 0):
        raise ValueError("a snapshot is zero; every snapshot must have a positive M-norm")
    normalised = snapshots / scales
    gram = normalised.T @ (mass @ normalised)
    eigenvalues, vectors = np.linalg.eigh(0.5 * (gram + gram.T))
    order = np.argsort(eigenvalues)[::-1]
    eigenvalues, vectors = eigenvalues[order], vectors[:, order]
    # singular values are sqrt(eigenvalues); the Gram route squares the conditioning, so
    # the tolerance is applied to singular values and kept well above sqrt(machine eps)
    singular = np.sqrt(np.clip(eigenvalues, 0.0, None))
    keep = singular > relative_tolerance * singular[0]
    basis = normalised @ (vectors[:, keep] / singular[keep])
    # one re-orthonormalisation pass removes the round-off the Gram route leaves
    gram = basis.T @ (mass @ basis)
    factor = np.linalg.cholesky(0.5 * (gram + gram.T))
    return np.linalg.solve(factor, basis.T).T


def damped_eigenvalues(
    stiffness: sp.spmatrix, damping: sp.spmatrix, mass: sp.spmatrix, count: int, tolerance: float = 1e-12
) -> np.ndarray:
    """The ``count`` eigenvalues lambda (1/s) of (lambda^2 M + lambda C + K) x = 0 nearest 0 (SLEPc PEP).

    Complex-conjugate pairs are both returned, sorted by |lambda|; for an underdamped mode
    omega = |lambda| and the damping ratio is -Re(lambda) / |lambda|.
    """
    pep = SLEPc.PEP().create(PETSc.COMM_SELF)
    matrices = [petsc_matrix(m) for m in (stiffness, damping, mass)]
    pep.setOperators(matrices)
    pep.setProblemType(SLEPc.PEP.ProblemType.GENERAL)
    pep.setDimensions(nev=count)
    pep.setTarget(0.0)
    pep.setWhichEigenpairs(SLEPc.PEP.Which.TARGET_MAGNITUDE)
    pep.setTolerances(tolerance, 500)
    st = pep.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.getKSP().setType(PETSc.KSP.Type.PREONLY)
    st.getKSP().getPC().setType(PETSc.PC.Type.LU)
    pep.solve()
    converged = pep.getConverged()
    if converged < count:
        raise RuntimeError(f"SLEPc PEP converged {converged} of the {count} requested eigenvalues")
    eigenvalues = np.array([pep.getEigenpair(i) for i in range(converged)], dtype=complex)
    for obj in (pep, *matrices):
        obj.destroy()
    return eigenvalues[np.argsort(np.abs(eigenvalues), kind="stable")][:count]
