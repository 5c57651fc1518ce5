"""The named arrays ``act`` returns for the step log, one column each (keys in docs/agent.md).

Everything is in ORIGINAL level indices: beliefs and action posteriors get 0, per-policy
EFE terms NaN, at levels removed by model reduction, so the columns keep their shape.

``device_report`` runs inside the jitted window pipeline (float32, on the device), and
``packed`` puts its columns side by side in one array; ``host_report`` unpacks them, adds
what the host knows (the window's energy, the identity observations) and gives every
column the dtype the step log has always had (float64 where the report was assembled in
float64 NumPy, the beliefs and chosen terms float32 as pymdp returns them).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from agent.generative_model import GenerativeModel
from agent.variants import Variant

EFE_TERMS = ("efe_utility", "efe_state_info_gain", "efe_parameter_info_gain", "efe")
# columns reported as float64 (they were built in float64 NumPy before the pipeline ran on the device)
FLOAT64 = ("action_posterior_", "efe", "a_entropy_")


class LevelMap(NamedTuple):
    """How the agent's (reduced) levels map to the original ones; it changes at model reduction only.

    ``kept[f]`` ``(B, k_f)`` int32: the original level of each reduced one, per controlled factor;
    ``policy_index`` ``(B, P)`` int32: each policy's flat index in the original action grid.
    """

    kept: tuple
    policy_index: jnp.ndarray


def observation_model_entropy(A: jnp.ndarray) -> jnp.ndarray:
    """``agent.metrics.observation_model_entropy`` in JAX: ``(B, n_outcomes, *states) -> (B,)``."""
    terms = jnp.where(A > 0, -A * jnp.log(jnp.where(A > 0, A, 1.0)), 0.0)
    column_entropy = terms.sum(axis=1) / np.log(A.shape[1])
    return column_entropy.reshape(A.shape[0], -1).mean(axis=1)


def device_report(
    model: GenerativeModel, variant: Variant, action_levels: tuple[int, ...], result, level_map: LevelMap
) -> dict[str, jnp.ndarray]:
    """Beliefs, action posteriors, EFE terms (per policy and chosen), A entropies; ``result`` is a ``StepResult``."""
    batch = result.q_pi.shape[0]
    rows = jnp.arange(batch)[:, None]
    report = {}
    for f, factor in enumerate(model.factors):
        belief = result.qs[f]
        if factor.controlled:
            belief = jnp.zeros((batch, action_levels[f]), belief.dtype).at[rows, level_map.kept[f]].set(belief)
        report[f"belief_{factor.name}"] = belief

    n_original = int(np.prod(action_levels))
    grid = jnp.zeros((batch, n_original), result.q_pi.dtype).at[rows, level_map.policy_index].set(result.q_pi)
    grid = grid.reshape((batch,) + action_levels)
    for f in range(len(action_levels)):
        others = tuple(axis for axis in range(1, len(action_levels) + 1) if axis != f + 1)
        report[f"action_posterior_{model.factors[f].name}"] = grid.sum(axis=others)

    terms = {
        "efe_utility": result.utility,
        "efe_state_info_gain": result.state_info_gain,
        "efe_parameter_info_gain": result.parameter_info_gain,
    }
    terms["efe"] = -(
        terms["efe_utility"] * variant.use_utility
        + terms["efe_state_info_gain"] * variant.use_states_info_gain
        + terms["efe_parameter_info_gain"] * variant.use_param_info_gain
    )
    n_controlled = len(action_levels)
    # the policy the chosen action starts: policies are depth 1, so the one whose first action it is
    policies = result.agent.policies.policy_arr[:, 0, :n_controlled]  # (P, F), reduced levels
    chosen = jnp.argmax((policies[None] == result.action[:, None, :n_controlled]).all(-1), axis=1)
    for name, values in terms.items():
        report[name] = jnp.full((batch, n_original), jnp.nan, values.dtype).at[rows, level_map.policy_index].set(values)
        report[f"chosen_{name}"] = values[jnp.arange(batch), chosen]

    for m, modality in enumerate(model.modalities):
        if modality.learned:
            report[f"a_entropy_{modality.name}"] = observation_model_entropy(result.agent.A[m])
    return report


def columns(model: GenerativeModel, action_levels: tuple[int, ...]) -> list[tuple[str, tuple[int, ...]]]:
    """The float columns ``device_report`` returns, in the step log's order, with their shapes per seed."""
    n_policies = math.prod(action_levels)
    layout: list[tuple[str, tuple[int, ...]]] = []
    for i, factor in enumerate(model.factors):
        layout.append((f"belief_{factor.name}", (action_levels[i] if factor.controlled else factor.n_states,)))
    controlled = [f.name for f in model.factors if f.controlled]
    layout += [(f"action_posterior_{name}", (n,)) for name, n in zip(controlled, action_levels)]
    for term in EFE_TERMS:
        layout += [(term, (n_policies,)), (f"chosen_{term}", ())]
    layout += [(f"a_entropy_{m.name}", ()) for m in model.modalities if m.learned]
    return layout


def packed(report: dict[str, jnp.ndarray], names: list[tuple[str, tuple[int, ...]]]) -> jnp.ndarray:
    """The float columns side by side, ``(B, sum of their sizes)``: one array to copy to the host, not twenty."""
    batch = report[names[0][0]].shape[0]
    return jnp.concatenate([report[name].reshape(batch, -1) for name, _ in names], axis=1)


def host_report(
    model: GenerativeModel,
    layout: list[tuple[str, tuple[int, ...]]],
    floats: np.ndarray,
    observations: np.ndarray,
    energy: np.ndarray,
    actions: np.ndarray,
) -> dict[str, np.ndarray]:
    """The step log's columns from the packed floats and the cluster and level ``(B, 2)``, in the log's dtypes.

    ``layout`` is ``columns(model, action_levels)``, computed once by the caller.
    """
    report = {
        "obs_context_cluster": observations[:, 0].astype(np.int64),
        "obs_signal_norm": observations[:, 1].astype(np.int64),
        "signal_energy": energy,
    }
    for modality in model.modalities[2:]:
        report[f"obs_{modality.name}"] = actions[:, model.factor_index(modality.name)].copy()
    start, batch = 0, floats.shape[0]
    for key, shape in layout:
        size = math.prod(shape)
        values = floats[:, start : start + size].reshape((batch,) + shape)
        report[key] = values.astype(np.float64) if key.startswith(FLOAT64) else values
        start += size
    return report
