"""The experiment file (TOML): its schema, validated on load, and its resolved copy.

Every section is documented with an example in ``docs/experiment.md``. Errors name the
file, the key (``action[0].levels``) and what is expected. Names of FMU variables are
checked later, against the FMUs themselves (``cosim.experiment.bindings``).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from agent.metrics import EFFICIENCY_MAX, EFFICIENCY_MIN
from agent.validation import problems

Scalar = bool | int | float | str  # bool first: TOML true must stay a bool; str: an Enumeration item


class ExperimentError(ValueError):
    """An experiment file that cannot be run as written; the message says where and why."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class FMUEntry(_Section):
    """``[[fmu]]``: one FMU instance (per seed)."""

    path: str  # relative to the experiment file
    instance: str = Field(default="", pattern=r"^[A-Za-z_][A-Za-z0-9_\-]*$|^$")
    parameters: dict[str, Scalar] = Field(default_factory=dict)  # set before initialization
    # s one FMI call may take before the master gives the FMU up (FMUs in worker processes)
    timeout: float = Field(default=60.0, gt=0.0)
    # MiB the FMU archive may unpack to: refused above it, before anything is written
    max_unpacked_mib: float = Field(default=4096.0, gt=0.0)
    _system: str = PrivateAttr(default="")  # the SSP it comes from; "" for an [[fmu]] of the file


class Connection(_Section):
    """``[[connection]]``: an output feeding an input, ``"instance.variable"`` on both sides."""

    source: str = Field(alias="from")
    to: str
    _system: str = PrivateAttr(default="")  # the SSP it comes from; "" for a [[connection]] of the file


class ContextSection(_Section):
    """``[context]``: the hidden context, a Markov chain over named input assignments."""

    values: dict[str, dict[str, Scalar]]  # context name -> {input: value}; order = index
    switching_probability: float = Field(ge=0.0, le=1.0)  # per interaction, to any other context
    initial: str = ""  # context at the first interaction; default: the first one

    @model_validator(mode="after")
    def _initial_is_a_context(self) -> ContextSection:
        if not self.values:
            raise ValueError("needs at least one context under [context.values]")
        if not self.initial:
            self.initial = next(iter(self.values))
        elif self.initial not in self.values:
            raise ValueError(f"initial = {self.initial!r} is not one of the contexts {list(self.values)}")
        return self


class ActionEntry(_Section):
    """``[[action]]``: one action factor, an FMU input and the values of its levels."""

    name: str
    input: str
    levels: list[Scalar] = Field(min_length=1)


class SensorEntry(_Section):
    """``[[sensor]]``: an FMU output recorded in every window."""

    output: str
    name: str = ""  # default: the output's name
    noise: float = Field(default=0.05, ge=0.0)  # std relative to the channel's RMS over the window

    @model_validator(mode="after")
    def _default_name(self) -> SensorEntry:
        if not self.name:
            self.name = self.output
        return self


class WindowSection(_Section):
    """``[window]``: communication step (s) and samples per window ``N_l``."""

    step: float | None = Field(default=None, gt=0.0)  # default: the FMU's DefaultExperiment stepSize
    samples: int = Field(default=10, ge=1)
    # the FMUs' outputs do not change within a window (a static model): the master steps each FMU
    # once per window and reads once (docs/experiment.md, "[window]"); checked in every seed's first window
    constant_outputs: bool = False


class ScheduleSection(BaseModel):
    """``[schedule]``: interaction counts; other keys (e.g. model reduction) go to the policy."""

    model_config = ConfigDict(extra="allow")
    prelearning: int = Field(default=1000, ge=0)
    active: int = Field(default=1000, ge=0)


class ResultsSection(_Section):
    """``[results]``: how the run directory is written."""

    flush_seconds: float = Field(default=2.0, gt=0.0)  # step-log flush interval, s of wall time
    snapshot_every: int = Field(default=0, ge=0)  # active interactions between snapshots; 0: at the end
    windows: bool = True  # store each noisy window in the step log


class MetricSection(_Section):
    """``[metric]``: the case's score (paper, Supplementary B), computed by ``cogmech report``.

    ``performance``: J_E, the time mean of the signal-norm level (beam). ``efficiency``:
    J_eta with o_k the sum of the ``effort`` factors' values (default: every action
    factor) and eta min-max scaled by ``bounds`` (frame). ``reward``: what the Gymnasium
    environment (``cosim.gym``) returns per step, ``signal_level`` (the case's score on
    signal levels fitted to pre-learning) or ``signal_energy`` (E(U), or (E(U) o_k)^-1).
    """

    kind: Literal["performance", "efficiency"] = "performance"
    reward: Literal["signal_level", "signal_energy"] = "signal_level"
    effort: list[str] | None = None
    bounds: tuple[float, float] = (EFFICIENCY_MIN, EFFICIENCY_MAX)

    @field_validator("bounds")
    @classmethod
    def _bounds_are_ordered(cls, bounds: tuple[float, float]) -> tuple[float, float]:
        if not bounds[0] < bounds[1]:
            raise ValueError(f"expected [eta_min, eta_max] with eta_min < eta_max, got {list(bounds)}")
        return bounds


