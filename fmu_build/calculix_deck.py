"""A CalculiX / Abaqus input deck read (its model definition), and the decks the build derives from it.

What is read: ``*NODE`` (with ``NSET=``), ``*ELEMENT`` (``TYPE=`` one of ``ELEMENT_NODES``,
``ELSET=``), ``*NSET`` and ``*ELSET`` (ids, other sets' names, or ``GENERATE``),
``*MATERIAL`` with ``*ELASTIC`` (isotropic) and ``*DENSITY``, ``*SOLID SECTION``. What is
passed over: ``*HEADING``, ``*BOUNDARY`` and every ``*STEP ... *END STEP`` block -- the
supports, loads and analysis are the structure file's. Anything else is refused, naming
its line: the build would otherwise compute a model that is not the deck's.

CalculiX upper-cases set names; so does this reader, and names are looked up in upper case.

The derived deck (``write_matrix_deck``) holds the nodes, a chosen subset of the elements
and their sections, and one step, ``*FREQUENCY, SOLVER=MATRIXSTORAGE``: ccx then writes
the stiffness and mass matrices of exactly those elements (``calculix_source``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmu_build.structure_file import StructureError

# solid element types whose matrices ccx assembles as written, and their node counts
ELEMENT_NODES = {"C3D4": 4, "C3D10": 10, "C3D6": 6, "C3D15": 15, "C3D8": 8, "C3D20": 20, "C3D20R": 20}
IGNORED = {"HEADING", "BOUNDARY"}  # model-definition keywords the structure file replaces


@dataclass(frozen=True)
class DeckMaterial:
    young_modulus: float  # in the deck's units (MPa for mm-t-s)
    poisson_ratio: float
    density: float | None  # in the deck's units (t/mm^3 for mm-t-s)
    line: int  # of its *MATERIAL


@dataclass
class CalculixDeck:
    path: Path
    node_ids: np.ndarray  # (N,)
    node_coordinates: np.ndarray  # (N, 3), the deck's length unit
    elements: dict[int, tuple[str, tuple[int, ...]]]  # id -> (type, connectivity)
    node_sets: dict[str, np.ndarray] = field(default_factory=dict)
    element_sets: dict[str, np.ndarray] = field(default_factory=dict)
    materials: dict[str, DeckMaterial] = field(default_factory=dict)
    sections: list[tuple[str, str]] = field(default_factory=list)  # (element set, material)

    def element_types(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for kind, _ in self.elements.values():
            counts[kind] = counts.get(kind, 0) + 1
        return counts


@dataclass
class _Card:
    keyword: str  # upper case, e.g. "SOLID SECTION"
    parameters: dict[str, str]  # upper-case keys; values as written (upper-cased for names)
    line: int
    data: list[tuple[int, list[str]]]  # (line, fields)


def read_deck(path: str | Path) -> CalculixDeck:
    """Read the deck's model definition; a ``StructureError`` names the line of what cannot be read."""
    path = Path(path)
    reader = _DeckReader(path)
    for card in _cards(path):
        reader.take(card)
    return reader.finish()


def _cards(path: Path) -> list[_Card]:
    cards: list[_Card] = []
    in_step = False
    for number, raw in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("**"):
            continue
        if line.startswith("*"):
            keyword, parameters = _keyword_line(line)
            if keyword == "STEP":
                in_step = True
            elif keyword == "END STEP":
                in_step = False
                continue
            if in_step:
                continue
            if keyword == "INCLUDE":
                raise StructureError(f"{path}:{number}: *INCLUDE is not supported; paste the included file in")
            cards.append(_Card(keyword, parameters, number, []))
        elif not in_step:
            if not cards:
                raise StructureError(f"{path}:{number}: data before the first keyword")
            cards[-1].data.append((number, [f.strip() for f in line.split(",") if f.strip()]))
    return cards


def _keyword_line(line: str) -> tuple[str, dict[str, str]]:
    parts = [p.strip() for p in line[1:].split(",")]
    parameters = {}
    for part in parts[1:]:
        if part:
            key, _, value = part.partition("=")
            parameters[key.strip().upper()] = value.strip()
    return " ".join(parts[0].upper().split()), parameters


