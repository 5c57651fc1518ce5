"""The jitted window pipeline does what the encoder's pieces and the AIF step do one after another.

Two references from outside the pipeline: the agent of commit 0fdb84f (before the pipeline,
recorded by tests/agent_reference/record.py), and the fitted transformers (standardiser,
reservoir, clusters, signal-norm levels) composed with the jitted AIF step, each of them
tested on its own against independent computations.
"""

import jax.numpy as jnp
import numpy as np
import pytest
from agent_synthetic_environment import SyntheticContexts
from repo_paths import TESTS

from agent import ActiveInferencePolicy
from agent.aif_step import split_keys, step
from agent.signal_norm import signal_energy
from agent.window_pipeline import DenseReservoir, Encoder

REFERENCE = TESTS / "agent_reference"
ALPHA = 16.0  # the action precision of the recorded runs (the agent's default, Methods)


def _agent_record():
    import sys

    sys.path.insert(0, str(REFERENCE))
    import record

    return record


@pytest.mark.slow
@pytest.mark.parametrize("run", ["beam", "beam_reduction", "frame"])
def test_the_agent_acts_and_reports_as_it_did_before_the_pipeline(run):
    record = _agent_record()
    before = np.load(REFERENCE / "main_0fdb84f.npz")
    now = record.record(*record.RUNS[run])
    keys = sorted(k.split("/", 1)[1] for k in before.files if k.startswith(f"{run}/"))
    assert sorted(now) == keys
    np.testing.assert_array_equal(now["actions"], before[f"{run}/actions"])
    for key in keys:
        old = before[f"{run}/{key}"]
        assert now[key].dtype == old.dtype, key
        if key.startswith("obs_") or key == "actions":
            np.testing.assert_array_equal(now[key], old, err_msg=key)
        elif key.startswith("action_posterior_"):
            # softmax(alpha ln p(u)): an error d in ln p(u) moves ln q(u) by up to 2 alpha d, so the
            # marginals' 1e-6 (below) allows 2 alpha 1e-6 here; XLA's float32 sums differ by CPU
            np.testing.assert_allclose(now[key], old, rtol=2 * ALPHA * 1e-6, atol=1e-6, err_msg=key)
        else:
            # float32 on the device where NumPy computed in float64 (A's entropy, the frame's marginals);
            # an entry that is a difference of larger terms (G's) keeps their rounding: 8 ulps of the largest
            cancellation = 8 * np.finfo(np.float32).eps * float(np.nanmax(np.abs(old), initial=0.0))
            np.testing.assert_allclose(now[key], old, rtol=1e-6, atol=max(1e-6, cancellation), err_msg=key)


SETTINGS = {
    "encoder": {"reservoir_size": 60},
    "agent": {"controlled_factors": ["mass_position"], "preferences": {"signal_norm": {"scale": 1.0}}},
}


def _policy(seeds):
    world = SyntheticContexts(seeds)
    windows, actions, _ = world.prelearning(50)
    policy = ActiveInferencePolicy((4,), 3, 10, SETTINGS, "aif", seeds)
    policy.prelearn(windows, actions)
    return policy, world


def test_one_window_is_the_encoder_pieces_then_the_aif_step():
    policy, world = _policy([2, 3])
    reference, _ = _policy([2, 3])  # the same fit, stepped by hand
    agent, qs, pD, keys = reference._agent, reference._carry.qs, reference._carry.pD, reference._carry.keys
    action = policy.initial_actions()
    for t in range(12):
        window = world.step(action[:, 0])
        features = policy.reservoir.transform(policy.standardizer.transform(window[:, None]))
        cluster = policy.clusters.predict(features)[:, 0]
        level = policy.signal_norm.transform(signal_energy(window[:, None]), cluster[:, None])[:, 0]
        keys, use = split_keys(keys)
        result = step(
            agent,
            qs,
            jnp.asarray(np.concatenate([action, np.zeros_like(action)], axis=1)),
            jnp.asarray(t == 0),
            [jnp.asarray(cluster), jnp.asarray(level - 1)],
            pD,
            use,
            jnp.asarray(0.6, jnp.float32),
            jnp.asarray(1.0, jnp.float32),
            **policy._static_step_arguments(),
        )
        agent, qs, pD = result.agent, result.qs, result.pD
        next_action, report = policy.act(window, action)
        np.testing.assert_array_equal(report["obs_context_cluster"], cluster)
        np.testing.assert_array_equal(report["obs_signal_norm"], level)
        np.testing.assert_array_equal(next_action, np.asarray(result.action)[:, :1])
        np.testing.assert_allclose(report["belief_context"], np.asarray(result.qs[1]), atol=1e-6)
        np.testing.assert_allclose(report["efe_parameter_info_gain"], np.asarray(result.parameter_info_gain), atol=1e-5)
        action = next_action


def test_the_dense_recurrence_fallback_acts_as_the_native_kernel():
    native, world = _policy([4, 5])
    dense, world_dense = _policy([4, 5])
    reservoir = dense.reservoir
    dense._encoder = Encoder(
        DenseReservoir(jnp.asarray(reservoir.input_weights_), jnp.asarray(reservoir.recurrent_weights_)),
        dense._encoder.centroids,
    )
    action = action_dense = native.initial_actions()
    for _ in range(10):
        action, report = native.act(world.step(action[:, 0]), action)
        action_dense, report_dense = dense.act(world_dense.step(action_dense[:, 0]), action_dense)
        np.testing.assert_array_equal(action, action_dense)
        np.testing.assert_allclose(report["belief_context"], report_dense["belief_context"], atol=1e-5)
