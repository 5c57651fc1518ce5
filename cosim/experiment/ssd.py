"""An SSP 1.0 system structure (SystemStructure.ssd), read into plain classes.

The system may be an ``.ssp`` archive, a directory holding ``SystemStructure.ssd``, or an
``.ssd`` file; component sources and ``.ssv`` files are resolved against the SSD's
location (an archive is extracted once per process). fmpy's SSP module does part of this:
its schemas validate the SSD and its ``.ssv`` reader parses parameter sets, inline or in
files (both through ``cosim.fmi.fmpy_bridge``). The rest is here, because fmpy's
``read_ssd`` reads archives only and keeps neither the connectors' types and units nor
the order of the elements, and its connection and parameter resolution is not
SSP's (``cosim.experiment.system`` does that).

What the master cannot honour is refused, all problems in one message that names each
feature and where it is: signal dictionaries, connection transformations, unit
conversions, parameter mappings, parameter sources of another type or inside a
component, components that are not FMUs or run as Model Exchange, parameter connections.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cosim.experiment.schema import ExperimentError
from cosim.fmi import fmpy_bridge
from cosim.fmi.archive import unzip_directory

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
TRANSFORMATIONS = (
    "LinearTransformation",
    "BooleanMappingTransformation",
    "IntegerMappingTransformation",
    "EnumerationMappingTransformation",
)


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str  # input, output, parameter, calculatedParameter, inout
    type: str | None = None  # Real, Integer, Boolean, ... if the SSD declares it
    unit: str | None = None


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str  # Real, Integer, Boolean, String, Enumeration, Binary
    value: str
    unit: str | None = None


@dataclass
class Element:
    name: str
    connectors: list[Connector] = field(default_factory=list)
    bindings: list[list[Parameter]] = field(default_factory=list)  # in document order, the prefix applied


@dataclass
class Component(Element):
    source: Path = Path()  # the FMU file


@dataclass(frozen=True)
class Connection:
    start_element: str | None  # None: a connector of the system itself
    start_connector: str
    end_element: str | None
    end_connector: str


@dataclass
class System(Element):
    elements: list[Component | System] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)


@dataclass
class SystemStructure:
    path: Path  # the .ssp, directory or .ssd as named
    name: str
    system: System


def read_system_structure(path: str | Path) -> SystemStructure:
    """Read and check the SSP at ``path``; raise ``ExperimentError`` naming what is wrong or unsupported."""
    path = Path(path)
    ssd_file = _ssd_file(path)
    from lxml import etree

    try:
        root = etree.parse(str(ssd_file)).getroot()
    except (OSError, etree.XMLSyntaxError) as error:
        raise ExperimentError(f"{path}: the system structure cannot be read ({error})") from None
    version = root.get("version", "(none)")
    if version != "1.0":
        raise ExperimentError(f"{path}: SSP version {version}; this master reads SSP 1.0 system structures")
    try:
        fmpy_bridge.validate_ssd(root)
    except Exception as error:  # fmpy raises a plain Exception listing the schema's complaints
        raise ExperimentError(f"{path}: {error}") from None
    reader = _Reader(path, ssd_file.parent)
    top = root.find(f"{SSD}System")
    system = reader.system(top, f"system {top.get('name', '')!r}")
    if reader.unsupported:
        listed = "\n  ".join(reader.unsupported)
        raise ExperimentError(f"{path}: uses SSP features this master does not support:\n  {listed}")
    return SystemStructure(path, root.get("name", system.name), system)


def _ssd_file(path: Path) -> Path:
    if path.suffix == ".ssd" and path.is_file():
        return path
    if path.is_dir():
        directory = path
    elif path.is_file():
        directory = Path(unzip_directory(path))  # an .ssp is a zip archive
    else:
        raise ExperimentError(f"{path}: no such SSP (expected an .ssp archive, an .ssd file or a directory)")
    ssd = directory / "SystemStructure.ssd"
    if not ssd.is_file():
        raise ExperimentError(f"{path}: has no SystemStructure.ssd at its top level")
    return ssd


class _Reader:
    """Walks the SSD tree; collects what is unsupported instead of stopping at the first."""

    def __init__(self, path: Path, base: Path):
        self.path = path
        self.base = base  # relative URIs are resolved against the SSD's directory
        self.unsupported: list[str] = []

    def system(self, element, where: str) -> System:
        """The system ``element``; ``where`` names it for messages (``system 'plant' > system 'station'``)."""
        name = element.get("name", "")
        system = System(name, self.connectors(element), self.bindings(element, where))
        if element.find(f"{SSD}SignalDictionaries") is not None:
            self.unsupported.append(f"signal dictionaries ({where})")
        for child in element.findall(f"{SSD}Elements/*"):
            tag = child.tag.replace(SSD, "")
            if tag == "Component":
                system.elements.append(self.component(child, f"{where}, component {child.get('name')!r}"))
            elif tag == "System":
                system.elements.append(self.system(child, f"{where} > system {child.get('name')!r}"))
            else:
                self.unsupported.append(f"signal dictionary references ({where}: {child.get('name')!r})")
        for connection in element.findall(f"{SSD}Connections/{SSD}Connection"):
            system.connections.append(self.connection(connection, where))
        return system

    def component(self, element, where: str) -> Component:
        kind = element.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            self.unsupported.append(f"components of type {kind} ({where}; only FMUs, {FMU_TYPE})")
        if element.get("implementation", "any") == "ModelExchange":
            self.unsupported.append(f"Model Exchange components ({where}; Co-Simulation is used)")
        source = self.base / element.get("source", "")
        return Component(element.get("name", ""), self.connectors(element), self.bindings(element, where), source)

    def connectors(self, element) -> list[Connector]:
        found = []
        for connector in element.findall(f"{SSD}Connectors/{SSD}Connector"):
            declared = next((child for child in connector if child.tag.replace(SSC, "") in TYPES), None)
            found.append(
                Connector(
                    connector.get("name", ""),
                    connector.get("kind", ""),
                    None if declared is None else declared.tag.replace(SSC, ""),
                    None if declared is None else declared.get("unit"),
                )
            )
        return found

    def connection(self, element, where: str) -> Connection:
        connection = Connection(
            element.get("startElement"),
            element.get("startConnector", ""),
            element.get("endElement"),
            element.get("endConnector", ""),
        )
        for transformation in TRANSFORMATIONS:
            if element.find(f"{SSC}{transformation}") is not None:
                self.unsupported.append(
                    f"connection transformations ({where}: {transformation} on {_named(connection)})"
                )
        return connection

    def bindings(self, element, where: str) -> list[list[Parameter]]:
        sets = []
        for binding in element.findall(f"{SSD}ParameterBindings/{SSD}ParameterBinding"):
            source, prefix = binding.get("source"), binding.get("prefix", "")
            if binding.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
                self.unsupported.append(f"parameter sources of type {binding.get('type')} ({where})")
                continue
            if binding.find(f"{SSD}ParameterMapping") is not None:
                self.unsupported.append(f"parameter mappings ({where})")
            if source is not None and binding.get("sourceBase", "SSD") == "component":
                self.unsupported.append(f"parameter sources inside a component ({where}: {source})")
                continue
            if source is not None and "://" in source:
                self.unsupported.append(f"parameter sources that are not files of the SSP ({where}: {source})")
                continue
            if source is not None:
                parameter_set = fmpy_bridge.read_ssv(self.base / source)
            else:
                inline = binding.find(f"{SSD}ParameterValues/{SSV}ParameterSet")
                parameter_set = fmpy_bridge.parameter_set(inline) if inline is not None else None
            if parameter_set is not None:
                sets.append([Parameter(prefix + p.name, p.type, p.value, p.unit) for p in parameter_set.parameters])
        return sets


def _named(connection: Connection) -> str:
    start = f"{connection.start_element}." if connection.start_element else ""
    end = f"{connection.end_element}." if connection.end_element else ""
    return f"{start}{connection.start_connector} -- {end}{connection.end_connector}"
