"""The agent's settings: the experiment file's ``encoder``, ``agent`` and ``schedule`` sections.

The master passes those sections through as plain dicts; this module validates them and
fills in the paper's common hyper-parameters (Results, "all the presented test cases rely
on the following common set of settings"), so that only the experiment files differ
between case studies. An error names the key, what was given and what would be right:
``agent.context_slots: expected a positive integer, got 0``.

The full schema, with both case studies written out, is in ``docs/agent.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

CONTEXT_FACTOR = "context"
CLUSTER_MODALITY = "context_cluster"
SIGNAL_NORM_MODALITY = "signal_norm"


class SettingsError(ValueError):
    """A setting of the ``encoder``, ``agent`` or ``schedule`` section is wrong."""


@dataclass(frozen=True)
class EncoderSettings:
    """Reservoir, clustering and signal-norm discretisation (paper, Methods)."""

    reservoir_size: int = 400
    spectral_radius: float = 0.9
    density: float = 0.1
    signal_levels: int = 6
    lower_percentile: float = 10.0
    upper_percentile: float = 90.0
    kmeans_batch_size: int = 1024
    kmeans_n_init: int = 3


@dataclass(frozen=True)
class Preference:
    """Log-preferences ``C_i = scale * (i - 1) ** exponent`` over outcomes i = 1..n (Supplementary A)."""

    scale: float = 1.0
    exponent: float = 1.0

    def log_preferences(self, n_outcomes: int) -> list[float]:
        return [self.scale * float(i) ** self.exponent for i in range(n_outcomes)]


@dataclass(frozen=True)
class AgentSettings:
    """The generative model's description and the agent's hyper-parameters."""

    context_slots: int = 3
    context_persistence: float = 0.9
    # One name per action factor, in the master's order; None -> "action_0", "action_1", ...
    controlled_factors: tuple[str, ...] | None = None
    # Level each controlled factor starts in (D is concentrated there); None -> all 0.
    initial_levels: tuple[int, ...] | None = None
    initial_context: int = 0
    # Controlled factors the agent also observes directly (the frame's k_c, k_b).
    identity_observations: tuple[str, ...] = ()
    # Factors each learned modality depends on; a missing modality depends on every factor.
    modality_dependencies: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    preferences: Mapping[str, Preference] = field(default_factory=dict)
    learning_rate: float = 0.6
    prior_noise_variance: float = 5e-4
    prior_concentration: float = 1.0
    initial_prior_amplitude: float = 100.0
    gamma: float = 16.0
    inference_iterations: int = 16
    # Parameter information gain: pymdp 1.x's exact Dirichlet KL, or SPM's 1/a - 1/a0 ("spm").
    parameter_info_gain: str = "exact"


@dataclass(frozen=True)
class ModelReductionSettings:
    """Bayesian model reduction of one controlled factor (Supplementary C)."""

    step: int
    factor: str
    remove: int
    initial_state_learning_rate: float = 1.0
    prior_concentration: float = 1.0
    removed_concentration: float = 1e-3


@dataclass(frozen=True)
class ScheduleSettings:
    """The parts of ``schedule`` the agent reads (the master owns the rest)."""

    model_reduction: ModelReductionSettings | None = None


@dataclass(frozen=True)
class PolicySettings:
    encoder: EncoderSettings
    agent: AgentSettings
    schedule: ScheduleSettings


def _fail(where: str, expected: str, got: Any) -> SettingsError:
    return SettingsError(f"{where}: expected {expected}, got {got!r}")


def _positive_int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise _fail(where, "a positive integer", value)
    return value


def _non_negative_int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _fail(where, "a non-negative integer", value)
    return value


def _number(
    where: str, value: Any, low: float | None = None, high: float | None = None, low_open: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, "a number", value)
    value = float(value)
    if low is not None and (value < low or (low_open and value == low)):
        bound = f"> {low}" if low_open else f">= {low}"
        raise _fail(where, f"a number {bound}" + (f" and <= {high}" if high is not None else ""), value)
    if high is not None and value > high:
        raise _fail(where, f"a number <= {high}", value)
    return value


def _names(where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) and v for v in value):
        raise _fail(where, "a list of names (strings)", value)
    if len(set(value)) != len(value):
        raise _fail(where, "distinct names", value)
    return tuple(value)


def _section(settings: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    section = settings.get(name, {})
    if not isinstance(section, Mapping):
        raise _fail(name, "a table (dict)", section)
    return section


def _choice(where: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise _fail(where, f"one of {list(choices)}", value)
    return value


def _reject_unknown(name: str, section: Mapping[str, Any], known: set[str]) -> None:
    unknown = sorted(set(section) - known)
    if unknown:
        raise SettingsError(f"{name}.{unknown[0]}: unknown key; expected one of {sorted(known)}")


def _encoder(section: Mapping[str, Any]) -> EncoderSettings:
    _reject_unknown("encoder", section, set(EncoderSettings.__dataclass_fields__))
    d = EncoderSettings()
    s = dict(section)
    lower = _number("encoder.lower_percentile", s.get("lower_percentile", d.lower_percentile), 0.0, 100.0)
    upper = _number("encoder.upper_percentile", s.get("upper_percentile", d.upper_percentile), 0.0, 100.0)
    if upper <= lower:
        raise _fail("encoder.upper_percentile", f"a percentile above encoder.lower_percentile = {lower}", upper)
    return EncoderSettings(
        reservoir_size=_positive_int("encoder.reservoir_size", s.get("reservoir_size", d.reservoir_size)),
        spectral_radius=_number(
            "encoder.spectral_radius", s.get("spectral_radius", d.spectral_radius), 0.0, low_open=True
        ),
        density=_number("encoder.density", s.get("density", d.density), 0.0, 1.0, low_open=True),
        signal_levels=_positive_int("encoder.signal_levels", s.get("signal_levels", d.signal_levels)),
        lower_percentile=lower,
        upper_percentile=upper,
        kmeans_batch_size=_positive_int("encoder.kmeans_batch_size", s.get("kmeans_batch_size", d.kmeans_batch_size)),
        kmeans_n_init=_positive_int("encoder.kmeans_n_init", s.get("kmeans_n_init", d.kmeans_n_init)),
    )


def _preference(where: str, value: Any) -> Preference:
    if not isinstance(value, Mapping):
        raise _fail(where, "a table {scale = number, exponent = number}", value)
    _reject_unknown(where, value, {"scale", "exponent"})
    return Preference(
        scale=_number(f"{where}.scale", value.get("scale", 1.0)),
        exponent=_number(f"{where}.exponent", value.get("exponent", 1.0), 0.0, low_open=True),
    )


def _agent(section: Mapping[str, Any], action_levels: tuple[int, ...]) -> AgentSettings:
    _reject_unknown("agent", section, set(AgentSettings.__dataclass_fields__))
    d = AgentSettings()
    s = dict(section)
    n_factors = len(action_levels)
    names = s.get("controlled_factors")
    names = (
        _names("agent.controlled_factors", names)
        if names is not None
        else tuple(f"action_{i}" for i in range(n_factors))
    )
    if len(names) != n_factors:
        raise _fail("agent.controlled_factors", f"one name per action factor ({n_factors})", list(names))
    if CONTEXT_FACTOR in names:
        raise _fail("agent.controlled_factors", f"names other than the hidden factor '{CONTEXT_FACTOR}'", list(names))
    initial = s.get("initial_levels", [0] * n_factors)
    if not isinstance(initial, (list, tuple)) or len(initial) != n_factors:
        raise _fail("agent.initial_levels", f"a list of {n_factors} level indices", initial)
    for i, (level, n) in enumerate(zip(initial, action_levels)):
        _non_negative_int(f"agent.initial_levels[{i}]", level)
        if level >= n:
            raise _fail(f"agent.initial_levels[{i}]", f"a level index below {n} ({names[i]} has {n} levels)", level)
    slots = _positive_int("agent.context_slots", s.get("context_slots", d.context_slots))
    initial_context = _non_negative_int("agent.initial_context", s.get("initial_context", d.initial_context))
    if initial_context >= slots:
        raise _fail("agent.initial_context", f"a slot index below agent.context_slots = {slots}", initial_context)
    identity = _names("agent.identity_observations", s.get("identity_observations", []))
    for name in identity:
        if name not in names:
            raise _fail("agent.identity_observations", f"names of controlled factors {list(names)}", name)
    learned = (CLUSTER_MODALITY, SIGNAL_NORM_MODALITY)
    factor_names = names + (CONTEXT_FACTOR,)
    dependencies_in = s.get("modality_dependencies", {})
    if not isinstance(dependencies_in, Mapping):
        raise _fail("agent.modality_dependencies", "a table {modality = [factor names]}", dependencies_in)
    _reject_unknown("agent.modality_dependencies", dependencies_in, set(learned))
    dependencies = {}
    for modality, deps in dependencies_in.items():
        deps = _names(f"agent.modality_dependencies.{modality}", deps)
        for dep in deps:
            if dep not in factor_names:
                raise _fail(f"agent.modality_dependencies.{modality}", f"names of factors {list(factor_names)}", dep)
        dependencies[modality] = deps
    preferences_in = s.get("preferences", {})
    if not isinstance(preferences_in, Mapping):
        raise _fail("agent.preferences", "a table {modality = {scale, exponent}}", preferences_in)
    _reject_unknown("agent.preferences", preferences_in, set(learned) | set(identity))
    preferences = {m: _preference(f"agent.preferences.{m}", v) for m, v in preferences_in.items()}
    return AgentSettings(
        context_slots=slots,
        context_persistence=_number(
            "agent.context_persistence", s.get("context_persistence", d.context_persistence), 0.0, 1.0
        ),
        controlled_factors=names,
        initial_levels=tuple(initial),
        initial_context=initial_context,
        identity_observations=identity,
        modality_dependencies=dependencies,
        preferences=preferences,
        learning_rate=_number("agent.learning_rate", s.get("learning_rate", d.learning_rate), 0.0, 1.0),
        prior_noise_variance=_number(
            "agent.prior_noise_variance", s.get("prior_noise_variance", d.prior_noise_variance), 0.0
        ),
        prior_concentration=_number(
            "agent.prior_concentration", s.get("prior_concentration", d.prior_concentration), 0.0, low_open=True
        ),
        initial_prior_amplitude=_number(
            "agent.initial_prior_amplitude", s.get("initial_prior_amplitude", d.initial_prior_amplitude), 0.0
        ),
        gamma=_number("agent.gamma", s.get("gamma", d.gamma), 0.0, low_open=True),
        inference_iterations=_positive_int(
            "agent.inference_iterations", s.get("inference_iterations", d.inference_iterations)
        ),
        parameter_info_gain=_choice(
            "agent.parameter_info_gain", s.get("parameter_info_gain", d.parameter_info_gain), ("exact", "spm")
        ),
    )


def _model_reduction(value: Any, agent: AgentSettings, action_levels: tuple[int, ...]) -> ModelReductionSettings:
    where = "schedule.model_reduction"
    if not isinstance(value, Mapping):
        raise _fail(where, "a table {step = int, factor = name, remove = int}", value)
    _reject_unknown(where, value, set(ModelReductionSettings.__dataclass_fields__))
    for key in ("step", "factor", "remove"):
        if key not in value:
            raise SettingsError(f"{where}.{key}: missing; expected step = int, factor = name, remove = int")
    factor = value["factor"]
    if factor not in agent.controlled_factors:
        raise _fail(f"{where}.factor", f"one of the controlled factors {list(agent.controlled_factors)}", factor)
    n_levels = action_levels[agent.controlled_factors.index(factor)]
    remove = _positive_int(f"{where}.remove", value["remove"])
    if remove >= n_levels:
        raise _fail(f"{where}.remove", f"fewer than the {n_levels} levels of {factor}", remove)
    return ModelReductionSettings(
        step=_positive_int(f"{where}.step", value["step"]),
        factor=factor,
        remove=remove,
        initial_state_learning_rate=_number(
            f"{where}.initial_state_learning_rate", value.get("initial_state_learning_rate", 1.0), 0.0, low_open=True
        ),
        prior_concentration=_number(
            f"{where}.prior_concentration", value.get("prior_concentration", 1.0), 0.0, low_open=True
        ),
        removed_concentration=_number(
            f"{where}.removed_concentration", value.get("removed_concentration", 1e-3), 0.0, low_open=True
        ),
    )


def parse_settings(settings: Mapping[str, Any], action_levels: tuple[int, ...]) -> PolicySettings:
    """Validate the experiment's sections and fill in the paper's defaults."""
    if not isinstance(settings, Mapping):
        raise _fail("settings", "a dict of sections (encoder, agent, schedule, metric)", settings)
    encoder = _encoder(_section(settings, "encoder"))
    agent = _agent(_section(settings, "agent"), action_levels)
    schedule = _section(settings, "schedule")
    reduction = schedule.get("model_reduction")
    reduction = _model_reduction(reduction, agent, action_levels) if reduction is not None else None
    return PolicySettings(encoder=encoder, agent=agent, schedule=ScheduleSettings(model_reduction=reduction))
