"""An SSP system flattened into the master's terms: instances, connections, parameter values.

- Instances are the SSD's components, named by their path of element names below the
  top-level system, joined by dots (``station.pumps`` for component ``pumps`` of
  sub-system ``station``): unique, and the names the SSD's own hierarchical parameter
  names use.
- A connection's direction comes from its connectors' kinds (SSP 1.0): a child's output
  feeds a child's input; a system's own input feeds its children, their outputs feed
  its own output. Chains through sub-system connectors are followed to the component
  output at their start, and become one output -> input connection each.
- Parameter values: every binding of a component and of the systems above it, names
  taken relative to the element bound (the binding's prefix prepended). Where several
  give the same parameter, the higher level wins, and at one level the later binding
  (SSP 1.0, ParameterBindings). A value bound to a system's own connector goes to the
  component connectors it feeds.

Every walk over the connector graph keeps the nodes it has seen, so that a loop of
system connectors is an error, never a walk without end. ``check_against_models`` holds
the SSD to its FMUs: a connected connector must be a variable of the FMU, in the FMU's unit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fmpy.model_description import ModelDescription

from cosim.experiment.schema import ExperimentError
from cosim.experiment.ssd import Component, Connection, Connector, Parameter, StepHint, System, SystemStructure
from cosim.fmi.archive import shown
from cosim.fmi.model_description import (
    FMUDescriptionError,
    closest_names,
    declared_unit,
    read_model_description,
    variables_by_name,
)

Node = tuple[tuple[str, ...], str]  # (path of element names from the top-level system, connector name)
SOURCE_OWN = {"input", "parameter"}  # a system's own connector of these kinds feeds its children
SOURCE_CHILD = {"output", "calculatedParameter"}  # a child's connector of these kinds feeds others


@dataclass
class FlatSystem:
    structure: SystemStructure
    components: dict[str, Component]  # instance name -> component
    connections: list[tuple[str, str]]  # ("instance.output", "instance.input")
    parameters: dict[str, dict[str, bool | int | float | str]]  # instance -> variable -> value
    free_inputs: list[str] = field(default_factory=list)  # component inputs nothing feeds
    free_outputs: list[str] = field(default_factory=list)  # component outputs nothing reads
    # "instance.connector" -> the connection that names it, as the SSD writes it (for messages)
    written: dict[str, str] = field(default_factory=dict)

    @property
    def step_hint(self) -> StepHint | None:
        return self.structure.step_hint


def flatten(structure: SystemStructure) -> FlatSystem:
    """Instances, connections and parameter values of ``structure``; refuses what SSP allows but
    the master cannot honour (unit conversions, parameter connections, String parameters)."""
    graph = _Graph(structure)
    components = {_instance(path): component for path, component in graph.components()}
    connections, free_inputs = [], []
    for path, component in graph.components():
        for connector in component.connectors:
            if connector.kind != "input":
                continue
            source = graph.origin((path, connector.name))
            target = f"{_instance(path)}.{connector.name}"
            if source is None:
                free_inputs.append(target)
            else:
                connections.append((f"{_instance(source[0])}.{source[1]}", target))
    read = {source for source, _ in connections}
    free_outputs = [
        f"{_instance(path)}.{c.name}"
        for path, component in graph.components()
        for c in component.connectors
        if c.kind == "output" and f"{_instance(path)}.{c.name}" not in read
    ]
    parameters = _Parameters(graph).values()
    graph.raise_unsupported()
    written = {
        _label(node): f"{connection.system}: {_written(connection)}"
        for node, connection in graph.named_by.items()
        if isinstance(graph.elements[node[0]], Component)
    }
    return FlatSystem(structure, components, connections, parameters, free_inputs, free_outputs, written)


def system_models(flat: FlatSystem) -> dict[str, ModelDescription]:
    """Every component's model description, by instance; an FMU that is missing or unreadable
    is an ``ExperimentError`` naming the SSD and the component."""
    descriptions = {}
    for instance, component in flat.components.items():
        try:
            descriptions[instance] = read_model_description(component.source)
        except FMUDescriptionError as error:
            raise ExperimentError(f"{flat.structure.path}: component {instance!r}: {error}") from None
    return descriptions


def check_against_models(flat: FlatSystem, descriptions: dict[str, ModelDescription]) -> list[str]:
    """What the SSD says of its components' connectors that their FMUs contradict, one line each.

    A connector that a connection names must be a variable of the FMU; a connector's unit,
    where both declare one, must be the FMU's (the master converts no units).
    """
    problems = []
    where = flat.structure.path
    for instance, component in flat.components.items():
        description = descriptions[instance]
        variables = variables_by_name(description)
        fmu = shown(component.source)
        for connector in component.connectors:
            variable = variables.get(connector.name)
            label = f"{instance}.{connector.name}"
            if variable is None:
                if label in flat.written:
                    hint = ", ".join(closest_names(connector.name, list(variables))) or "none close"
                    problems.append(
                        f"{where}: {flat.written[label]}: {fmu} has no variable {connector.name!r} "
                        f"(component {instance!r}; closest names: {hint})"
                    )
                continue
            unit = declared_unit(variable)
            if connector.unit and unit and connector.unit != unit:
                problems.append(
                    f"{where}: connector {label} is in {connector.unit} in the SSD but {fmu} declares "
                    f"{connector.name!r} in {unit}; the master converts no units, write {unit} in the SSD"
                )
    return problems


def _written(connection: Connection) -> str:
    start = f"{connection.start_element}." if connection.start_element else ""
    end = f"{connection.end_element}." if connection.end_element else ""
    return f"connection {start}{connection.start_connector} -- {end}{connection.end_connector}"


def _instance(path: tuple[str, ...]) -> str:
    return ".".join(path)


class _Graph:
    """Every element by path, every connector's kind, and which node feeds which."""

    def __init__(self, structure: SystemStructure):
        self.where = structure.path
        self.elements: dict[tuple[str, ...], Component | System] = {}
        self.connectors: dict[Node, Connector] = {}
        self.feeds: dict[Node, Node] = {}  # sink -> its source
        self.named_by: dict[Node, Connection] = {}  # a connector -> a connection that names it
        self.unsupported: list[str] = []
        self._walk(structure.system, ())

    def components(self) -> list[tuple[tuple[str, ...], Component]]:
        return [(path, e) for path, e in self.elements.items() if isinstance(e, Component)]

    def sources(self, node: Node) -> list[Node]:
        """The chain of connectors feeding ``node``, nearest first, up to a component's or one nothing feeds.

        Only component connectors end a chain, so a chain that comes back to a node is a loop of
        system connectors: an error, found after at most one visit of every node.
        """
        chain, seen = [], {node}
        source = self.feeds.get(node)
        while source is not None:
            if source in seen:
                raise ExperimentError(
                    f"{self.where}: connections through system connectors form a loop at {_label(source)}"
                )
            seen.add(source)
            chain.append(source)
            if isinstance(self.elements[source[0]], Component):
                break
            source = self.feeds.get(source)
        return chain

    def origin(self, node: Node) -> Node | None:
        """The component connector at the start of the chain feeding ``node`` (None: nothing does)."""
        chain = self.sources(node)
        if chain and isinstance(self.elements[chain[-1][0]], Component):
            return chain[-1]
        return None

    def fed_by(self, node: Node) -> list[Node]:
        """The component connectors whose chain of sources starts at, or passes through, ``node``."""
        return [
            (path, connector.name)
            for path, component in self.components()
            for connector in component.connectors
            if node in self.sources((path, connector.name))
        ]

    def raise_unsupported(self) -> None:
        if self.unsupported:
            listed = "\n  ".join(self.unsupported)
            raise ExperimentError(f"{self.where}: uses SSP features this master does not support:\n  {listed}")

    def _walk(self, system: System, path: tuple[str, ...]) -> None:
        self.elements[path] = system
        for connector in system.connectors:
            self.connectors[(path, connector.name)] = connector
        for element in system.elements:
            child = (*path, element.name)
            if isinstance(element, System):
                self._walk(element, child)
            else:
                self.elements[child] = element
                for connector in element.connectors:
                    self.connectors[(child, connector.name)] = connector
        for connection in system.connections:
            self._connect(path, connection)

    def _connect(self, path: tuple[str, ...], connection) -> None:
        ends = [
            (connection.start_element, connection.start_connector),
            (connection.end_element, connection.end_connector),
        ]
        nodes, sources = [], []
        for element, name in ends:
            node = ((*path, element) if element else path, name)
            connector = self.connectors.get(node)
            if connector is None:
                owner = f"element {element!r}" if element else f"system {path[-1] if path else 'top-level'!r}"
                raise ExperimentError(
                    f"{self.where}: a connection names connector {name!r}, which {owner} does not declare"
                )
            nodes.append(node)
            sources.append(connector.kind in (SOURCE_CHILD if element else SOURCE_OWN))
        if sources[0] == sources[1]:
            raise ExperimentError(
                f"{self.where}: the connection {_label(nodes[0])} -- {_label(nodes[1])} joins two "
                f"{'sources' if sources[0] else 'sinks'}; connect an output to an input"
            )
        source, sink = (nodes[0], nodes[1]) if sources[0] else (nodes[1], nodes[0])
        kinds = {self.connectors[source].kind, self.connectors[sink].kind}
        if kinds & {"parameter", "calculatedParameter"}:
            self.unsupported.append(f"parameter connections ({_label(source)} -> {_label(sink)})")
        units = (self.connectors[source].unit, self.connectors[sink].unit)
        if None not in units and units[0] != units[1]:
            self.unsupported.append(
                f"unit conversions ({_label(source)} in {units[0]} -> {_label(sink)} in {units[1]})"
            )
        if sink in self.feeds:
            raise ExperimentError(f"{self.where}: {_label(sink)} is fed by two connections")
        self.feeds[sink] = source
        for node in nodes:
            self.named_by.setdefault(node, connection)