class Experiment(_Section):
    system: str | None = None  # an SSP (.ssp, .ssd or directory): its components and connections come first
    fmu: list[FMUEntry] = Field(default_factory=list)
    connection: list[Connection] = Field(default_factory=list)
    context: ContextSection | None = None
    action: list[ActionEntry] = Field(min_length=1)
    sensor: list[SensorEntry] = Field(min_length=1)
    window: WindowSection = Field(default_factory=WindowSection)
    schedule: ScheduleSection = Field(default_factory=ScheduleSection)
    results: ResultsSection = Field(default_factory=ResultsSection)
    policy: str = "random"  # default decision maker; `cogmech run --policy` overrides it
    encoder: dict[str, Any] = Field(default_factory=dict)
    agent: dict[str, Any] = Field(default_factory=dict)
    metric: MetricSection = Field(default_factory=MetricSection)

    @field_validator("fmu")
    @classmethod
    def _instances_are_unique(cls, entries: list[FMUEntry]) -> list[FMUEntry]:
        for i, entry in enumerate(entries):
            if not entry.instance:
                entry.instance = Path(entry.path).stem if len(entries) == 1 else ""
            if not entry.instance:
                raise ValueError(f"fmu[{i}] needs an instance name when there are several FMUs")
        names = [entry.instance for entry in entries]
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise ValueError(f"instance names must be unique, repeated: {duplicates}")
        return entries

    @model_validator(mode="after")
    def _names_are_unique(self) -> Experiment:
        if not self.fmu and self.system is None:
            raise ValueError("needs FMUs: [[fmu]] entries, or system = an SSP file (.ssp or .ssd)")
        for section, names in (("action", [a.name for a in self.action]), ("sensor", [s.name for s in self.sensor])):
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise ValueError(f"[[{section}]] names must be unique, repeated: {repeated}")
        actions = [a.name for a in self.action]
        unknown = [name for name in self.metric.effort or () if name not in actions]
        if unknown:
            raise ValueError(f"metric.effort: {unknown} are not action factors (expected some of {actions})")
        return self

    @property
    def effort(self) -> tuple[str, ...]:
        """The action factors whose values add up to the effort o_k of the efficiency score."""
        if self.metric.effort is not None:
            return tuple(self.metric.effort)
        return tuple(a.name for a in self.action) if self.metric.kind == "efficiency" else ()

    @property
    def context_names(self) -> tuple[str, ...]:
        return tuple(self.context.values) if self.context else ("none",)

    def policy_settings(self) -> dict[str, Any]:
        """The sections passed through to the policy (``PolicySpec.settings``)."""
        return {
            "encoder": dict(self.encoder),
            "agent": dict(self.agent),
            "schedule": self.schedule.model_dump(),
            "metric": self.metric.model_dump(mode="json", exclude_unset=True),
        }


def load_experiment(path: str | Path) -> tuple[Experiment, Path]:
    """Parse and validate the experiment file; FMU paths become absolute.

    Returns the experiment and the file's directory.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ExperimentError(f"{path}: no such experiment file") from None
    except IsADirectoryError:
        raise ExperimentError(f"{path}: a directory, not an experiment file") from None
    except UnicodeDecodeError as error:
        raise ExperimentError(f"{path}: not UTF-8 text (byte {error.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as error:
        raise ExperimentError(f"{path}: not valid TOML ({error})") from None
    experiment = parse_experiment(raw, str(path))
    for entry in experiment.fmu:
        fmu_path = Path(entry.path)
        if not fmu_path.is_absolute():
            fmu_path = (path.parent / fmu_path).resolve()
        entry.path = str(fmu_path)
    return experiment, path.parent


def parse_experiment(raw: dict[str, Any], source: str) -> Experiment:
    """Validate ``raw``; a ``system`` (relative to ``source``'s directory) adds its instances and connections."""
    try:
        experiment = Experiment.model_validate(raw)
    except ValidationError as error:
        raise ExperimentError(_describe(error, source)) from None
    if experiment.system is not None:
        from cosim.experiment.system import add_system

        system = Path(experiment.system)
        experiment.system = str(system if system.is_absolute() else (Path(source).parent / system).resolve())
        add_system(experiment, source)
    return experiment


def _describe(error: ValidationError, source: str) -> str:
    lines = [f"{source}: {error.error_count()} problem(s) in the experiment file:"]
    lines += [f"  {line}" for line in problems(error, Experiment)]
    return "\n".join(lines)


def resolved_document(experiment: Experiment) -> str:
    """The experiment as TOML with every default filled in and absolute FMU paths.

    What came from the ``system`` stays in it: reading the document again adds it again.
    """
    document = experiment.model_dump(by_alias=True, exclude_none=True)
    document["fmu"] = [dumped for entry, dumped in zip(experiment.fmu, document["fmu"]) if not entry._system]
    document["connection"] = [
        dumped for entry, dumped in zip(experiment.connection, document["connection"]) if not entry._system
    ]
    import tomli_w

    return tomli_w.dumps(document)
