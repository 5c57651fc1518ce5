"""The closed loop as one SSP 1.0 archive: a structure FMU, the controller FMU, their connections,
the start values as a parameter set and the communication step (docs/controller_fmu.md).

::

    SystemStructure.ssd        the system "closed_loop": components "structure" and "controller",
                               every connection, the parameter binding, the DefaultExperiment with
                               the step (OSP's FixedStepAlgorithm annotation, which libcosim reads)
    resources/structure.fmu    the structure FMU (as the run found it)
    resources/controller.fmu   the controller FMU
    resources/<component>.ssv  a component's parameter set: the structure's context inputs and parameters

Connectors are declared from the FMUs' model descriptions (fmpy's reader), with their SSP
types and units, for the variables the system connects or sets. A parameter set is bound
inside its component (libcosim applies those; it ignores a system-level binding).
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from fmu_build.atomic_file import atomic_path

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
# FMI type -> SSP connector type
SSP_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer", "Boolean": "Boolean"}


@dataclass(frozen=True)
class ClosedLoop:
    """What the archive holds. ``connections``: (start component, its output, end component, its input);
    ``start_values``: per component, variable name -> value; ``step`` (s) the communication step;
    ``stop_time`` (s) the DefaultExperiment's end."""

    structure_fmu: Path
    controller_fmu: Path
    connections: tuple[tuple[str, str, str, str], ...]
    start_values: Mapping[str, Mapping[str, float | int | bool]]
    step: float
    stop_time: float


def write_closed_loop_ssp(loop: ClosedLoop, target: str | Path) -> Path:
    """Write the archive ``target`` (write-then-rename) and return its path."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fmus = {"structure": Path(loop.structure_fmu), "controller": Path(loop.controller_fmu)}
    with tempfile.TemporaryDirectory(prefix="closed-loop-") as work, atomic_path(target) as partial:
        ssd = Path(work) / "SystemStructure.ssd"
        ssd.write_text(system_structure(loop, fmus), encoding="utf-8")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.write(ssd, "SystemStructure.ssd")
            for component, values in loop.start_values.items():
                archive.writestr(f"resources/{component}.ssv", parameter_set(component, values, fmus[component]))
            for name, path in fmus.items():
                archive.write(path, f"resources/{name}.fmu")
    return target


def _variables(path: Path) -> dict[str, object]:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def _used(loop: ClosedLoop) -> dict[str, list[str]]:
    """Per component, the variables the system connects or sets, in a stable order."""
    used: dict[str, list[str]] = {"structure": [], "controller": []}
    for start, output, end, input_ in loop.connections:
        used[start].append(output)
        used[end].append(input_)
    for component, values in loop.start_values.items():
        used[component].extend(values)
    return {component: list(dict.fromkeys(names)) for component, names in used.items()}


def _typed(parent: ET.Element, namespace: str, variable) -> ET.Element:
    kind = SSP_TYPES.get(variable.type)
    if kind is None:
        raise ValueError(f"variable {variable.name!r} is a {variable.type}, which the closed loop's SSP cannot carry")
    attributes = {"unit": variable.unit} if kind == "Real" and getattr(variable, "unit", None) else {}
    return ET.SubElement(parent, f"{{{namespace}}}{kind}", attributes)


def system_structure(loop: ClosedLoop, fmus: Mapping[str, Path]) -> str:
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("osp", OSP)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription", {"version": "1.0", "name": "closed_loop"})
    system = ET.SubElement(root, f"{{{SSD}}}System", {"name": "closed_loop"})
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    for component, names in _used(loop).items():
        variables = _variables(fmus[component])
        element = ET.SubElement(
            elements,
            f"{{{SSD}}}Component",
            {"name": component, "source": f"resources/{component}.fmu", "type": "application/x-fmu-sharedlibrary"},
        )
        connectors = ET.SubElement(element, f"{{{SSD}}}Connectors")
        for name in names:
            variable = variables[name]
            connector = ET.SubElement(connectors, f"{{{SSD}}}Connector", {"name": name, "kind": variable.causality})
            _typed(connector, SSC, variable)
        if loop.start_values.get(component):
            bindings = ET.SubElement(element, f"{{{SSD}}}ParameterBindings")
            ET.SubElement(bindings, f"{{{SSD}}}ParameterBinding", {"source": f"resources/{component}.ssv"})
    connections = ET.SubElement(system, f"{{{SSD}}}Connections")
    for start, output, end, input_ in loop.connections:
        attributes = {"startElement": start, "startConnector": output, "endElement": end, "endConnector": input_}
        ET.SubElement(connections, f"{{{SSD}}}Connection", attributes)
    times = {"startTime": "0", "stopTime": repr(float(loop.stop_time))}
    experiment = ET.SubElement(root, f"{{{SSD}}}DefaultExperiment", times)
    annotations = ET.SubElement(experiment, f"{{{SSD}}}Annotations")
    annotation = ET.SubElement(annotations, f"{{{SSC}}}Annotation", {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(annotation, f"{{{OSP}}}Algorithm")
    ET.SubElement(algorithm, f"{{{OSP}}}FixedStepAlgorithm", {"baseStepSize": repr(float(loop.step))})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def parameter_set(component: str, values: Mapping[str, float | int | bool], fmu: Path) -> str:
    """The component's ``.ssv``: its start values, by variable name."""
    ET.register_namespace("ssv", SSV)
    root = ET.Element(f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": component})
    parameters = ET.SubElement(root, f"{{{SSV}}}Parameters")
    variables = _variables(fmu)
    for name, value in values.items():
        parameter = ET.SubElement(parameters, f"{{{SSV}}}Parameter", {"name": name})
        typed = _typed(parameter, SSV, variables[name])
        if typed.tag.endswith("Boolean"):
            typed.set("value", "true" if value else "false")
        elif typed.tag.endswith("Integer"):
            typed.set("value", str(int(value)))
        else:
            typed.set("value", repr(float(value)))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
