"""A seed's fitted controller as named arrays: what a native controller needs to act as the agent does.

After ``prelearn`` the agent of one seed is fully described by arrays: the standardiser's
mean and std per channel, the reservoir's W_i and W_r (float32, as the agent uses them),
the k-means centroids, the signal-norm percentiles of every cluster and of all windows
(those stand in for a cluster that got no window), the generative model (A and its
Dirichlet counts pA, B, C, D, the initial-state counts pD), the current beliefs, the
policies, and the settings. ``controller_state(policy)`` returns them per seed, one flat
``{name: ndarray}`` per seed, ready for ``numpy.savez``; docs/controller_fmu.md lists the
names. Nothing here changes the policy.

A and pA are the float64 arrays the agent was built from while no window has been acted
on (the agent's device copies are float32 roundings of them); after ``act`` they are the
agent's current, learned float32 ones.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the policy imports this module
    from agent.policy import ActiveInferencePolicy

FORMAT_VERSION = 1


def controller_state(policy: ActiveInferencePolicy) -> dict[int, dict[str, np.ndarray]]:
    """``{seed: {name: array}}`` of every seed of the batch; ``prelearn`` must have run."""
    import jax

    if not policy._prelearned:
        raise RuntimeError("controller_state: call prelearn(windows, actions) first; the encoder is not fitted yet")
    carry = jax.device_get(policy._carry)
    learned = policy.steps_done > 0 or policy.reduced
    A = [np.asarray(a) for a in (carry.A if learned else policy._arrays["A"])]
    pA = [np.asarray(p) for p in (carry.pA if learned else policy._arrays["pA"])]
    return {seed: _one_seed(policy, b, A, pA, carry) for b, seed in enumerate(policy.seeds)}


def _one_seed(policy: ActiveInferencePolicy, b: int, A: list, pA: list, carry) -> dict[str, np.ndarray]:
    model, settings, variant = policy.model, policy.settings, policy.variant
    agent = settings.agent
    state: dict[str, np.ndarray] = {
        "format_version": np.array(FORMAT_VERSION),
        "seed": np.array(policy.seeds[b]),
        "variant": np.array(variant.name),
        "use_utility": np.array(variant.use_utility),
        "use_state_info_gain": np.array(variant.use_states_info_gain),
        "use_parameter_info_gain": np.array(variant.use_param_info_gain),
        "learn": np.array(variant.learn),
        "random_actions": np.array(variant.random_actions),
        "settings": np.array(json.dumps(settings.model_dump(mode="json"), sort_keys=True)),
        "model_reduction": np.array(settings.schedule.model_reduction is not None),
        "reduced": np.array(policy.reduced),
        "steps_done": np.array(policy.steps_done),
        "first_window": np.array(bool(carry.first)),
        "action_levels": np.array(policy.action_levels),
        "initial_levels": np.array(agent.initial_levels),
        "samples_per_window": np.array(policy.samples_per_window),
        "n_sensors": np.array(policy.n_sensors),
        # the encoder
        "standardizer_mean": policy.standardizer.mean_[b],
        "standardizer_scale": policy.standardizer.scale_[b],
        "reservoir_input_weights": policy.reservoir.input_weights_[b],
        "reservoir_recurrent_weights": policy.reservoir.recurrent_weights_[b],
        "cluster_centroids": policy.clusters.centroids_[b],
        "signal_levels": np.array(policy.signal_norm.n_levels),
        "signal_lower": policy.signal_norm.lower_[b],
        "signal_upper": policy.signal_norm.upper_[b],
        "signal_overall_lower": np.array(policy.signal_norm.overall_lower_[b]),
        "signal_overall_upper": np.array(policy.signal_norm.overall_upper_[b]),
        # the agent's numbers
        "gamma": np.array(agent.gamma),
        "action_precision": np.array(agent.action_precision),
        "learning_rate": np.array(agent.learning_rate),
        "inference_iterations": np.array(agent.inference_iterations),
        "inference_tolerance": np.array(agent.inference_tolerance),
        "parameter_info_gain": np.array(agent.parameter_info_gain),
        "action_selection": np.array(agent.action_selection),
        # the generative model, factors in pymdp's order (controlled factors, then context)
        "factor_names": np.array([f.name for f in model.factors]),
        "factor_states": np.array([np.shape(q)[-1] for q in carry.qs]),
        "modality_names": np.array([m.name for m in model.modalities]),
        "modality_learned": np.array([m.learned for m in model.modalities]),
        "policies": np.asarray(policy._policies()),
    }
    for m, modality in enumerate(model.modalities):
        state[f"dependencies_{modality.name}"] = np.array(modality.factors)
        state[f"A_{modality.name}"] = A[m][b]
        state[f"pA_{modality.name}"] = pA[m][b]
        state[f"C_{modality.name}"] = np.asarray(policy._arrays["C"][m][b])
    for f, factor in enumerate(model.factors):
        state[f"B_{factor.name}"] = np.asarray(policy._arrays["B"][f][b])
        state[f"D_{factor.name}"] = np.asarray(policy._arrays["D"][f][b])
        state[f"pD_{factor.name}"] = np.asarray(carry.pD[f][b])
        state[f"belief_{factor.name}"] = np.asarray(carry.qs[f][b])
    return state