class _DeckReader:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.nodes: dict[int, tuple[float, float, float]] = {}
        self.elements: dict[int, tuple[str, tuple[int, ...]]] = {}
        self.node_sets: dict[str, list[int]] = {}
        self.element_sets: dict[str, list[int]] = {}
        self.materials: dict[str, DeckMaterial] = {}
        self.material: tuple[str, int] | None = None  # the open *MATERIAL: name, line
        self.elastic: dict[str, tuple[float, float]] = {}
        self.density: dict[str, float] = {}
        self.sections: list[tuple[str, str, int]] = []
        self.declared: list[tuple[str, int]] = []  # every *MATERIAL: name, line

    def where(self, line: int) -> str:
        return f"{self.path}:{line}"

    def take(self, card: _Card) -> None:
        handlers = {
            "NODE": self._node,
            "ELEMENT": self._element,
            "NSET": self._set,
            "ELSET": self._set,
            "MATERIAL": self._material,
            "ELASTIC": self._elastic,
            "DENSITY": self._density,
            "SOLID SECTION": self._section,
        }
        if card.keyword in IGNORED:
            return
        if card.keyword not in handlers:
            raise StructureError(
                f"{self.where(card.line)}: *{card.keyword} is not supported (supported: "
                f"{', '.join('*' + k for k in handlers)}; *BOUNDARY and *STEP blocks are passed over)"
            )
        if card.keyword not in ("ELASTIC", "DENSITY", "MATERIAL"):
            self.material = None  # a material's cards end at the next other keyword
        handlers[card.keyword](card)

    def _numbers(self, line: int, fields: list[str], kind=float) -> list:
        try:
            return [kind(f) for f in fields]
        except ValueError:
            raise StructureError(f"{self.where(line)}: expected numbers, got {', '.join(fields)}") from None

    def _node(self, card: _Card) -> None:
        ids = []
        for line, fields in card.data:
            values = self._numbers(line, fields)
            if len(values) < 4:
                raise StructureError(f"{self.where(line)}: a *NODE line is: id, x, y, z")
            node = int(values[0])
            self.nodes[node] = (values[1], values[2], values[3])
            ids.append(node)
        if "NSET" in card.parameters:
            self.node_sets.setdefault(card.parameters["NSET"].upper(), []).extend(ids)

    def _element(self, card: _Card) -> None:
        kind = card.parameters.get("TYPE", "").upper()
        if kind not in ELEMENT_NODES:
            raise StructureError(
                f"{self.where(card.line)}: element type {kind or '(none)'} is not supported; "
                f"supported: {', '.join(ELEMENT_NODES)}"
            )
        count, pending, ids = ELEMENT_NODES[kind] + 1, [], []
        for line, fields in card.data:  # an element may continue over several lines
            pending += self._numbers(line, fields, int)
            if len(pending) >= count:
                self.elements[pending[0]] = (kind, tuple(pending[1:count]))
                ids.append(pending[0])
                pending = []
        if pending:
            raise StructureError(f"{self.where(card.data[-1][0])}: a {kind} element needs {count - 1} nodes")
        if "ELSET" in card.parameters:
            self.element_sets.setdefault(card.parameters["ELSET"].upper(), []).extend(ids)

    def _set(self, card: _Card) -> None:
        kind = card.keyword
        name = card.parameters.get(kind, "").upper()
        if not name:
            raise StructureError(f"{self.where(card.line)}: *{kind} needs {kind}=NAME")
        sets = self.node_sets if kind == "NSET" else self.element_sets
        members = sets.setdefault(name, [])
        for line, fields in card.data:
            if "GENERATE" in card.parameters:
                start, stop, *step = self._numbers(line, fields, int)
                members.extend(range(start, stop + 1, step[0] if step else 1))
                continue
            for value in fields:
                if value.lstrip("-").isdigit():
                    members.append(int(value))
                elif value.upper() in sets:
                    members.extend(sets[value.upper()])
                else:
                    raise StructureError(f"{self.where(line)}: *{kind} {name}: no set or id {value!r}")

    def _material(self, card: _Card) -> None:
        name = card.parameters.get("NAME", "").upper()
        if not name:
            raise StructureError(f"{self.where(card.line)}: *MATERIAL needs NAME=")
        self.material = (name, card.line)
        self.declared.append((name, card.line))

    def _material_data(self, card: _Card, count: int) -> tuple[str, list[float]]:
        if self.material is None:
            raise StructureError(f"{self.where(card.line)}: *{card.keyword} outside a *MATERIAL")
        if not card.data:
            raise StructureError(f"{self.where(card.line)}: *{card.keyword} has no data line")
        line, fields = card.data[0]
        values = self._numbers(line, fields)
        if len(values) < count:
            raise StructureError(f"{self.where(line)}: *{card.keyword} needs {count} value(s)")
        return self.material[0], values

    def _elastic(self, card: _Card) -> None:
        kind = card.parameters.get("TYPE", "ISO").upper()
        if kind != "ISO" or len(card.data) != 1:
            raise StructureError(f"{self.where(card.line)}: only isotropic, temperature-free *ELASTIC is supported")
        name, values = self._material_data(card, 2)
        self.elastic[name] = (values[0], values[1])

    def _density(self, card: _Card) -> None:
        name, values = self._material_data(card, 1)
        self.density[name] = values[0]

    def _section(self, card: _Card) -> None:
        elset, material = card.parameters.get("ELSET", "").upper(), card.parameters.get("MATERIAL", "").upper()
        if not elset or not material:
            raise StructureError(f"{self.where(card.line)}: *SOLID SECTION needs ELSET= and MATERIAL=")
        self.sections.append((elset, material, card.line))

    def finish(self) -> CalculixDeck:
        if not self.nodes or not self.elements:
            raise StructureError(f"{self.path}: the deck has no {'*NODE' if not self.nodes else '*ELEMENT'} data")
        for name, line in self.declared:
            if name not in self.elastic:
                raise StructureError(f"{self.where(line)}: material {name} has no *ELASTIC")
            self.materials[name] = DeckMaterial(*self.elastic[name], self.density.get(name), line)
        self._check_sections()
        ids = np.array(sorted(self.nodes))
        return CalculixDeck(
            self.path,
            ids,
            np.array([self.nodes[i] for i in ids], dtype=float),
            self.elements,
            {k: np.unique(v) for k, v in self.node_sets.items()},
            {k: np.unique(v) for k, v in self.element_sets.items()},
            self.materials,
            [(elset, material) for elset, material, _ in self.sections],
        )

    def _check_sections(self) -> None:
        covered: set[int] = set()
        for elset, material, line in self.sections:
            if elset not in self.element_sets:
                raise StructureError(f"{self.where(line)}: *SOLID SECTION: no element set {elset}")
            if material not in self.materials:
                raise StructureError(f"{self.where(line)}: *SOLID SECTION: no material {material}")
            if self.materials[material].density is None:
                raise StructureError(
                    f"{self.where(self.materials[material].line)}: material {material} has no *DENSITY; "
                    "the mass matrix needs one"
                )
            covered.update(self.element_sets[elset])
        missing = sorted(set(self.elements) - covered)
        if missing:
            raise StructureError(f"{self.path}: element {missing[0]} has no *SOLID SECTION")


