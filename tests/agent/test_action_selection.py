"""Action selection: what the draws follow, factor by factor, and how the policy uses the setting.

The distributions are written out here with numpy (softmax of alpha x log of the marginal
of q(pi)); the draws are counted over many keys. 40 000 draws put a frequency within
0.0025 (one standard error at most) of its probability, so 0.015 is six standard errors.
"""

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import pytest
from agent_synthetic_environment import SyntheticContexts
from pymdp import control

from agent import ActiveInferencePolicy
from agent.action_selection import select_action
from agent.settings import parse_settings

NUM_STATES, NUM_CONTROLS = [5, 5, 3], [5, 5, 1]  # the frame: k_c, k_b, context
POLICIES = control.construct_policies(NUM_STATES, NUM_CONTROLS, policy_len=1)
DRAWS = 40_000
TOLERANCE = 0.015


def _diagonal_posterior() -> np.ndarray:
    """q(pi) on 25 policies with k_c = k_b most of the time: the joint is far from its marginals' product."""
    grid = np.full((5, 5), 0.01) + np.diag([0.30, 0.10, 0.05, 0.20, 0.10])
    return (grid / grid.sum()).ravel().astype(np.float32)  # policy index = 5 k_c + k_b, as construct_policies


def _draws(q_pi: np.ndarray, selection: str, alpha: float) -> np.ndarray:
    keys = jr.split(jr.PRNGKey(0), DRAWS)

    def one(key):
        return select_action(jnp.asarray(q_pi), POLICIES, NUM_CONTROLS, jnp.float32(alpha), key, selection)

    return np.asarray(jax.vmap(one)(keys))


def _frequencies(values: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(values, minlength=n) / len(values)


@pytest.mark.slow
def test_sample_draws_each_factor_from_softmax_of_alpha_log_its_marginal_independently():
    q_pi = _diagonal_posterior()
    alpha = 2.0  # spread enough to count every level
    draws = _draws(q_pi, "sample", alpha)
    grid = q_pi.astype(float).reshape(5, 5)
    expected = []
    for marginal in (grid.sum(axis=1), grid.sum(axis=0)):  # k_c, k_b
        weights = marginal**alpha
        expected.append(weights / weights.sum())
    np.testing.assert_allclose(_frequencies(draws[:, 0], 5), expected[0], atol=TOLERANCE)
    np.testing.assert_allclose(_frequencies(draws[:, 1], 5), expected[1], atol=TOLERANCE)
    assert (draws[:, 2] == 0).all()  # the context factor has a single control
    # independent draws: the joint is the product of the two, not q(pi)'s diagonal
    joint = _frequencies(5 * draws[:, 0] + draws[:, 1], 25).reshape(5, 5)
    np.testing.assert_allclose(joint, np.outer(*expected), atol=TOLERANCE)


def test_sample_policy_with_precision_one_draws_the_joint_action_from_q_pi():
    q_pi = _diagonal_posterior()
    draws = _draws(q_pi, "sample_policy", 1.0)
    np.testing.assert_allclose(_frequencies(5 * draws[:, 0] + draws[:, 1], 25), q_pi, atol=TOLERANCE)


@pytest.mark.slow
def test_a_high_precision_sample_is_the_argmax():
    q_pi = _diagonal_posterior()
    argmax = np.asarray(select_action(jnp.asarray(q_pi), POLICIES, NUM_CONTROLS, 16.0, jr.PRNGKey(0), "argmax"))
    grid = q_pi.reshape(5, 5)
    assert argmax.tolist() == [grid.sum(axis=1).argmax(), grid.sum(axis=0).argmax(), 0]
    np.testing.assert_array_equal(_draws(q_pi, "sample", 1e4), np.broadcast_to(argmax, (DRAWS, 3)))


BEAM = {
    "encoder": {"reservoir_size": 50},
    "agent": {
        "controlled_factors": ["mass_position"],
        "preferences": {"signal_norm": {"scale": 1.0, "exponent": 1.0}},
    },
}


def _run(agent_settings: dict, seeds=(0, 1), steps=6):
    world = SyntheticContexts(list(seeds))
    windows, actions, _ = world.prelearning(60)
    settings = {**BEAM, "agent": {**BEAM["agent"], **agent_settings}}
    policy = ActiveInferencePolicy((10,), 3, 10, settings, "aif", list(seeds))
    policy.prelearn(windows, actions)
    action = policy.initial_actions()
    reports, chosen = [], []
    for _ in range(steps):
        action, report = policy.act(world.step(action[:, 0] % 4), action)
        reports.append(report)
        chosen.append(action)
    return reports, chosen


def test_the_defaults_are_pymdp_legacys_selection_and_novelty():
    agent = parse_settings({}, (10,)).agent
    assert (agent.action_selection, agent.action_precision, agent.parameter_info_gain) == ("sample", 16.0, "spm")


@pytest.mark.slow
@pytest.mark.parametrize("selection", [{"action_selection": "argmax"}, {"action_precision": 1e4}])
def test_argmax_and_a_very_precise_sample_take_the_mode_of_the_reported_action_posterior(selection):
    # were the precision left at 1, all 32 draws would be the mode with probability about 1e-15 here
    reports, chosen = _run(selection, seeds=(0, 1, 2, 3), steps=8)
    for report, action in zip(reports, chosen):
        np.testing.assert_array_equal(action[:, 0], report["action_posterior_mass_position"].argmax(axis=1))


@pytest.mark.slow
def test_the_action_precision_is_traced_not_compiled_in():
    from agent.aif_step import step

    _run({"action_precision": 16.0}, steps=2)
    before = step._cache_size()
    _run({"action_precision": 4.0}, steps=2)
    assert step._cache_size() == before
