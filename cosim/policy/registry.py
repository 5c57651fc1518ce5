"""Decision makers by name: the agent's variants (``agent``) and the random baseline.

The one list of policy names: the CLI's choices and the sweep's default agents, the
report's order, the figures' labels and colours all come from here. Building a policy
loads its library only then (JAX and pymdp for the agent).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from agent.variants import VARIANTS, variant

if TYPE_CHECKING:
    from cosim.policy.protocol import Policy, PolicySpec


@dataclass(frozen=True)
class PolicyEntry:
    name: str
    label: str  # as figures and tables name it
    colour: str  # a matplotlib colour, the same in every figure
    agent_variant: bool  # one of the agent's variants (it learns and reports beliefs)


_AGENT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")  # in the agent's variant order
RANDOM = PolicyEntry("random", "random", "tab:gray", agent_variant=False)
POLICIES: dict[str, PolicyEntry] = {
    entry.name: entry
    for entry in [
        *(
            PolicyEntry(name, variant(name).label, colour, agent_variant=True)
            for name, colour in zip(VARIANTS, _AGENT_COLOURS, strict=True)
        ),
        RANDOM,
    ]
}
POLICY_NAMES: tuple[str, ...] = tuple(POLICIES)  # the report's order: the agent's variants, then random
AGENT_VARIANTS: tuple[str, ...] = VARIANTS
FULL_AGENT = VARIANTS[0]  # the complete AIF agent; the other variants are its ablations


def entry(name: str) -> PolicyEntry:
    """The registered entry, or a plain one for a policy a script brings (``policy_factory``)."""
    return POLICIES.get(name) or PolicyEntry(name, name, "tab:purple", agent_variant=False)


class PolicySettingsError(ValueError):
    """The experiment's sections for the decision maker are wrong; one line per problem."""


MASTER_SCHEDULE_KEYS = ("prelearning", "active")


def check_settings(name: str, settings: dict, action_levels: tuple[int, ...]) -> None:
    """Validate ``settings`` (``PolicySpec.settings``) for policy ``name`` before a run starts.

    The agent's variants validate their sections; every registered policy says which keys of
    ``[schedule]`` it reads besides the master's, so that a misspelt one is an error too. A
    policy a script brings (not registered) validates itself.
    """
    if name not in POLICIES:
        return
    schedule_keys: tuple[str, ...] = ()
    lines = []
    if POLICIES[name].agent_variant:
        from agent.settings import ScheduleSettings, SettingsError, parse_settings

        schedule_keys = tuple(ScheduleSettings.model_fields)
        try:
            parse_settings(settings, action_levels)
        except SettingsError as error:
            lines += str(error).splitlines()
    allowed = MASTER_SCHEDULE_KEYS + schedule_keys
    for key in sorted(set(settings.get("schedule", {})) - set(allowed)):
        lines.append(f"schedule.{key}: unknown key; expected one of: {', '.join(allowed)}")
    if lines:
        raise PolicySettingsError("\n".join(lines))


def make_policy(name: str, spec: PolicySpec, seeds: list[int]) -> Policy:
    """Build policy ``name`` for a batch of ``seeds`` (one row per seed in every array)."""
    if name == RANDOM.name:
        from cosim.policy.random_policy import RandomPolicy

        return RandomPolicy(spec, list(seeds))
    if name in AGENT_VARIANTS:
        from agent import ActiveInferencePolicy  # JAX and pymdp load only when an agent runs

        return ActiveInferencePolicy(
            action_levels=tuple(factor.n_levels for factor in spec.action_factors),
            n_sensors=len(spec.sensor_names),
            samples_per_window=spec.samples_per_window,
            settings=spec.settings,
            variant=name,
            seeds=list(seeds),
        )
    raise ValueError(f"unknown policy {name!r}; expected one of {', '.join(POLICY_NAMES)}")
