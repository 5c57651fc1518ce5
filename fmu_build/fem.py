"""Shared DOLFINx pieces of the full-order models: linear elasticity, assembly to scipy, point rows.

Both structures are linear-elastic solids with a vector Lagrange displacement field ``u`` (m):

    stiffness    a(u, v) = integral sigma(u) : eps(v) dx,   sigma = 2 mu eps + lambda tr(eps) I
    mass         m(u, v) = integral rho u . v dx
    self-weight  w(v)    = integral rho e_g . v dx   (per m/s^2 of gravity along the unit vector e_g)

Matrices are assembled without boundary conditions and returned as scipy CSR; the
structures remove clamped degrees of freedom themselves, so that the same matrices serve
every support condition and every stiffness multiplier. Sensors and load densities are
linear functionals of the nodal vector, stored as sparse rows (``point_rows``).
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (loads MPI before dolfinx)

import dolfinx.fem
import dolfinx.geometry
import dolfinx.la
import numpy as np
import scipy.sparse as sp
import ufl

from fmu_build.material import Material


def strain(u):
    return ufl.sym(ufl.grad(u))


def stress(u, material: Material):
    eps = strain(u)
    return 2 * material.lame_mu * eps + material.lame_lambda * ufl.tr(eps) * ufl.Identity(len(u))


def stiffness_form(V, material: Material, dx=ufl.dx):
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    return ufl.inner(stress(u, material), strain(v)) * dx


def mass_form(V, material: Material, dx=ufl.dx):
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    return material.density * ufl.inner(u, v) * dx


def self_weight_form(V, material: Material, down: tuple[float, float, float], dx=ufl.dx):
    """The body force of the material's own weight per m/s^2 of gravity: integral rho down . v dx (N per m/s^2)."""
    v = ufl.TestFunction(V)
    return material.density * ufl.inner(ufl.as_vector(down), v) * dx


def assemble_csr(bilinear_form) -> sp.csr_matrix:
    """Assemble a UFL bilinear form (no boundary conditions) into a scipy CSR matrix."""
    matrix = dolfinx.fem.assemble_matrix(dolfinx.fem.form(bilinear_form))
    matrix.scatter_reverse()
    return matrix.to_scipy().tocsr()


def assemble_vector(linear_form) -> np.ndarray:
    vector = dolfinx.fem.assemble_vector(dolfinx.fem.form(linear_form))
    vector.scatter_reverse(dolfinx.la.InsertMode.add)
    return vector.array.copy()


def point_rows(V, points: np.ndarray, components: np.ndarray, weights: np.ndarray | None = None) -> sp.csr_matrix:
    """Sparse rows that evaluate components of a vector field of ``V`` at points.

    Row ``i`` returns ``weights[i] * u[components[i]](points[i])`` for a nodal vector ``u``.
    Points must lie in the mesh (on a boundary is fine); the value of a continuous field
    does not depend on which adjacent cell is used.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    components = np.asarray(components, dtype=int)
    weights = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=float)
    mesh = V.mesh
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    candidates = dolfinx.geometry.compute_collisions_points(tree, points)
    cells = dolfinx.geometry.compute_colliding_cells(mesh, candidates, points)
    scalar_element = V.ufl_element().sub_elements[0].basix_element
    cmap = mesh.geometry.cmaps[0]
    block = V.dofmap.bs
    rows, cols, values = [], [], []
    for i, point in enumerate(points):
        links = cells.links(i)
        if len(links) == 0:
            raise ValueError(f"point {point.tolist()} m is outside the mesh")
        cell = links[0]
        cell_geometry = mesh.geometry.x[mesh.geometry.dofmaps[0][cell]]
        reference = cmap.pull_back(point[None, :], cell_geometry)
        basis = scalar_element.tabulate(0, reference)[0, 0, :, 0]
        dofs = V.dofmap.cell_dofs(cell) * block + components[i]
        rows.append(np.full(len(dofs), i))
        cols.append(dofs)
        values.append(weights[i] * basis)
    size = V.dofmap.index_map.size_local * block
    matrix = sp.coo_matrix(
        (np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(len(points), size)
    )
    matrix = matrix.tocsr()
    matrix.sum_duplicates()
    matrix.data[np.abs(matrix.data) < 1e-14 * np.abs(matrix.data).max()] = 0.0  # round-off of vanishing basis values
    matrix.eliminate_zeros()
    return matrix


def dofs_on(V, marker) -> np.ndarray:
    """All degrees of freedom (every component) of nodes where ``marker(x)`` holds, x of shape (3, N)."""
    nodes = dolfinx.fem.locate_dofs_geometrical(V, marker)
    block = V.dofmap.bs
    return np.sort((nodes[:, None] * block + np.arange(block)[None, :]).ravel())
