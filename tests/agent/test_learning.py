"""Learning works: in a synthetic world of 3 hidden contexts, the AIF agent learns what they are
and which action suits each (issue #4, "Learning works").

Numbers from outside the agent: the uniform-belief cross-entropy ln 3, the flat-prior
A entropy (1), and the best-action rate of random actions (1/4).
"""

import numpy as np
import pytest
from agent_synthetic_environment import BEST_ACTION, SyntheticContexts

from agent import ActiveInferencePolicy, metrics

# DOLFINx solves, or many jitted agent steps: left out of make test-fast
pytestmark = pytest.mark.slow

SEEDS = list(range(8))
SETTINGS = {
    "encoder": {"reservoir_size": 100},
    "agent": {"preferences": {"signal_norm": {"scale": 1.0, "exponent": 1.0}}},
}
ACTIVE_STEPS = 300


def _run(variant, context_slots=3):
    world = SyntheticContexts(SEEDS)
    windows, actions, _ = world.prelearning(300)
    settings = {**SETTINGS, "agent": {**SETTINGS["agent"], "context_slots": context_slots}}
    policy = ActiveInferencePolicy((4,), 3, 10, settings, variant, SEEDS)
    policy.prelearn(windows, actions)
    action = policy.initial_actions()
    beliefs, truth, applied, entropy = [], [], [], []
    for _ in range(ACTIVE_STEPS):
        window = world.step(action[:, 0])
        truth.append(world.context.copy())
        applied.append(action[:, 0])
        action, report = policy.act(window, action)
        beliefs.append(report["belief_context"])
        entropy.append(report["a_entropy_signal_norm"])
    truth = np.stack(truth, 1)
    cross_entropy = metrics.contextual_cross_entropy(np.stack(beliefs, 1), truth, 3)
    best = np.stack(applied, 1) == BEST_ACTION[truth]
    return cross_entropy, best, np.stack(entropy, 1)


@pytest.fixture(scope="module")
def aif():
    return _run("aif")


@pytest.fixture(scope="module")
def random_learning():
    return _run("random_learning")


def test_contextual_cross_entropy_falls_well_below_uniform_beliefs(aif):
    cross_entropy, _, _ = aif
    late = cross_entropy[:, -100:].mean()
    assert late < 0.5 * np.log(3)
    assert late < cross_entropy[:, :50].mean()


def test_observation_model_entropy_falls(aif):
    _, _, entropy = aif
    assert entropy[:, 0].mean() > 0.95  # flat prior plus small noise: close to 1
    assert entropy[:, -1].mean() < 0.8


def test_aif_ends_choosing_the_best_action_more_often_than_random(aif, random_learning):
    _, best_aif, _ = aif
    _, best_random, _ = random_learning
    rate_random = best_random[:, -100:].mean()
    # 800 draws at p = 1/4: five standard errors is about 0.08
    assert abs(rate_random - 0.25) < 0.08
    assert best_aif[:, -100:].mean() > rate_random + 0.25


def test_reserve_context_slots_still_learn_the_three_contexts():
    # 5 slots for 3 contexts (the paper's over-parametrised beam): slots that explain the
    # same context are summed by the alignment, so accuracy stays comparable
    cross_entropy, best, entropy = _run("aif", context_slots=5)
    assert cross_entropy[:, -100:].mean() < 0.5 * np.log(3)
    assert entropy[:, -1].mean() < entropy[:, 0].mean() - 0.1
    assert best[:, -100:].mean() > 0.25 + 0.15
