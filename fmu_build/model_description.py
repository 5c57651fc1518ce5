"""modelDescription.xml of a cogmech FMU (FMI 2.0 Co-Simulation).

The capabilities declared here are the ones the runtime implements: FMU state get/set
and serialization, variable communication step size; no directional derivatives, no
input interpolation, no asynchronous steps.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping

from fmu_build.model_data import ModelData
from fmu_build.variables import ModelVariable

# SI base-unit exponents of the units the models use; other units are declared by name.
BASE_UNITS = {
    "m": {"m": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Hz": {"s": -1},
    "1/s": {"s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg/m3": {"kg": 1, "m": -3},
    "1": {},
}

LOG_CATEGORIES = {
    "logStatusError": "errors: wrong call sequences, values out of range, invalid steps (always logged)",
    "logCalls": "a trace of the FMI calls (when logging is on)",
}


def xml_number(value: float) -> str:
    return repr(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))


def model_description(
    data: ModelData,
    description: str,
    source_files: tuple[str, ...],
    default_experiment: Mapping[str, float],
    generation_tool: str = "cogmech",
) -> str:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": data.model_identifier,
            "guid": data.guid,
            "description": description,
            "generationTool": generation_tool,
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    _co_simulation(root, data.model_identifier, source_files)
    unit_definitions(root, data.variables)
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {k: xml_number(v) for k, v in default_experiment.items()})
    outputs = _model_variables(root, data.variables)
    structure = ET.SubElement(root, "ModelStructure")
    for section in ("Outputs", "InitialUnknowns"):
        element = ET.SubElement(structure, section)
        for index in outputs:
            ET.SubElement(element, "Unknown", {"index": str(index)})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _co_simulation(root: ET.Element, model_identifier: str, source_files: tuple[str, ...]) -> None:
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": model_identifier,
            "needsExecutionTool": "false",
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",  # the standard's spelling
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", {"name": name})


def unit_definitions(root: ET.Element, variables) -> None:
    """<UnitDefinitions>: every unit the variables name, with its SI base-unit exponents when known."""
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.unit is not None}):
        unit = ET.SubElement(units, "Unit", {"name": name})
        if name in BASE_UNITS:
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[name].items()})


def variable_attributes(vr: int, v: ModelVariable) -> dict[str, str]:
    """The attributes a variable has in either FMI version: name, value reference, causality, ..."""
    attributes = {
        "name": v.name,
        "valueReference": str(vr),
        "description": v.description,
        "causality": v.causality,
        "variability": v.variability,
    }
    if v.causality == "output":
        attributes["initial"] = "calculated"
    return attributes


def _model_variables(root: ET.Element, variables) -> list[int]:
    """<ModelVariables>; returns the ModelStructure indices (from 1) of the outputs."""
    element = ET.SubElement(root, "ModelVariables")
    outputs = []
    for vr, v in enumerate(variables):
        if v.causality == "output":
            outputs.append(vr + 1)
        scalar = ET.SubElement(element, "ScalarVariable", variable_attributes(vr, v))
        typed = {}
        if v.unit is not None and v.type == "Real":
            typed["unit"] = v.unit
        for key in ("start", "min", "max"):
            value = getattr(v, key)
            if value is not None:
                typed[key] = repr(int(value)) if v.type == "Integer" else repr(float(value))
        ET.SubElement(scalar, v.type, typed)
    return outputs
