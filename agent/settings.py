"""The agent's settings: the experiment file's ``encoder``, ``agent`` and ``schedule`` sections.

The master passes those sections through as plain dicts; this module validates them with
pydantic, as ``cosim.experiment`` validates the rest of the file, and fills in the paper's
common hyper-parameters (Results, "all the presented test cases rely on the following
common set of settings"), so that only the experiment files differ between case studies.
Every problem is one line naming the key as written in the file and what would be right
(``agent.context_slots: Input should be greater than or equal to 1 (got 0)``), formatted by
``agent.validation``.

Some checks need what the file does not say, the number of levels of each action factor
(the master knows them from ``[[action]]``): ``parse_settings`` passes them to pydantic as
validation context, so the sections are only built through it.

The full schema, with both case studies written out, is in ``docs/agent.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from agent.validation import problems

CONTEXT_FACTOR = "context"
CLUSTER_MODALITY = "context_cluster"
SIGNAL_NORM_MODALITY = "signal_norm"
LEARNED_MODALITIES = (CLUSTER_MODALITY, SIGNAL_NORM_MODALITY)


class SettingsError(ValueError):
    """A setting of the ``encoder``, ``agent`` or ``schedule`` section is wrong; one line per problem."""


def _distinct(names: tuple[str, ...]) -> tuple[str, ...]:
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ValueError(f"expected distinct names, repeated: {repeated}")
    return names


# TOML keeps integers, floats and strings apart, and so do these: 3.0 or "3" is no count, true no number.
Count = Annotated[int, Field(strict=True, ge=1)]
Index = Annotated[int, Field(strict=True, ge=0)]
Number = Annotated[float, Field(strict=True)]
NonNegative = Annotated[float, Field(strict=True, ge=0.0)]
Positive = Annotated[float, Field(strict=True, gt=0.0)]
Probability = Annotated[float, Field(strict=True, ge=0.0, le=1.0)]
Percentile = Annotated[float, Field(strict=True, ge=0.0, le=100.0)]
Names = Annotated[tuple[Annotated[str, Field(strict=True, min_length=1)], ...], AfterValidator(_distinct)]


class _Section(BaseModel):
    # defaults are validated too, so that a cross-field check runs whether or not its key is given
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def _action_levels(info: ValidationInfo) -> tuple[int, ...]:
    if not info.context or "action_levels" not in info.context:
        raise TypeError("the agent's settings depend on the action factors: build them with parse_settings")
    return info.context["action_levels"]


class EncoderSettings(_Section):
    """Reservoir, clustering and signal-norm discretisation (paper, Methods)."""

    reservoir_size: Count = 400
    spectral_radius: Positive = 0.9
    density: Annotated[float, Field(strict=True, gt=0.0, le=1.0)] = 0.1
    signal_levels: Count = 6
    lower_percentile: Percentile = 10.0
    upper_percentile: Percentile = 90.0
    kmeans_batch_size: Count = 1024
    kmeans_n_init: Count = 3

    @field_validator("upper_percentile")
    @classmethod
    def _above_the_lower_percentile(cls, upper: float, info: ValidationInfo) -> float:
        lower = info.data.get("lower_percentile")
        if lower is not None and upper <= lower:
            raise ValueError(f"expected a percentile above lower_percentile = {lower}")
        return upper


class Preference(_Section):
    """Log-preferences ``C_i = scale * (i - 1) ** exponent`` over outcomes i = 1..n (Supplementary A)."""

    scale: Number = 1.0
    exponent: Positive = 1.0

    def log_preferences(self, n_outcomes: int) -> list[float]:
        return [self.scale * float(i) ** self.exponent for i in range(n_outcomes)]


class ModalityDependencies(_Section):
    """The factors each learned modality depends on; None (or empty): every factor."""

    context_cluster: Names | None = None
    signal_norm: Names | None = None


class NoveltySettings(_Section):
    """Novelty detection and online re-clustering (agent/novelty.py; docs/agent.md, "Novelty").

    Off by default: the encoder's clusters are then those of pre-learning, as in the paper.
    """

    enabled: Annotated[bool, Field(strict=True)] = False
    # the per-window statistic: the reservoir feature's distance to its nearest centroid over
    # that cluster's radius (the radius_percentile-th percentile of its members' distances)
    statistic: Literal["distance"] = "distance"
    radius_percentile: Annotated[float, Field(strict=True, gt=0.0, lt=100.0)] = 95.0
    # a regime is new when the statistic stays above threshold for `windows` windows running
    threshold: Positive = 1.5
    windows: Count = 5
    # the bound on the clusters, pre-learning's context_slots included
    max_clusters: Count = 6


class AgentSettings(_Section):
    """The generative model's description and the agent's hyper-parameters.

    Field order matters: a check reads the fields above it (pydantic validates in order).
    """

    context_slots: Count = 3
    context_persistence: Probability = 0.9
    # One name per action factor, in the master's order; None -> "action_0", "action_1", ...
    controlled_factors: Names | None = None
    # Level each controlled factor starts in (D is concentrated there); None -> all 0.
    initial_levels: tuple[Index, ...] | None = None
    initial_context: Index = 0
    # Controlled factors the agent also observes directly (the frame's k_c, k_b).
    identity_observations: Names = ()
    modality_dependencies: ModalityDependencies = ModalityDependencies()
    preferences: dict[str, Preference] = Field(default_factory=dict)
    learning_rate: Probability = 0.6
    prior_noise_variance: NonNegative = 5e-4
    prior_concentration: Positive = 1.0
    initial_prior_amplitude: NonNegative = 100.0
    gamma: Positive = 16.0
    # State inference: at most inference_iterations fixed-point iterations, stopped once the
    # free energy changes by less than inference_tolerance between two (pymdp.legacy's num_iter
    # and dF_tol, its defaults: the paper's reference); tolerance 0 runs every iteration, as
    # pymdp 1.x does (its default: 16). agent/state_inference.py.
    inference_iterations: Count = 10
    inference_tolerance: NonNegative = 0.001
    # Parameter information gain: SPM's 1/a - 1/a0 as pymdp.legacy (the paper's reference
    # implementation), or pymdp 1.x's exact Dirichlet KL ("exact").
    parameter_info_gain: Literal["spm", "exact"] = "spm"
    # The next action (agent/action_selection.py): pymdp.legacy's stochastic selection, drawn per
    # factor from softmax(action_precision * ln p(u)), or "argmax" of p(u), or pymdp 1.x's
    # "sample_policy" (a policy from softmax(action_precision * ln q(pi))).
    action_selection: Literal["sample", "argmax", "sample_policy"] = "sample"
    action_precision: Positive = 16.0
    novelty: NoveltySettings = NoveltySettings()

    @field_validator("novelty")
    @classmethod
    def _room_for_a_new_cluster(cls, novelty: NoveltySettings, info: ValidationInfo) -> NoveltySettings:
        slots = info.data.get("context_slots")
        if novelty.enabled and slots is not None and novelty.max_clusters <= slots:
            raise ValueError(f"max_clusters = {novelty.max_clusters} leaves no room above context_slots = {slots}")
        return novelty

    @field_validator("controlled_factors")
    @classmethod
    def _one_name_per_action_factor(cls, names: tuple[str, ...] | None, info: ValidationInfo) -> tuple[str, ...]:
        n_factors = len(_action_levels(info))
        if names is None:
            return tuple(f"action_{i}" for i in range(n_factors))
        if len(names) != n_factors:
            raise ValueError(f"expected one name per action factor ({n_factors})")
        if CONTEXT_FACTOR in names:
            raise ValueError(f"expected names other than the hidden factor's '{CONTEXT_FACTOR}'")
        return names

    @field_validator("initial_levels")
    @classmethod
    def _levels_of_the_action_factors(cls, initial: tuple[int, ...] | None, info: ValidationInfo) -> tuple[int, ...]:
        action_levels = _action_levels(info)
        if initial is None:
            return (0,) * len(action_levels)
        if len(initial) != len(action_levels):
            raise ValueError(f"expected one level index per action factor ({len(action_levels)})")
        names = info.data.get("controlled_factors") or [f"factor {i}" for i in range(len(action_levels))]
        for i, (level, n, name) in enumerate(zip(initial, action_levels, names)):
            if level >= n:
                raise ValueError(f"entry {i} ({name}) is {level}; expected a level index below its {n} levels")
        return initial

    @field_validator("initial_context")
    @classmethod
    def _a_context_slot(cls, slot: int, info: ValidationInfo) -> int:
        slots = info.data.get("context_slots")
        if slots is not None and slot >= slots:
            raise ValueError(f"expected a slot index below context_slots = {slots}")
        return slot

    @field_validator("identity_observations")
    @classmethod
    def _controlled_factors_only(cls, names: tuple[str, ...], info: ValidationInfo) -> tuple[str, ...]:
        controlled = info.data.get("controlled_factors")
        if controlled is not None and not set(names) <= set(controlled):
            raise ValueError(f"expected names of controlled factors {list(controlled)}")
        return names

    @field_validator("modality_dependencies")
    @classmethod
    def _known_factors(cls, dependencies: ModalityDependencies, info: ValidationInfo) -> ModalityDependencies:
        controlled = info.data.get("controlled_factors")
        if controlled is None:
            return dependencies
        factors = list(controlled) + [CONTEXT_FACTOR]
        for modality in LEARNED_MODALITIES:
            unknown = [name for name in getattr(dependencies, modality) or () if name not in factors]
            if unknown:
                raise ValueError(f"{modality} names {unknown}; expected names of factors {factors}")
        return dependencies

    @field_validator("preferences")
    @classmethod
    def _known_modalities(cls, preferences: dict[str, Preference], info: ValidationInfo) -> dict[str, Preference]:
        if "identity_observations" not in info.data:  # already reported; its names are unknown
            return preferences
        modalities = list(LEARNED_MODALITIES) + list(info.data["identity_observations"])
        unknown = sorted(set(preferences) - set(modalities))
        if unknown:
            raise ValueError(f"{unknown} are no modalities; expected keys among {modalities}")
        return preferences


class ModelReductionSettings(_Section):
    """Bayesian model reduction of one controlled factor (Supplementary C)."""

    step: Count
    factor: str
    remove: Count
    initial_state_learning_rate: Positive = 1.0
    prior_concentration: Positive = 1.0
    removed_concentration: Positive = 1e-3

    @field_validator("factor")
    @classmethod
    def _a_controlled_factor(cls, factor: str, info: ValidationInfo) -> str:
        controlled = info.context.get("controlled_factors") if info.context else None
        if controlled is not None and factor not in controlled:
            raise ValueError(f"expected one of the controlled factors {list(controlled)}")
        return factor

    @field_validator("remove")
    @classmethod
    def _fewer_than_its_levels(cls, remove: int, info: ValidationInfo) -> int:
        controlled = info.context.get("controlled_factors") if info.context else None
        factor = info.data.get("factor")
        if controlled is not None and factor in controlled:
            n_levels = _action_levels(info)[controlled.index(factor)]
            if remove >= n_levels:
                raise ValueError(f"expected fewer than the {n_levels} levels of {factor}")
        return remove


class ScheduleSettings(BaseModel):
    """The parts of ``schedule`` the agent reads; the master's own keys (prelearning, active) pass."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    model_reduction: ModelReductionSettings | None = None


