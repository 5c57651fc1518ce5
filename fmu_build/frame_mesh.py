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

    layout = _Layout(height, span, section, patch_length)
    started_here = not gmsh.isInitialized()
    if started_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("portal_frame")
        _build_solid(gmsh.model.occ, layout)
        gmsh.model.occ.synchronize()
        _tag_members(gmsh.model, layout)
        _tag_surfaces(gmsh.model, layout)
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


@dataclass(frozen=True)
class _Layout:
    """The frame's dimensions (m) and the coordinates of the cuts at the patch edges."""

    height: float
    span: float
    a: float  # section side
    patch_length: float

    def __post_init__(self) -> None:
        if not 0 < self.cut < self.height - self.a / 2:
            raise ValueError(f"patch_length {self.patch_length} m does not fit on a column of height {self.height} m")
        if not self.a / 2 < self.mid_lo:
            raise ValueError(f"patch_length {self.patch_length} m does not fit on a beam of span {self.span} m")

    @property
    def top(self) -> float:
        """The top face of the beam."""
        return self.height + self.a / 2

    @property
    def cut(self) -> float:
        """The lower edge of the column patches."""
        return self.top - self.patch_length

    @property
    def mid_lo(self) -> float:
        return self.span / 2 - self.patch_length / 2

    @property
    def mid_hi(self) -> float:
        return self.span / 2 + self.patch_length / 2


def _build_solid(occ, f: _Layout) -> None:
    """Columns and beam as boxes cut at the patch edges, fragmented into one conforming solid."""
    a = f.a

    def box(x0, x1, y0, y1):
        return occ.addBox(x0, y0, 0.0, x1 - x0, y1 - y0, a)

    column_boxes = [
        box(-a / 2, a / 2, 0.0, f.cut),
        box(-a / 2, a / 2, f.cut, f.height - a / 2),
        box(f.span - a / 2, f.span + a / 2, 0.0, f.cut),
        box(f.span - a / 2, f.span + a / 2, f.cut, f.height - a / 2),
    ]
    beam_boxes = [
        box(-a / 2, f.mid_lo, f.height - a / 2, f.top),
        box(f.mid_lo, f.mid_hi, f.height - a / 2, f.top),
        box(f.mid_hi, f.span + a / 2, f.height - a / 2, f.top),
    ]
    occ.fragment([(3, t) for t in column_boxes], [(3, t) for t in beam_boxes])


def _centre(model, dim: int, tag: int) -> np.ndarray:
    return np.array(model.occ.getCenterOfMass(dim, tag))


def _tag_members(model, f: _Layout) -> None:
    """Cell tags: the volumes above the underside of the beam are beam (the knees included)."""
    columns, beam = [], []
    for _, tag in model.getEntities(3):
        (beam if _centre(model, 3, tag)[1] > f.height - f.a / 2 else columns).append(tag)
    model.addPhysicalGroup(3, columns, COLUMNS, name="columns")
    model.addPhysicalGroup(3, beam, BEAM, name="beam")


def _tag_surfaces(model, f: _Layout) -> None:
    """Facet tags: the clamped base and the three load patches."""
    groups = {BASE: [], PATCH_L: [], PATCH_D: [], PATCH_R: []}
    eps = 1e-6 * max(f.height, f.span)
    for _, tag in model.getEntities(2):
        c = _centre(model, 2, tag)
        if abs(c[1]) < eps:
            groups[BASE].append(tag)
        elif abs(c[0] + f.a / 2) < eps and c[1] > f.cut:
            groups[PATCH_L].append(tag)
        elif abs(c[0] - f.span - f.a / 2) < eps and c[1] > f.cut:
            groups[PATCH_R].append(tag)
        elif abs(c[1] - f.top) < eps and f.mid_lo < c[0] < f.mid_hi:
            groups[PATCH_D].append(tag)
    names = {BASE: "base", PATCH_L: "patch_L", PATCH_D: "patch_D", PATCH_R: "patch_R"}
    for tag, surfaces in groups.items():
        if not surfaces:
            raise RuntimeError(f"frame mesh: no surface found for {names[tag]}")
        model.addPhysicalGroup(2, surfaces, tag, name=names[tag])
