"""Policies by name: ``random`` here, the agent's variants from ``agent`` (imported lazily)."""

from __future__ import annotations

from cosim.policy.protocol import Policy, PolicySpec

AGENT_VARIANTS = ("aif", "utility_learning", "random_learning", "utility_only")
POLICY_NAMES = ("random",) + AGENT_VARIANTS


def make_policy(name: str, spec: PolicySpec, seeds: list[int]) -> Policy:
    """Build policy ``name`` for a batch of ``seeds`` (one row per seed in every array)."""
    if name == "random":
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
