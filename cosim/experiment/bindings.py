"""Bind an experiment's variable names to the FMUs' variables (value references, types).

This is where an experiment file meets the FMUs it names: every name is looked up in the
model descriptions, its causality and type are checked against its use, and a name the
FMU lacks is reported with the closest names it has. Nothing here instantiates an FMU.

A variable is written ``instance.variable``; with a single FMU the instance prefix may
be left out. Instance names contain no dots, so the first dot separates the two even
when the variable's own name has dots (``body.frame_a.r[1]``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

from fmpy.model_description import ModelDescription

from cosim.experiment.schema import Experiment, ExperimentError
from cosim.fmi.model_description import (
    SUPPORTED_TYPES,
    UnknownVariableError,
    default_step_size,
    find_variable,
    read_model_description,
)

SETTABLE = {"input", "parameter"}


class FixedStepWarning(UserWarning):
    """An FMU without variable communication step size is stepped by another step than its default."""


READABLE = {"output", "local"}


@dataclass(frozen=True)
class VariableRef:
    """One FMU variable of one instance."""

    instance: str
    name: str
    type: str  # "Real", "Integer" or "Boolean" (Enumerations are read and set as Integer)
    value_reference: int
    causality: str
    variability: str

    @property
    def qualified(self) -> str:
        return f"{self.instance}.{self.name}"


Assignment = tuple[VariableRef, float | int | bool]


@dataclass(frozen=True)
class FMUBinding:
    path: Path
    instance: str
    description: ModelDescription
    parameters: tuple[Assignment, ...]
    timeout: float = 60.0  # s one FMI call may take, in a worker process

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

    @property
    def only_once_per_process(self) -> bool:
        return any(f.description.coSimulation.canBeInstantiatedOnlyOncePerProcess for f in self.fmus)


def bind(experiment: Experiment, source: str | Path) -> Bindings:
    """Check every name in ``experiment`` against its FMUs; ``source`` is the file, for errors."""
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
        actions.append(ActionBinding(action.name, ref, lookup.values(ref, action.levels, f"action[{i}].levels")))
    contexts = _bind_contexts(experiment, lookup)
    sensors = [  # Integer and Boolean outputs are read as floats
        SensorBinding(sensor.name, lookup.ref(sensor.output, f"sensor[{i}].output", READABLE), sensor.noise)
        for i, sensor in enumerate(experiment.sensor)
    ]
    _check_single_writer(source, connections, actions, contexts)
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
    )


def _bind_fmus(experiment: Experiment, lookup: _Lookup) -> list[FMUBinding]:
    fmus = []
    for i, entry in enumerate(experiment.fmu):
        parameters = []
        for name, value in entry.parameters.items():
            where = f"fmu[{i}].parameters.{name}"
            ref = lookup.ref(f"{entry.instance}.{name}", where, SETTABLE)
            parameters.append((ref, lookup.value(ref, value, where)))
        fmus.append(
            FMUBinding(
                Path(entry.path),
                entry.instance,
                lookup.descriptions[entry.instance],
                tuple(parameters),
                entry.timeout,
            )
        )
    return fmus


def _bind_connections(experiment: Experiment, lookup: _Lookup) -> list[tuple[VariableRef, VariableRef]]:
    connections = []
    for i, connection in enumerate(experiment.connection):
        output = lookup.ref(connection.source, f"connection[{i}].from", {"output"})
        target = lookup.ref(connection.to, f"connection[{i}].to", {"input"})
        if output.type != target.type:
            raise ExperimentError(
                f"{lookup.source}: connection[{i}]: {output.qualified} is {output.type} but {target.qualified} is "
                f"{target.type}; connect variables of the same type"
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

    def ref(self, text: str, where: str, causalities: set[str]) -> VariableRef:
        instance, name = self._split(text, where)
        description = self.descriptions[instance]
        try:
            variable = find_variable(description, name, f"{self.source}: {where}")
        except UnknownVariableError as error:
            raise ExperimentError(str(error)) from None
        if variable.type not in SUPPORTED_TYPES:
            raise ExperimentError(
                f"{self.source}: {where}: {instance}.{name} is a {variable.type}; only Real, Integer, Boolean "
                "and Enumeration variables can be used"
            )
        if variable.causality not in causalities:
            raise ExperimentError(
                f"{self.source}: {where}: {instance}.{name} has causality {variable.causality!r}; "
                f"expected {' or '.join(sorted(causalities))}"
            )
        kind = "Integer" if variable.type == "Enumeration" else variable.type
        return VariableRef(instance, name, kind, variable.valueReference, variable.causality, variable.variability)

    def value(self, ref: VariableRef, value, where: str):
        return _convert(ref, value, self.source, where)

    def values(self, ref: VariableRef, values, where: str) -> tuple:
        return tuple(_convert(ref, v, self.source, f"{where}[{j}]") for j, v in enumerate(values))

    def _split(self, text: str, where: str) -> tuple[str, str]:
        head, dot, tail = text.partition(".")
        if dot and head in self.descriptions:
            return head, tail
        if len(self.descriptions) == 1:
            return next(iter(self.descriptions)), text
        raise ExperimentError(
            f"{self.source}: {where}: {text!r} does not start with an instance name; write "
            f"'instance.variable' with instance one of {sorted(self.descriptions)}"
        )


def _convert(ref: VariableRef, value, source: str, where: str):
    if ref.type == "Real":
        if isinstance(value, bool):
            raise ExperimentError(f"{source}: {where}: {ref.qualified} is Real; got the boolean {value}")
        return float(value)
    if ref.type == "Integer":
        if isinstance(value, bool) or float(value) != int(value):
            raise ExperimentError(f"{source}: {where}: {ref.qualified} is Integer; got {value!r}")
        return int(value)
    if isinstance(value, bool) or value in (0, 1):
        return bool(value)
    raise ExperimentError(f"{source}: {where}: {ref.qualified} is Boolean; got {value!r} (use true or false)")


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
