"""The named arrays ``act`` returns for the step log, one column each (keys in docs/agent.md).

Everything is in ORIGINAL level indices: beliefs and action posteriors get 0, per-policy
EFE terms NaN, at levels removed by model reduction, so the columns keep their shape.
"""

from __future__ import annotations

import numpy as np

from agent.generative_model import GenerativeModel
from agent.levels import RetainedLevels
from agent.metrics import observation_model_entropy
from agent.variants import Variant


def step_report(
    model: GenerativeModel,
    levels: RetainedLevels,
    variant: Variant,
    result,
    policies: np.ndarray,
    cluster: np.ndarray,
    signal_level: np.ndarray,
    energy: np.ndarray,
    actions: np.ndarray,
) -> dict[str, np.ndarray]:
    """``result`` is the agent step's output; ``policies`` ``(P, F)`` its policies in reduced levels."""
    batch = cluster.shape[0]
    n_controlled = len(levels.action_levels)
    report = {
        "obs_context_cluster": cluster.astype(np.int64),
        "obs_signal_norm": signal_level.astype(np.int64),
        "signal_energy": energy,
    }
    for modality in model.modalities[2:]:
        report[f"obs_{modality.name}"] = actions[:, model.factor_index(modality.name)].copy()
    for f, factor in enumerate(model.factors):
        belief = np.asarray(result.qs[f])
        if factor.controlled:
            belief = np.nan_to_num(levels.expand(belief, [f], offset=1), nan=0.0)
        report[f"belief_{factor.name}"] = belief

    n_original = int(np.prod(levels.action_levels))
    rows = np.arange(batch)[:, None]
    index = levels.policy_index(policies)
    grid: np.ndarray = np.zeros((batch, n_original))
    grid[rows, index] = np.asarray(result.q_pi)
    grid = grid.reshape((batch,) + levels.action_levels)
    for f in range(n_controlled):
        others = tuple(axis for axis in range(1, n_controlled + 1) if axis != f + 1)
        report[f"action_posterior_{model.factors[f].name}"] = grid.sum(axis=others)

    terms = {
        "efe_utility": np.asarray(result.utility),
        "efe_state_info_gain": np.asarray(result.state_info_gain),
        "efe_parameter_info_gain": np.asarray(result.parameter_info_gain),
    }
    terms["efe"] = -(
        terms["efe_utility"] * variant.use_utility
        + terms["efe_state_info_gain"] * variant.use_states_info_gain
        + terms["efe_parameter_info_gain"] * variant.use_param_info_gain
    )
    action = np.asarray(result.action)[:, :n_controlled]
    chosen = np.argmax((policies[None] == action[:, None, :]).all(-1), axis=1)
    for name, values in terms.items():
        full = np.full((batch, n_original), np.nan)
        full[rows, index] = values
        report[name] = full
        report[f"chosen_{name}"] = values[np.arange(batch), chosen]

    for m, modality in enumerate(model.modalities):
        if modality.learned:
            report[f"a_entropy_{modality.name}"] = observation_model_entropy(np.asarray(result.agent.A[m]))
    return report