class PolicySettings(BaseModel):
    model_config = ConfigDict(frozen=True)

    encoder: EncoderSettings
    agent: AgentSettings
    schedule: ScheduleSettings


def parse_settings(settings: Mapping[str, Any], action_levels: tuple[int, ...]) -> PolicySettings:
    """Validate the experiment's sections and fill in the paper's defaults; every problem is reported at once.

    Sections other than ``encoder``, ``agent`` and ``schedule`` (``metric``) are the master's.
    """
    if not isinstance(settings, Mapping):
        raise SettingsError(f"settings: expected a dict of sections (encoder, agent, schedule), got {settings!r}")
    action_levels = tuple(int(n) for n in action_levels)
    lines: list[str] = []
    encoder = _validated(EncoderSettings, "encoder", settings, {}, lines)
    agent = _validated(AgentSettings, "agent", settings, {"action_levels": action_levels}, lines)
    # model_reduction.factor is checked against the agent's factor names, once those are known
    names = agent.controlled_factors if agent else None
    context = {"action_levels": action_levels, "controlled_factors": names}
    schedule = _validated(ScheduleSettings, "schedule", settings, context, lines)
    if lines:
        raise SettingsError("\n".join(lines))
    return PolicySettings(encoder=encoder, agent=agent, schedule=schedule)


def _validated(model: type[BaseModel], section: str, settings: Mapping[str, Any], context: dict, lines: list[str]):
    """The section validated by ``model``, or None with its problems appended to ``lines``."""
    try:
        return model.model_validate(settings.get(section, {}), context=context)
    except ValidationError as error:
        lines.extend(problems(error, model, prefix=(section,)))
        return None
