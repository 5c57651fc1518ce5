"""Bayesian model reduction (Supplementary C): Delta F, the choice of states, the pruning."""

import math

import numpy as np
import pytest
from pymdp.legacy.maths import dirichlet_log_evidence

from agent.model_reduction import best_reduction, candidate_retained_states, delta_free_energy, prune_factor


def _log_beta_written_out(d):
    return sum(math.lgamma(x) for x in d) - math.lgamma(sum(d))


def test_there_are_210_candidates_removing_4_of_10():
    retained = candidate_retained_states(10, 4)
    assert retained.shape == (math.comb(10, 4), 6) == (210, 6)
    assert len({tuple(r) for r in retained}) == 210


def test_delta_f_equals_spm_log_evidence_and_the_beta_functions_written_out():
    rng = np.random.default_rng(0)
    prior = np.ones(10)
    posterior = prior + rng.uniform(0, 50, 10)
    reduced = np.where(np.arange(10) < 6, 1.0, 1e-3)
    ours = delta_free_energy(posterior, prior, reduced)
    spm, _ = dirichlet_log_evidence(posterior, prior, reduced)
    assert ours == pytest.approx(spm, rel=1e-12)
    by_hand = (
        _log_beta_written_out(posterior)
        + _log_beta_written_out(reduced)
        - _log_beta_written_out(prior)
        - _log_beta_written_out(posterior + reduced - prior)
    )
    assert ours == pytest.approx(by_hand, rel=1e-10)


def test_delta_f_is_the_dirichlet_multinomial_evidence_ratio():
    # with integer counts n, d_hat = d + n and -dF = ln p(n | reduced) - ln p(n | full)
    counts = np.array([5, 0, 3, 0, 12, 1])
    prior = np.ones(6)
    reduced = np.array([1.0, 1e-3, 1.0, 1e-3, 1.0, 1.0])

    def log_evidence(alpha):
        return _log_beta_written_out(alpha + counts) - _log_beta_written_out(alpha)

    expected = -(log_evidence(reduced) - log_evidence(prior))
    assert delta_free_energy(prior + counts, prior, reduced) == pytest.approx(expected, rel=1e-10)


def test_the_never_visited_states_are_removed():
    rng = np.random.default_rng(3)
    occupancy = rng.uniform(5, 40, (3, 10))
    never = [(1, 4, 7, 9), (0, 1, 2, 3), (2, 5, 6, 8)]
    for b, gone in enumerate(never):
        occupancy[b, list(gone)] = 0.0
    kept, delta = best_reduction(1.0 + occupancy, remove=4)
    assert delta.shape == (3, 210)
    for b, gone in enumerate(never):
        assert kept[b].tolist() == sorted(set(range(10)) - set(gone))
    # and it is the least-occupied ones when all were visited a little
    occupancy = np.array([[30, 0.5, 20, 0.2, 25, 0.1, 18, 0.3, 22, 40.0]])
    kept, _ = best_reduction(1.0 + occupancy, remove=4)
    assert kept[0].tolist() == [0, 2, 4, 6, 8, 9]


def test_pruning_keeps_the_retained_columns_and_renormalises():
    rng = np.random.default_rng(4)
    n, k, slots = 5, 3, 2
    A = [rng.uniform(size=(2, 4, n, slots)), rng.uniform(size=(2, 3, slots))]
    A = [a / a.sum(1, keepdims=True) for a in A]
    pA = [a * 7 for a in A]
    B_pos = np.zeros((n, n, n))
    for u in range(n):
        B_pos[u, :, u] = 1.0
    B = [np.broadcast_to(B_pos, (2, n, n, n)).copy(), np.ones((2, slots, slots, 1)) / slots]
    D = [rng.uniform(size=(2, n)), np.ones((2, slots)) / slots]
    beliefs = [rng.uniform(size=(2, n)), np.ones((2, slots)) / slots]
    pD = [rng.uniform(1, 5, (2, n)), np.ones((2, slots))]
    retained = np.array([[0, 2, 4], [1, 2, 3]])
    A2, pA2, B2, D2, beliefs2, pD2 = prune_factor(0, retained, A, pA, [[0, 1], [1]], B, D, beliefs, pD)
    for b in range(2):
        np.testing.assert_allclose(A2[0][b], A[0][b][:, retained[b]])
        np.testing.assert_allclose(pA2[0][b], pA[0][b][:, retained[b]])
        np.testing.assert_allclose(D2[0][b], D[0][b][retained[b]] / D[0][b][retained[b]].sum())
        np.testing.assert_allclose(beliefs2[0][b].sum(), 1.0)
        np.testing.assert_allclose(pD2[0][b], pD[0][b][retained[b]])
    np.testing.assert_allclose(A2[1], A[1])  # a modality that does not see the factor is untouched
    # the reduced controlled factor is again "go to the level you choose", on k levels
    expected = np.zeros((k, k, k))
    for u in range(k):
        expected[u, :, u] = 1.0
    np.testing.assert_allclose(B2[0], np.broadcast_to(expected, (2, k, k, k)))
    np.testing.assert_allclose(B2[1], B[1])