def _label(node: Node) -> str:
    return ".".join((*node[0], node[1])) or node[1]


class _Parameters:
    """The winning value of every bound parameter, by instance and variable."""

    def __init__(self, graph: _Graph):
        self.graph = graph

    def values(self) -> dict[str, dict[str, bool | int | float | str]]:
        levels: dict[Node, tuple[int, Parameter]] = {}  # component node -> (level, parameter)
        for path, element in self.graph.elements.items():
            for binding in element.bindings:  # later bindings at one level win: they overwrite
                for parameter in binding:
                    for node in self._targets(path, parameter.name):
                        level = len(node[0]) - len(path)  # how many levels above the component
                        if node not in levels or levels[node][0] <= level:
                            levels[node] = (level, parameter)
        values: dict[str, dict[str, bool | int | float | str]] = {}
        for (path, name), (_, parameter) in sorted(levels.items()):
            values.setdefault(_instance(path), {})[name] = self._value(path, name, parameter)
        return values

    def _targets(self, path: tuple[str, ...], name: str) -> list[Node]:
        element = self.graph.elements[path]
        if isinstance(element, Component):
            return [(path, name)]
        children = [e.name for e in element.elements if name.startswith(e.name + ".")]
        if children:
            child = max(children, key=len)
            return self._targets((*path, child), name[len(child) + 1 :])
        if (path, name) in self.graph.connectors:
            return self.graph.fed_by((path, name))
        where = f"system {_instance(path) or element.name!r}"
        raise ExperimentError(
            f"{self.graph.where}: parameter {name!r} bound on {where} names none of its elements "
            f"{[e.name for e in element.elements]} (write 'element.variable') nor one of its connectors"
        )

    def _value(self, path: tuple[str, ...], name: str, parameter: Parameter) -> bool | int | float | str:
        label = f"{_instance(path)}.{name}"
        connector = self.graph.connectors.get((path, name))
        if parameter.type in ("String", "Binary"):
            self.graph.unsupported.append(f"{parameter.type} parameters ({label})")
            return parameter.value
        if parameter.unit and connector is not None and connector.unit and connector.unit != parameter.unit:
            self.graph.unsupported.append(
                f"unit conversions ({label} given in {parameter.unit}, its connector in {connector.unit})"
            )
        try:  # the schema check has seen the lexical form already; this only guards it
            if parameter.type == "Real":
                return float(parameter.value)
            if parameter.type == "Integer":
                return int(parameter.value)
        except (TypeError, ValueError):
            raise ExperimentError(
                f"{self.graph.where}: parameter {label} is {parameter.type} but its value is {parameter.value!r}"
            ) from None
        if parameter.type == "Boolean":
            return parameter.value in ("true", "1")
        return parameter.value  # an Enumeration item's name, checked against the FMU's items when bound