def write_matrix_deck(deck: CalculixDeck, path: Path, elements: np.ndarray) -> None:
    """A deck of all nodes and the given ``elements`` (ids) whose one step makes ccx store K and M."""
    chosen = {int(e) for e in elements}
    lines = ["** derived by cogmech from " + str(deck.path), "*NODE"]
    lines += [f"{i}, {x!r}, {y!r}, {z!r}" for i, (x, y, z) in zip(deck.node_ids, deck.node_coordinates.tolist())]
    by_type: dict[str, list[int]] = {}
    for element in sorted(chosen):
        by_type.setdefault(deck.elements[element][0], []).append(element)
    for kind, ids in by_type.items():
        lines.append(f"*ELEMENT, TYPE={kind}, ELSET=CM_{kind}")
        for element in ids:
            numbers = [element, *deck.elements[element][1]]
            # at most 16 entries per line, as the Abaqus format allows
            chunks = [numbers[k : k + 15] for k in range(0, len(numbers), 15)]
            lines += [
                ", ".join(map(str, chunk)) + ("," if k < len(chunks) - 1 else "") for k, chunk in enumerate(chunks)
            ]
    for name, material in deck.materials.items():
        lines += [f"*MATERIAL, NAME={name}", "*ELASTIC", f"{material.young_modulus!r}, {material.poisson_ratio!r}"]
        lines += ["*DENSITY", f"{material.density!r}"]
    for k, (elset, material) in enumerate(deck.sections):
        members = [e for e in deck.element_sets[elset].tolist() if e in chosen]
        if members:
            lines.append(f"*ELSET, ELSET=CM_SECTION{k}")
            lines += [", ".join(map(str, members[j : j + 16])) for j in range(0, len(members), 16)]
            lines.append(f"*SOLID SECTION, ELSET=CM_SECTION{k}, MATERIAL={material}")
    lines += ["*STEP", "*FREQUENCY, SOLVER=MATRIXSTORAGE", "*END STEP", ""]
    path.write_text("\n".join(lines))
