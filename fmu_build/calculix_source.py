"""A CalculiX deck as an ``AssembledStructure``: ccx assembles K and M, one run per stiffness group.

ccx (CalculiX 2.x, Debian's ``calculix-ccx``) stores the matrices of a deck whose step is
``*FREQUENCY, SOLVER=MATRIXSTORAGE``: ``job.sti`` (K) and ``job.mas`` (M) as
``row col value`` lines of one triangle, 1-based, and ``job.dof`` the ``node.direction``
of every row. With no ``*BOUNDARY`` in the derived deck no DOF is removed, so the same
matrices serve every support.

Stiffness groups, by linearity of assembly: K_i is the matrix of a deck holding only the
elements of group i (its element sets), and K_0 that of the elements of no group, so
K(k) = K_0 + sum k_i K_i has no subtraction in it; the only rounding is ccx's output,
14 significant digits per entry (relative 5e-14). M comes from the deck of all elements.

The decks are written into a private temporary directory, never beside the user's deck.
Units: "SI" as written; "mm-t-s" (mm, tonne, s, N, MPa) is converted to SI here:
K (N/mm) x 1e3, M (t) x 1e3, coordinates (mm) x 1e-3.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from fmu_build.assembled_structure import AssembledStructure, check_group_names
from fmu_build.calculix_deck import CalculixDeck, read_deck, write_matrix_deck
from fmu_build.structure_file import Structure, StructureError

INSTALL_HINT = "install it with `apt-get install calculix-ccx` (Debian/Ubuntu) or put ccx on PATH"
UNIT_SCALES = {"SI": (1.0, 1.0, 1.0), "mm-t-s": (1e3, 1e3, 1e-3)}  # stiffness, mass, length factors to SI


def calculix_structure(structure: Structure, source: str) -> AssembledStructure:
    """Read ``structure.model.file``, run ccx on its derived decks, and return the SI model."""
    model = structure.model
    ccx = shutil.which("ccx")
    if ccx is None:
        raise StructureError(f"{source}: model.source: CalculiX's ccx is not installed; {INSTALL_HINT}")
    try:
        deck = read_deck(model.file or "")
    except StructureError as error:  # names the deck's line; say which structure file and key led there
        raise StructureError(f"{source}: model.file: {error}") from None
    groups = group_elements(deck, structure, source)
    grouped = np.concatenate([*groups.values(), np.zeros(0, int)])
    rest = np.setdiff1d(np.array(sorted(deck.elements)), grouped)
    k_scale, m_scale, length_scale = UNIT_SCALES[model.units]
    with tempfile.TemporaryDirectory(prefix="cogmech-ccx-") as scratch:
        run = _Runner(ccx, Path(scratch), model.timeout, source)
        dofs, stiffness_all, mass = run.matrices("all", deck, np.array(sorted(deck.elements)))
        index = {dof: j for j, dof in enumerate(dofs)}
        group_matrices = {name: run.mapped(name, deck, elements, index) for name, elements in groups.items()}
        base = run.mapped("base", deck, rest, index) if groups else stiffness_all
    coordinates = dict(zip(deck.node_ids.tolist(), deck.node_coordinates * length_scale))
    nodes = np.array([node for node, _ in dofs])
    return AssembledStructure(
        stiffness_base=(k_scale * base).tocsr(),
        stiffness_groups={name: (k_scale * m).tocsr() for name, m in group_matrices.items()},
        mass=(m_scale * mass).tocsr(),
        nodes=nodes,
        directions=np.array([d for _, d in dofs]),
        coordinates=np.array([coordinates[n] for n in nodes.tolist()]),
        node_sets=dict(deck.node_sets),
        element_groups=tuple(deck.element_sets),
        description={
            "source": "calculix",
            "file": str(deck.path),
            "elements": deck.element_types(),
            "nodes": len(deck.node_ids),
            "units": model.units,
        },
    )


def group_elements(deck: CalculixDeck, structure: Structure, source: str) -> dict[str, np.ndarray]:
    """The elements of every ``[[stiffness]]`` entry (a union of element sets); the groups must not overlap."""
    check_group_names(structure, deck.element_sets, f"element set in {deck.path.name}", source, str.upper)
    groups: dict[str, np.ndarray] = {}
    owner: dict[int, int] = {}
    for i, entry in enumerate(structure.stiffness):
        members = [deck.element_sets[name.upper()] for name in entry.groups]
        elements = np.unique(np.concatenate(members))
        for element in elements.tolist():
            if element in owner:
                raise StructureError(
                    f"{source}: stiffness[{i}].groups: element {element} is also in stiffness[{owner[element]}]; "
                    "the groups of different multipliers must not overlap"
                )
            owner[element] = i
        groups[entry.name] = elements
    return groups


class _Runner:
    """ccx on derived decks in one scratch directory."""

    def __init__(self, ccx: str, scratch: Path, timeout: float, source: str) -> None:
        self.ccx, self.scratch, self.timeout, self.source = ccx, scratch, timeout, source

    def matrices(
        self, job: str, deck: CalculixDeck, elements: np.ndarray
    ) -> tuple[list[tuple[int, int]], sp.csr_matrix, sp.csr_matrix]:
        """ccx's (node, direction) per row, K and M of a deck of ``elements``."""
        write_matrix_deck(deck, self.scratch / f"{job}.inp", elements)
        self._run(job)
        dofs = [_dof(text) for text in (self.scratch / f"{job}.dof").read_text().split()]
        return dofs, self._matrix(job, "sti", len(dofs)), self._matrix(job, "mas", len(dofs))

    def mapped(self, job: str, deck: CalculixDeck, elements: np.ndarray, index: dict) -> sp.csr_matrix:
        """K of ``elements`` in the rows of the deck of all elements (``index``: (node, direction) -> row)."""
        n = len(index)
        if len(elements) == 0:
            return sp.csr_matrix((n, n))
        dofs, stiffness, _ = self.matrices(job, deck, elements)
        rows = np.array([index[dof] for dof in dofs])
        coo = stiffness.tocoo()
        return sp.coo_matrix((coo.data, (rows[coo.row], rows[coo.col])), shape=(n, n)).tocsr()

    def _run(self, job: str) -> None:
        try:
            result = subprocess.run(
                [self.ccx, "-i", job], cwd=self.scratch, capture_output=True, text=True, timeout=self.timeout
            )
        except subprocess.TimeoutExpired:
            raise StructureError(
                f"{self.source}: model.timeout: ccx took more than {self.timeout:g} s; raise model.timeout"
            ) from None
        errors = [line.strip() for line in result.stdout.splitlines() if "*ERROR" in line]
        if result.returncode != 0 or errors or not (self.scratch / f"{job}.sti").is_file():
            detail = errors[0] if errors else (result.stdout.strip().splitlines() or ["no output"])[-1]
            raise StructureError(f"{self.source}: model.file: ccx could not assemble the deck: {detail}")

    def _matrix(self, job: str, suffix: str, n: int) -> sp.csr_matrix:
        entries = np.array((self.scratch / f"{job}.{suffix}").read_text().split(), dtype=float).reshape(-1, 3)
        rows, cols = entries[:, 0].astype(int) - 1, entries[:, 1].astype(int) - 1
        triangle = sp.coo_matrix((entries[:, 2], (rows, cols)), shape=(n, n)).tocsr()
        return (triangle + triangle.T - sp.diags(triangle.diagonal())).tocsr()


def _dof(text: str) -> tuple[int, int]:
    node, direction = text.split(".")
    return int(node), int(direction)
