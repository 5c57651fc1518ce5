"""A structure file -> its full-order model -> a static modal ROM validated against it.

``build_structure_rom(path)`` reads the file (``structure_loader``), assembles the model
from its source (``gmsh_source``, ``calculix_source``, ``matrix_source``: one
``AssembledStructure``), resolves the inputs and outputs on it (``structure_inputs``),
and reduces it (``structure_rom``). The mode count is ``[rom] modes`` if given, else the
fewest n that meets ``[rom] tolerance`` in every validation case
(``structure_validation``), found by bisection; the modes computed start at
``INITIAL_MODES`` and double until the largest truncation passes.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fmu_build.structure_file import Structure, StructureError
from fmu_build.structure_inputs import StructureInputs, structure_inputs
from fmu_build.structure_loader import load_structure
from fmu_build.structure_rom import StructureStaticROM, reduce_support
from fmu_build.structure_validation import FullOrderReference, relative_errors, rom_outputs, stiffness_points
from fmu_build.structure_variables import interface_metadata

INITIAL_MODES = 32


def assemble(structure: Structure, source: str):
    """The structure's full-order model, from whichever source its ``[model]`` names."""
    if structure.model.source == "calculix":
        from fmu_build.calculix_source import calculix_structure

        return calculix_structure(structure, source)
    if structure.model.source == "matrices":
        from fmu_build.matrix_source import matrix_structure

        return matrix_structure(structure, source)
    from fmu_build.gmsh_source import gmsh_structure

    return gmsh_structure(structure, source)


def build_structure_rom(path: str | Path) -> tuple[StructureStaticROM, dict]:
    """The ROM of the structure file at ``path`` and its validation report; a ``StructureError`` for the user."""
    started = time.perf_counter()
    structure = load_structure(path)
    source = str(path)
    if structure.analysis.kind != "static":  # fmu_build.structure_newmark builds those
        raise StructureError(f"{source}: analysis.kind: this builds static structures; 'newmark' is another build")
    model = assemble(structure, source)
    inputs = structure_inputs(structure, model, source)
    assembled = time.perf_counter()
    groups = tuple(model.stiffness_groups)
    ranges = np.array([entry.range for entry in structure.stiffness], dtype=float).reshape(-1, 2)
    weight = structure.mass.mass * structure.mass.gravity if structure.mass else 0.0
    gravity = structure.self_weight.gravity if structure.self_weight else 0.0
    points = stiffness_points(ranges)
    reference = FullOrderReference.compute(model, inputs, groups, points, weight, gravity)
    max_modes = min(len(inputs.free(s, model.n_dofs)) for s in range(len(inputs.supports))) - 1

    def errors_of(rom):
        predicted = rom_outputs(rom, inputs, points, weight, gravity)
        return relative_errors(predicted, reference.outputs, inputs.quantities, structure.rom.signal_floor)

    def reduced(count: int) -> StructureStaticROM:
        return _reduce(model, inputs, groups, ranges, min(count, max_modes))

    tolerance = structure.rom.tolerance
    if structure.rom.modes is not None and structure.rom.modes > max_modes:  # as the Newmark build
        raise StructureError(
            f"{source}: rom.modes: {structure.rom.modes} modes, but the model has {max_modes + 1} free DOFs "
            f"(under the support that fixes the most): at most {max_modes}"
        )
    if structure.rom.modes is not None:
        rom = reduced(structure.rom.modes)
    else:
        rom = _fewest_modes(reduced, errors_of, tolerance, max_modes)
    errors = errors_of(rom)
    report_options = {"tolerance": tolerance, "signal_floor": structure.rom.signal_floor}
    from fmu_build.structure_validation import validation_report

    report = validation_report(rom, inputs, reference, errors, report_options)
    report = {
        "structure": Path(path).stem,
        "structure_file": str(Path(path).resolve()),
        "model": {**model.description, "dofs": model.n_dofs},
        "free_dofs": {s: len(inputs.free(i, model.n_dofs)) for i, s in enumerate(inputs.supports)},
        **report,
        "timings_s": {"assembly": assembled - started, "total": time.perf_counter() - started},
    }
    # the file's names and start values travel with the ROM: its FMU is a function of the .rom.npz alone
    return replace(rom, metadata={**rom.metadata, **interface_metadata(structure)}), report


def _fewest_modes(reduced, errors_of, tolerance: float, max_modes: int) -> StructureStaticROM:
    """The fewest modes that meet ``tolerance`` in every case, by bisection within the modes computed.

    The static modal error falls with the mode count (not strictly at every count), so
    bisection finds the smallest passing count to within that; the report is computed
    at the count chosen, so it states what was delivered.
    """
    count = min(INITIAL_MODES, max_modes)
    while True:
        rom = reduced(count)

        def passes(n: int, rom=rom) -> bool:
            return bool(np.all(errors_of(rom.truncated(n)) <= tolerance))

        if passes(rom.n_modes):
            low, high = 0, rom.n_modes  # passes(high) holds, passes(low) is assumed not to
            while high - low > 1:
                middle = (low + high) // 2
                low, high = (low, middle) if passes(middle) else (middle, high)
            return rom.truncated(high)
        if count >= max_modes:
            return rom  # no truncation meets the tolerance: the report says so
        count = min(2 * count, max_modes)


def _reduce(model, inputs: StructureInputs, groups, ranges, count: int) -> StructureStaticROM:
    bases = [reduce_support(model, inputs, s, count) for s in range(len(inputs.supports))]
    stacked = {key: np.stack([basis[key] for basis in bases]) for key in bases[0]}
    return StructureStaticROM(
        supports=inputs.supports,
        **stacked,
        outputs=inputs.outputs,
        loads=inputs.loads,
        positions=inputs.positions,
        groups=groups,
        group_ranges=ranges,
    )


def structure_identifier(path: str | Path) -> str:
    """A C identifier from the structure file's name (the FMU's model identifier)."""
    name = "".join(c if c.isalnum() or c == "_" else "_" for c in Path(path).stem)
    return name if name and not name[0].isdigit() else f"structure_{name}"


__all__ = ["StructureError", "build_structure_rom", "structure_identifier"]
