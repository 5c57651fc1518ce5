"""Supplementary B's metrics on hand-made inputs whose values are known."""

import numpy as np
import pytest

from agent import metrics


def test_performance_score_is_the_mean_level_per_seed():
    levels = np.array([[1, 2, 3, 6], [6, 6, 6, 6]])
    np.testing.assert_allclose(metrics.performance_score(levels), [3.0, 6.0])


def test_efficiency_bounds_are_the_extreme_actions_and_levels():
    # best: lowest level with both multipliers at 0.8; worst: top level with both at 1.2
    assert metrics.efficiency(1, 1.6) == pytest.approx(1.0)
    assert metrics.efficiency(6, 2.4) == pytest.approx(0.0, abs=2e-3)  # 0.07 is 1/14.4 rounded
    assert metrics.efficiency(2, 2.0) == pytest.approx((1 / 4 - 0.07) / (0.625 - 0.07))


def _one_hot_beliefs(slots, n_slots, confidence):
    beliefs = np.full((len(slots), n_slots), (1 - confidence) / (n_slots - 1))
    beliefs[np.arange(len(slots)), slots] = confidence
    return beliefs


def test_cross_entropy_is_invariant_to_slot_permutation():
    truth = np.array([0, 0, 1, 1, 2, 2, 0, 1])
    permutation = np.array([2, 0, 1])  # context c lives in slot permutation[c]
    beliefs = _one_hot_beliefs(permutation[truth], 3, 0.8)
    ce = metrics.contextual_cross_entropy(beliefs[None], truth[None], n_contexts=3)
    np.testing.assert_allclose(ce, -np.log(0.8))


def test_uniform_beliefs_give_ln3():
    truth = np.array([0, 1, 2, 2, 1, 0])
    ce = metrics.contextual_cross_entropy(np.full((1, 6, 3), 1 / 3), truth[None], n_contexts=3)
    np.testing.assert_allclose(ce, np.log(3))


def test_reserve_slots_assigned_to_the_same_context_are_summed():
    # 5 slots, 3 contexts: context 0 is held by slot 0 early and by slot 3 later,
    # context 1 by slot 1, context 2 by slot 4; slot 2 is never the MAP slot.
    truth = np.array([0, 0, 0, 1, 1, 2, 2, 0, 0])
    map_slot = np.array([0, 0, 0, 1, 1, 4, 4, 3, 3])
    beliefs = np.full((9, 5), 0.05)
    beliefs[np.arange(9), map_slot] = 0.6
    beliefs[:, 3] = np.where(map_slot == 3, 0.6, 0.2)  # slot 3 always carries some of context 0
    beliefs /= beliefs.sum(1, keepdims=True)
    classes = metrics.context_alignment(map_slot, truth, 5, 3)
    assert classes[0] in (0,) and classes[3] == 0 and classes[1] == 1 and classes[4] == 2 and classes[2] == -1
    aligned = metrics.aligned_context_posterior(beliefs[None], truth[None], 3)[0]
    kept = beliefs[:, [0, 1, 3, 4]].sum(1)  # slot 2 matched to no context: its mass is dropped
    np.testing.assert_allclose(aligned[:, 0], (beliefs[:, 0] + beliefs[:, 3]) / kept)
    np.testing.assert_allclose(aligned[:, 1], beliefs[:, 1] / kept)
    np.testing.assert_allclose(aligned[:, 2], beliefs[:, 4] / kept)
    ce = metrics.contextual_cross_entropy(beliefs[None], truth[None], 3)[0]
    np.testing.assert_allclose(ce, -np.log(aligned[np.arange(9), truth]))


def test_observation_model_entropy_normalised_per_column():
    uniform = np.full((1, 4, 3, 2), 0.25)
    deterministic = np.zeros((1, 4, 3, 2))
    deterministic[0, 0] = 1.0
    assert metrics.observation_model_entropy(uniform)[0] == pytest.approx(1.0)
    assert metrics.observation_model_entropy(deterministic)[0] == pytest.approx(0.0)
    mixed = np.zeros((1, 4, 2))
    mixed[0, :, 0] = 0.25  # entropy ln 4 -> 1
    mixed[0, :2, 1] = 0.5  # entropy ln 2 -> 1/2
    assert metrics.observation_model_entropy(mixed)[0] == pytest.approx(0.75)


def test_mean_and_sem_over_seeds():
    values = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    mean, sem = metrics.mean_and_sem(values)
    np.testing.assert_allclose(mean, [3.0, 4.0])
    np.testing.assert_allclose(sem, [2 / np.sqrt(3)] * 2)


def test_moving_average_of_six_steps():
    x = np.array([0, 6, 0, 6, 0, 6, 0, 6], dtype=float)
    np.testing.assert_allclose(metrics.moving_average(x, 6), [0, 3, 2, 3, 2.4, 3, 3, 3])


def test_temporal_curves_are_smoothed_mean_and_sem():
    rng = np.random.default_rng(0)
    values = rng.normal(size=(20, 30))
    mean, sem = metrics.temporal(values, window=6)
    np.testing.assert_allclose(mean[10], values[:, 5:11].mean())
    np.testing.assert_allclose(sem[10], np.mean(values[:, 5:11].std(0, ddof=1) / np.sqrt(20)))
