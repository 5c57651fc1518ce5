"""Bind an experiment's variable names to the FMUs' variables (value references, types).

This is where an experiment file meets the FMUs it names: every name is looked up in the
model descriptions, its causality and type are checked against its use, and a name the
FMU lacks is reported with the closest names it has. Nothing here instantiates an FMU.

A variable is written ``instance.variable``; with a single FMU the instance prefix may
be left out. The longest instance name followed by a dot is the instance, so variables
whose own names have dots (``body.frame_a.r[1]``) and instances named after nested SSP
systems (``hoist.motor``) both read as expected. An element of an FMI 3.0 array is
``name[i]`` (1-based); a sensor may name a whole array, which becomes one sensor per
element.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from fmpy.model_description import ModelDescription

from cosim.experiment.schema import Experiment, ExperimentError, SensorEntry
from cosim.fmi.model_description import (
    SUPPORTED_TYPES,
    UnknownVariableError,
    call_type,
    default_step_size,
    element_names,
    enumeration_items,
    find_element,
    fmi_major,
    read_model_description,
    size,
    value_kind,
)
from cosim.fmi.value_slots import ValueSlot

SETTABLE = {"input", "parameter"}


class FixedStepWarning(UserWarning):
    """An FMU without variable communication step size is stepped by another step than its default."""


READABLE = {"output", "local"}


# the range of each FMI 3.0 integer type (FMI 2.0's Integer is 32-bit)
_INTEGER_BITS = {"Integer": (32, True), "Int64": (64, True), "UInt64": (64, False)}
_INTEGER_BITS |= {f"{sign}Int{bits}": (bits, sign == "") for bits in (8, 16, 32) for sign in ("", "U")}


@dataclass(frozen=True)
class VariableRef:
    """One FMU variable of one instance, or one element of an array variable."""

    instance: str
    name: str  # as the experiment names it: ``flow[2]`` for an element
    type: str  # of the get/set call: Real, Integer, Boolean (2.0); Float64, Int32, ... (3.0); Enumerations as integers
    value_reference: int
    causality: str
    variability: str
    size: int = 1  # values behind the value reference
    element: int | None = None  # 0-based row-major index into an array variable
    items: tuple[tuple[str, int], ...] = ()  # an Enumeration's items, name -> value
    limits: tuple[float | None, float | None] = (None, None)  # the declared min and max, if any

    @property
    def qualified(self) -> str:
        return f"{self.instance}.{self.name}"

    @property
    def kind(self) -> str:
        """``float``, ``integer`` or ``boolean``: what its values are, whatever their FMI type."""
        return value_kind(self.type)

    @cached_property  # the master writes and reads the same variables every window
    def slot(self) -> ValueSlot:
        return ValueSlot(self.type, self.value_reference, self.size, self.element)


Assignment = tuple[VariableRef, float | int | bool]


@dataclass(frozen=True)
class FMUBinding:
    """One FMU instance of the experiment: its archive, name, checked description and parameter values."""

    path: Path
    instance: str
    description: ModelDescription
    parameters: tuple[Assignment, ...]
    timeout: float = 60.0  # s one FMI call may take, in a worker process
    unpack_limit: int = 4 * 2**30  # bytes the archive may unpack to

    @property
    def made_by_cogmech(self) -> bool:
        """An FMU of cogmech's own exporter: its code is known, it may run in the master's process."""
        return (self.description.generationTool or "").split()[0:1] == ["cogmech"]


@dataclass(frozen=True)
class ActionBinding:
    name: str
    input: VariableRef
    levels: tuple[float | int | bool, ...]  # FMU values, by level index


@dataclass(frozen=True)
class ContextBinding:
    name: str
    assignments: tuple[Assignment, ...]


@dataclass(frozen=True)
class SensorBinding:
    name: str
    output: VariableRef
    noise: float  # std relative to the channel's RMS over the window


@dataclass(frozen=True)
class Bindings:
    fmus: tuple[FMUBinding, ...]
    connections: tuple[tuple[VariableRef, VariableRef], ...]  # (output, input)
    actions: tuple[ActionBinding, ...]
    contexts: tuple[ContextBinding, ...]
    sensors: tuple[SensorBinding, ...]
    step: float  # s, the communication step
    samples: int  # N_l, communication steps (and samples) per window
    constant_outputs: bool = False  # [window] constant_outputs: one step and one read per window

    @property
    def only_once_per_process(self) -> bool:
        return any(f.description.coSimulation.canBeInstantiatedOnlyOncePerProcess for f in self.fmus)


def bind(experiment: Experiment, source: str | Path) -> Bindings:
    """Check every name in ``experiment`` against its FMUs; ``source`` is the file, for errors.

    A sensor that names a whole array becomes one ``[[sensor]]`` per element in
    ``experiment`` itself, so that the resolved experiment lists the channels recorded.
    """
    source = str(source)
    descriptions: dict[str, ModelDescription] = {}
    for i, entry in enumerate(experiment.fmu):
        try:
            descriptions[entry.instance] = read_model_description(entry.path)
        except ValueError as error:
            raise ExperimentError(f"{source}: fmu[{i}].path: {error}") from None
    lookup = _Lookup(descriptions, source)
    fmus = _bind_fmus(experiment, lookup)
    connections = _bind_connections(experiment, lookup)
    actions = []
    for i, action in enumerate(experiment.action):
        ref = lookup.ref(action.input, f"action[{i}].input", SETTABLE)
        _check_settable_during_the_run(ref, source, f"action[{i}].input")
        actions.append(ActionBinding(action.name, ref, lookup.values(ref, action.levels, f"action[{i}].levels")))
    contexts = _bind_contexts(experiment, lookup)
    sensors = _bind_sensors(experiment, lookup)
    _check_single_writer(source, connections, actions, contexts)
    if experiment.window.constant_outputs and connections:
        # Jacobi coupling hands outputs on one communication step late, so connected outputs
        # move within a window even when every FMU is static
        raise ExperimentError(
            f"{source}: window.constant_outputs: the experiment connects FMUs ({len(connections)} connections), "
            "whose outputs pass along one step at a time and so change within a window; remove it"
        )
    step = experiment.window.step or _default_step(fmus, source)
    _warn_about_fixed_steps(fmus, step)
    return Bindings(
        tuple(fmus),
        tuple(connections),
        tuple(actions),
        tuple(contexts),
        tuple(sensors),
        step,
        experiment.window.samples,
        experiment.window.constant_outputs,
    )


def _bind_fmus(experiment: Experiment, lookup: _Lookup) -> list[FMUBinding]:
    fmus = []
    for i, entry in enumerate(experiment.fmu):
        parameters = []
        for name, value in entry.parameters.items():
            where = f"fmu[{i}].parameters.{name}"
            ref = lookup.ref(f"{entry.instance}.{name}", where, SETTABLE, strings=True)
            parameters.append((ref, lookup.value(ref, value, where)))
        fmus.append(
            FMUBinding(
                Path(entry.path),
                entry.instance,
                lookup.descriptions[entry.instance],
                tuple(parameters),
                entry.timeout,
                int(entry.max_unpacked_mib * 2**20),
            )
        )
    return fmus


def _bind_sensors(experiment: Experiment, lookup: _Lookup) -> list[SensorBinding]:
    """Integer and Boolean outputs are read as floats; a whole array is one sensor per element."""
    sensors, entries = [], []
    for i, sensor in enumerate(experiment.sensor):
        where = f"sensor[{i}].output"
        ref = lookup.ref(sensor.output, where, READABLE, whole_array=True)
        if ref.size == 1 or ref.element is not None:
            sensors.append(SensorBinding(sensor.name, ref, sensor.noise))
            entries.append(sensor)
            continue
        prefix = sensor.output[: len(sensor.output) - len(ref.name)]  # the instance part, as written
        for element in lookup.elements(ref, where):
            label = sensor.name + element.name[len(ref.name) :]  # the name (default: the output) and the index
            sensors.append(SensorBinding(label, element, sensor.noise))
            entries.append(SensorEntry(output=prefix + element.name, name=label, noise=sensor.noise))
    experiment.sensor = entries
    repeated = sorted({s.name for s in sensors if [t.name for t in sensors].count(s.name) > 1})
    if repeated:
        raise ExperimentError(f"{lookup.source}: [[sensor]] names must be unique, repeated: {repeated}")
    return sensors


def _bind_connections(experiment: Experiment, lookup: _Lookup) -> list[tuple[VariableRef, VariableRef]]:
    connections = []
    for i, connection in enumerate(experiment.connection):
        output = lookup.ref(connection.source, f"connection[{i}].from", {"output"})
        target = lookup.ref(connection.to, f"connection[{i}].to", {"input"})
        if output.kind != target.kind:
            raise ExperimentError(
                f"{lookup.source}: connection[{i}]: {output.qualified} is {output.type} but {target.qualified} is "
                f"{target.type}; connect variables of the same kind (floating point, integer or boolean)"
            )
        connections.append((output, target))
    return connections


def _bind_contexts(experiment: Experiment, lookup: _Lookup) -> list[ContextBinding]:
    if experiment.context is None:
        return [ContextBinding("none", ())]
    contexts = []
    for name, assignments in experiment.context.values.items():
        bound = []
        for variable, value in assignments.items():
            where = f"context.values.{name}.{variable}"
            ref = lookup.ref(variable, where, SETTABLE)
            _check_settable_during_the_run(ref, lookup.source, where)
            bound.append((ref, lookup.value(ref, value, where)))
        contexts.append(ContextBinding(name, tuple(bound)))
    return contexts


def _warn_about_fixed_steps(fmus: list[FMUBinding], step: float) -> None:
    for fmu in fmus:
        declared = default_step_size(fmu.description)
        if (
            declared
            and not fmu.description.coSimulation.canHandleVariableCommunicationStepSize
            and abs(declared - step) > 1e-12 * declared
        ):
            warnings.warn(
                f"{fmu.path}: declares a fixed communication step ({declared} s, "
                f"canHandleVariableCommunicationStepSize=false) but the experiment steps it by {step} s",
                FixedStepWarning,
                stacklevel=3,
            )


class _Lookup:
    def __init__(self, descriptions: dict[str, ModelDescription], source: str):
        self.descriptions = descriptions
        self.source = source
        # one object per variable, however often it is named (an action and every context value):
        # the master compares the refs of every window, and identity is the fast path
        self._interned: dict[VariableRef, VariableRef] = {}

    def ref(
        self, text: str, where: str, causalities: set[str], whole_array: bool = False, strings: bool = False
    ) -> VariableRef:
        """The variable ``text`` names; a whole array only where ``whole_array`` (sensors), a
        String only where ``strings`` (parameters, set once before initialization)."""
        instance, name = self._split(text, where)
        description = self.descriptions[instance]
        try:
            variable, element = find_element(description, name, f"{self.source}: {where}")
        except UnknownVariableError as error:
            raise ExperimentError(str(error)) from None
        major = fmi_major(description)
        if variable.type not in SUPPORTED_TYPES[major] and not (strings and variable.type == "String"):
            raise ExperimentError(
                f"{self.source}: {where}: {instance}.{name} is a {variable.type}; FMI {description.fmiVersion} "
                f"variables of type {', '.join(SUPPORTED_TYPES[major])} can be used"
            )
        if variable.causality not in causalities:
            raise ExperimentError(
                f"{self.source}: {where}: {instance}.{name} has causality {variable.causality!r}; "
                f"expected {' or '.join(sorted(causalities))}"
            )
        count = size(variable)
        if count > 1 and element is None and not whole_array:
            raise ExperimentError(
                f"{self.source}: {where}: {instance}.{name} is an array of shape {list(variable.shape)}; "
                f"name one element, e.g. {element_names(variable)[0]!r}"
            )
        ref = VariableRef(
            instance,
            name,
            call_type(variable, major),
            variable.valueReference,
            variable.causality,
            variable.variability,
            count,
            element,
            tuple(enumeration_items(variable).items()),
            _declared_limits(variable),
        )
        return self._interned.setdefault(ref, ref)

    def elements(self, ref: VariableRef, where: str) -> list[VariableRef]:
        """Every element of the array ``ref`` names, as refs of their own."""
        variable = find_element(self.descriptions[ref.instance], ref.name, where)[0]
        return [
            VariableRef(ref.instance, name, ref.type, ref.value_reference, ref.causality, ref.variability, ref.size, k)
            for k, name in enumerate(element_names(variable))
        ]

    def value(self, ref: VariableRef, value, where: str):
        return _convert(ref, value, self.source, where)

    def values(self, ref: VariableRef, values, where: str) -> tuple:
        return tuple(_convert(ref, v, self.source, f"{where}[{j}]") for j, v in enumerate(values))

    def _split(self, text: str, where: str) -> tuple[str, str]:
        prefixed = [name for name in self.descriptions if text.startswith(name + ".")]
        if prefixed:
            instance = max(prefixed, key=len)
            return instance, text[len(instance) + 1 :]
        if len(self.descriptions) == 1:
            return next(iter(self.descriptions)), text
        raise ExperimentError(
            f"{self.source}: {where}: {text!r} does not start with an instance name; write "
            f"'instance.variable' with instance one of {sorted(self.descriptions)}"
        )


def _convert(ref: VariableRef, value, source: str, where: str):
    """``value`` as the variable's kind; an Enumeration also takes an item's name."""
    items = dict(ref.items)
    if ref.kind == "string":
        if isinstance(value, str):
            return value
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is a String; got {value!r} (write it in quotes)")
    if isinstance(value, str):
        if value in items:
            return items[value]
        expected = f"one of its items {list(items)}" if items else "a number or true/false"
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is {ref.type}; got the text {value!r} ({expected})")
    if ref.kind == "boolean":
        if isinstance(value, bool):
            return value
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is Boolean; got {value!r} (use true or false)")
    if isinstance(value, bool):
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is {ref.type}; got the boolean {value}")
    if not math.isfinite(value):
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is {ref.type}; got {value!r} (a finite number)")
    if ref.kind == "float":
        return _within_limits(ref, float(value), source, where)
    if float(value) != int(value):
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is {ref.type}; got {value!r} (a whole number)")
    return _within_limits(ref, _in_range(ref, int(value), source, where), source, where)


def _within_limits(ref: VariableRef, value, source: str, where: str):
    low, high = ref.limits
    if (low is not None and value < low) or (high is not None and value > high):
        declared = f"[{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
        raise ExperimentError(
            f"{source}: {where}: {ref.qualified} = {value:g} is outside its declared range {declared}"
        )
    return value


def _declared_limits(variable) -> tuple[float | None, float | None]:
    """The variable's min and max, its own or else its declared type's (fmpy keeps them as text)."""

    def number(owner, name: str) -> float | None:
        try:
            return float(getattr(owner, name))
        except (AttributeError, TypeError, ValueError):  # not declared
            return None

    declared = variable.declaredType
    low, high = number(variable, "min"), number(variable, "max")
    if low is None and declared is not None:
        low = number(declared, "min")
    if high is None and declared is not None:
        high = number(declared, "max")
    return low, high


def _check_settable_during_the_run(ref: VariableRef, source: str, where: str) -> None:
    """Actions and contexts are set at every interaction: FMI allows that only for inputs and tunable parameters."""
    if ref.causality == "parameter" and ref.variability in ("fixed", "constant"):
        raise ExperimentError(
            f"{source}: {where}: {ref.qualified} is a {ref.variability} parameter, which FMI lets a master set "
            f"only before initialization; set it once in [[fmu]] parameters = {{...}} instead"
        )


def _in_range(ref: VariableRef, value: int, source: str, where: str) -> int:
    bits, signed = _INTEGER_BITS.get(ref.type, (64, True))
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
    items = dict(ref.items)
    if items and value not in items.values():
        raise ExperimentError(
            f"{source}: {where}: {ref.qualified} is an Enumeration with items {items}; got {value} (not an item)"
        )
    if not low <= value <= high:
        raise ExperimentError(f"{source}: {where}: {ref.qualified} is {ref.type} ({low}..{high}); got {value}")
    return value


def _check_single_writer(source, connections, actions, contexts) -> None:
    writers: dict[str, str] = {}
    for i, (_, target) in enumerate(connections):
        writers[target.qualified] = f"connection[{i}]"
    for i, action in enumerate(actions):
        name = action.input.qualified
        if name in writers:
            raise ExperimentError(f"{source}: action[{i}].input: {name} is already set by {writers[name]}")
        writers[name] = f"action[{i}]"
    for context in contexts:
        for ref, _ in context.assignments:
            owner = writers.get(ref.qualified)
            if owner is not None:
                raise ExperimentError(
                    f"{source}: context.values.{context.name}: {ref.qualified} is already set by {owner}"
                )


def _default_step(fmus: list[FMUBinding], source: str) -> float:
    declared = {step for f in fmus if (step := default_step_size(f.description)) is not None}
    if len(declared) == 1:
        return declared.pop()
    reason = "no FMU declares a DefaultExperiment stepSize" if not declared else f"the FMUs declare {sorted(declared)}"
    raise ExperimentError(f"{source}: window.step: missing and {reason}; set the communication step in s")
