"""The portal frame's tetrahedral mesh (gmsh), with cell tags for columns vs beam and facet tags.

Dimensions are centre-line ones: the column axes stand at x = 0 and x = span, the beam
axis runs at y = height, so height 1 m and span 1 m are the distances between member axes
(the usual frame-model convention). Every member has a square section ``section`` x
``section`` (m), extruded along z in [0, section]. The beam solid runs over the whole
outer width, [-a/2, span + a/2], so the two knee blocks belong to the beam (``k_b``); the
columns run from the clamped base y = 0 up to the underside of the beam, y = height - a/2.

The solid is assembled from boxes cut at the load-patch edges and fragmented, so that the
patches are unions of mesh facets and their loads are exact:

- patch L: outer face of the left column, x = -a/2, the top ``patch_length`` m of the frame;
- patch D: top face of the beam, y = height + a/2, centred at midspan;
- patch R: outer face of the right column, x = span + a/2, the top ``patch_length`` m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COLUMNS = 1  # cell tag
BEAM = 2  # cell tag
BASE = 10  # facet tag: clamped column feet, y = 0
PATCH_L = 11  # facet tags of the load patches
PATCH_D = 12
PATCH_R = 13


@dataclass
class FrameMesh:
    mesh: object  # dolfinx.mesh.Mesh
    cell_tags: object  # dolfinx.mesh.MeshTags, COLUMNS / BEAM
    facet_tags: object  # dolfinx.mesh.MeshTags, BASE / PATCH_*


def build_frame_mesh(
    height: float = 1.0,
    span: float = 1.0,
    section: float = 0.04,
    patch_length: float = 0.25,
    mesh_size: float = 0.035,
) -> FrameMesh:
    """Mesh the portal frame with linear tetrahedra of target size ``mesh_size`` (m)."""
    import dolfinx_solver  # noqa: F401

    import gmsh
    from dolfinx.io import gmsh as gmsh_io
    from mpi4py import MPI

    a = section
    top = height + a / 2  # top face of the beam
    cut = top - patch_length  # lower edge of the column patches
    if not 0 < cut < height - a / 2:
        raise ValueError(f"patch_length {patch_length} m does not fit on a column of height {height} m")
    mid_lo, mid_hi = span / 2 - patch_length / 2, span / 2 + patch_length / 2
    if not a / 2 < mid_lo:
        raise ValueError(f"patch_length {patch_length} m does not fit on a beam of span {span} m")

    started_here = not gmsh.isInitialized()
    if started_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("portal_frame")
        occ = gmsh.model.occ

        def box(x0, x1, y0, y1):
            return occ.addBox(x0, y0, 0.0, x1 - x0, y1 - y0, a)

        column_boxes = [
            box(-a / 2, a / 2, 0.0, cut),
            box(-a / 2, a / 2, cut, height - a / 2),
            box(span - a / 2, span + a / 2, 0.0, cut),
            box(span - a / 2, span + a / 2, cut, height - a / 2),
        ]
        beam_boxes = [
            box(-a / 2, mid_lo, height - a / 2, top),
            box(mid_lo, mid_hi, height - a / 2, top),
            box(mid_hi, span + a / 2, height - a / 2, top),
        ]
        occ.fragment([(3, t) for t in column_boxes], [(3, t) for t in beam_boxes])
        occ.synchronize()

        def centre(dim, tag):
            return np.array(occ.getCenterOfMass(dim, tag))

        columns, beam = [], []
        for _, tag in gmsh.model.getEntities(3):
            c = centre(3, tag)
            (beam if c[1] > height - a / 2 else columns).append(tag)
        gmsh.model.addPhysicalGroup(3, columns, COLUMNS, name="columns")
        gmsh.model.addPhysicalGroup(3, beam, BEAM, name="beam")

        groups = {BASE: [], PATCH_L: [], PATCH_D: [], PATCH_R: []}
        eps = 1e-6 * max(height, span)
        for _, tag in gmsh.model.getEntities(2):
            c = centre(2, tag)
            if abs(c[1]) < eps:
                groups[BASE].append(tag)
            elif abs(c[0] + a / 2) < eps and c[1] > cut:
                groups[PATCH_L].append(tag)
            elif abs(c[0] - span - a / 2) < eps and c[1] > cut:
                groups[PATCH_R].append(tag)
            elif abs(c[1] - top) < eps and mid_lo < c[0] < mid_hi:
                groups[PATCH_D].append(tag)
        names = {BASE: "base", PATCH_L: "patch_L", PATCH_D: "patch_D", PATCH_R: "patch_R"}
        for tag, surfaces in groups.items():
            if not surfaces:
                raise RuntimeError(f"frame mesh: no surface found for {names[tag]}")
            gmsh.model.addPhysicalGroup(2, surfaces, tag, name=names[tag])

        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)  # Delaunay, deterministic
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.mesh.generate(3)
        data = gmsh_io.model_to_mesh(gmsh.model, MPI.COMM_SELF, 0, gdim=3)
        return FrameMesh(data.mesh, data.cell_tags, data.facet_tags)
    finally:
        gmsh.model.remove()
        if started_here:
            gmsh.finalize()
