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
component, components that are not FMUs or run as Model Exchange, parameter connections,
parameter sets of another SSP version. Two elements of one system with one name are
refused too (the instances would collide). A communication step the SSD proposes (OSP's
``osp:FixedStepAlgorithm baseStepSize`` or OMSimulator's ``oms:FixedStepMaster stepSize``,
in the DefaultExperiment's or the top-level system's annotations) is kept as ``step_hint``.
Files inside an ``.ssp`` are named ``system.ssp!resources/...`` in messages.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cosim.experiment.schema import ExperimentError
from cosim.fmi import fmpy_bridge
from cosim.fmi.archive import FMUArchiveError, shown, unzip_directory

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
    unit: str | None = None  # None: no unit declared (an empty unit is none)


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
    system: str = ""  # where the SSD writes it, for messages: "system 'plant' > system 'station'"


@dataclass
class System(Element):
    elements: list[Component | System] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)


@dataclass(frozen=True)
class StepHint:
    step: float  # s, the communication step the SSD proposes
    where: str  # the annotation it is written in, for messages


@dataclass
class SystemStructure:
    path: Path  # the .ssp, directory or .ssd as named
    name: str
    system: System
    step_hint: StepHint | None = None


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
    _check_parameter_set_versions(root, shown(ssd_file))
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
    return SystemStructure(path, root.get("name", system.name), system, _step_hint(root, shown(ssd_file)))


def _check_parameter_set_versions(root, where: str) -> None:
    """Inline parameter sets of another SSP version would fail the schema check with no word on why."""
    for parameter_set in root.iter(f"{SSV}ParameterSet"):
        version = parameter_set.get("version", "(none)")
        if version != "1.0":
            raise ExperimentError(
                f"{where}: parameter set {parameter_set.get('name', '')!r} (line {parameter_set.sourceline}) is "
                f"SSP {version}; this master reads SSP 1.0 parameter sets"
            )


# (annotation element, its attribute): OSP (libcosim) and OMSimulator write the master's step so
STEP_ANNOTATIONS = (("FixedStepAlgorithm", "baseStepSize"), ("FixedStepMaster", "stepSize"))


def _step_hint(root, where: str) -> StepHint | None:
    """The communication step the SSD's DefaultExperiment or top-level system annotations propose."""
    places = [root.find(f"{SSD}DefaultExperiment"), root.find(f"{SSD}System")]
    for place in places:
        annotations = None if place is None else place.find(f"{SSD}Annotations")
        if annotations is None:
            continue
        for element in annotations.iter():
            if not isinstance(element.tag, str):  # comments
                continue
            local = element.tag.rsplit("}", 1)[-1]
            for tag, attribute in STEP_ANNOTATIONS:
                text = element.get(attribute)
                if local != tag or text is None:
                    continue
                try:
                    step = float(text)
                except ValueError:
                    step = float("nan")
                if not step > 0 or step == float("inf"):
                    raise ExperimentError(f"{where}: {tag} {attribute}={text!r} is not a positive step in s")
                return StepHint(step, f"{where}: {tag} {attribute}")
    return None


def _ssd_file(path: Path) -> Path:
    if path.suffix == ".ssd" and path.is_file():
        return path
    if path.is_dir():
        directory = path
    elif path.is_file():
        try:
            directory = Path(unzip_directory(path, kind="SSP"))  # an .ssp is a zip archive
        except FMUArchiveError as error:
            raise ExperimentError(str(error)) from None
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
        names = [c.get("name") for c in element.findall(f"{SSD}Elements/*") if isinstance(c.tag, str)]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ExperimentError(
                f"{self.path}: {where} has several elements named "
                f"{', '.join(map(repr, repeated))}; element names must be unique within a system"
            )
        for child in element.findall(f"{SSD}Elements/*"):
            if not isinstance(child.tag, str):  # comments
                continue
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
                    None if declared is None else (declared.get("unit") or None),
                )
            )
        return found

    def connection(self, element, where: str) -> Connection:
        connection = Connection(
            element.get("startElement"),
            element.get("startConnector", ""),
            element.get("endElement"),
            element.get("endConnector", ""),
            where,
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
                parameter_set = _read_ssv(self.base / source)
            else:
                inline = binding.find(f"{SSD}ParameterValues/{SSV}ParameterSet")
                parameter_set = fmpy_bridge.parameter_set(inline) if inline is not None else None
            if parameter_set is not None:
                sets.append(
                    [Parameter(prefix + p.name, p.type, p.value, p.unit or None) for p in parameter_set.parameters]
                )
        return sets


def _read_ssv(path: Path):
    """The parameter set of an ``.ssv`` file; one line naming the file when it is not SSP 1.0 well-formed XML."""
    from lxml import etree

    where = shown(path)
    try:
        root = etree.parse(str(path)).getroot()
    except OSError:
        raise ExperimentError(f"{where}: no such parameter set file (named by a ParameterBinding's source)") from None
    except etree.XMLSyntaxError as error:
        raise ExperimentError(f"{where}: not well-formed XML ({error})") from None
    if root.tag != f"{SSV}ParameterSet":
        raise ExperimentError(f"{where}: not an SSP 1.0 parameter set (its root is {root.tag!r})")
    _check_parameter_set_versions(root, where)
    try:
        return fmpy_bridge.read_ssv(path)
    except Exception as error:  # fmpy's schema check raises a plain Exception, titled for the SSD
        problems = str(error).split("\n")[1:] or [str(error)]
        raise ExperimentError(f"{where}: not a valid SSP 1.0 parameter set: {problems[0]}") from None


def _named(connection: Connection) -> str:
    start = f"{connection.start_element}." if connection.start_element else ""
    end = f"{connection.end_element}." if connection.end_element else ""
    return f"{start}{connection.start_connector} -- {end}{connection.end_connector}"
