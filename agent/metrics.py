"""Evaluation metrics of Supplementary B, as pure functions of arrays.

Arrays lead with the seed axis: ``(B, T)`` per seed and interaction. Temporal versions
average over seeds at each step and come with the standard error of the mean, both then
smoothed by a 6-step moving average.
"""

from __future__ import annotations

import numpy as np

EFFICIENCY_MIN = 0.07  # 1 / (6 * 2.4): top signal level, both multipliers at 1.2
EFFICIENCY_MAX = 0.625  # 1 / (1 * 1.6): bottom signal level, both multipliers at 0.8


def performance_score(signal_levels: np.ndarray) -> np.ndarray:
    """J_E: the time average of the signal-norm levels (1..6), ``(B, T) -> (B,)``."""
    return np.asarray(signal_levels, dtype=float).mean(axis=-1)


def efficiency(
    signal_levels: np.ndarray,
    actuation_effort: np.ndarray,
    eta_min: float = EFFICIENCY_MIN,
    eta_max: float = EFFICIENCY_MAX,
) -> np.ndarray:
    """eta_t = ((o_E o_k)^-1 - eta_min) / (eta_max - eta_min).

    ``signal_levels`` are the levels 1..6; ``actuation_effort`` is o_k = k_c + k_b, the sum
    of the stiffness multipliers in force (dimensionless, 1.6..2.4 for the frame).
    """
    inverse = 1.0 / (np.asarray(signal_levels, dtype=float) * np.asarray(actuation_effort, dtype=float))
    return (inverse - eta_min) / (eta_max - eta_min)


def context_alignment(map_states: np.ndarray, true_contexts: np.ndarray, n_slots: int, n_contexts: int) -> np.ndarray:
    """Class of each context slot for one seed: ``(T,), (T,) -> (n_slots,)``, -1 for a slot matched to none.

    The Hungarian algorithm on the confusion matrix (slots x contexts) of the MAP slot
    against the ground truth gives a one-to-one maximum-overlap matching; with more slots
    than contexts every slot left over joins the context it co-occurred with most, so that
    "posterior probabilities of different hidden states assigned to the same class are
    summed". A slot that was never the MAP one stays unassigned (-1).
    """
    from scipy.optimize import linear_sum_assignment  # here: reading an experiment file imports this module

    confusion = np.zeros((n_slots, n_contexts))
    np.add.at(confusion, (np.asarray(map_states), np.asarray(true_contexts)), 1.0)
    rows, cols = linear_sum_assignment(confusion, maximize=True)
    classes = np.full(n_slots, -1)
    classes[rows] = cols
    for slot in range(n_slots):
        if classes[slot] < 0 and confusion[slot].sum() > 0:
            classes[slot] = int(np.argmax(confusion[slot]))
    return classes


def aligned_context_posterior(context_beliefs: np.ndarray, true_contexts: np.ndarray, n_contexts: int) -> np.ndarray:
    """Q_ctx ``(B, T, n_contexts)`` from slot beliefs ``(B, T, n_slots)`` and the true contexts ``(B, T)``.

    The alignment is computed per seed over the whole span; the mass of slots assigned to
    the same context is summed and the result renormalised.
    """
    beliefs = np.asarray(context_beliefs, dtype=float)
    truth = np.asarray(true_contexts)
    aligned = np.zeros(beliefs.shape[:2] + (n_contexts,))
    for b in range(beliefs.shape[0]):
        classes = context_alignment(beliefs[b].argmax(-1), truth[b], beliefs.shape[2], n_contexts)
        for slot, cls in enumerate(classes):
            if cls >= 0:
                aligned[b, :, cls] += beliefs[b, :, slot]
    total = aligned.sum(-1, keepdims=True)
    return np.divide(aligned, total, out=np.full_like(aligned, 1.0 / n_contexts), where=total > 0)


def contextual_cross_entropy(
    context_beliefs: np.ndarray, true_contexts: np.ndarray, n_contexts: int, floor: float = 1e-12
) -> np.ndarray:
    """-ln Q_ctx_t(true context) per seed and step, ``(B, T)`` (nats). Its time mean is J_H.

    ``floor`` bounds the log of a zero probability (then the value is -ln floor).
    """
    aligned = aligned_context_posterior(context_beliefs, true_contexts, n_contexts)
    truth = np.asarray(true_contexts)[..., None]
    return -np.log(np.maximum(np.take_along_axis(aligned, truth, axis=-1)[..., 0], floor))


def observation_model_entropy(A: np.ndarray) -> np.ndarray:
    """Normalised entropy of an observation model ``(B, n_outcomes, *states) -> (B,)``, in [0, 1].

    Entropy of each column p(o | s) divided by ln n_outcomes, averaged over the columns.
    """
    A = np.asarray(A, dtype=float)
    terms = np.where(A > 0, -A * np.log(np.where(A > 0, A, 1.0)), 0.0)
    column_entropy = terms.sum(axis=1) / np.log(A.shape[1])
    return column_entropy.reshape(A.shape[0], -1).mean(axis=1)


def mean_and_sem(values: np.ndarray, ddof: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Mean over seeds and its standard error std_n / sqrt(N), ``(N, T) -> (T,), (T,)``."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    sem = values.std(axis=0, ddof=ddof) / np.sqrt(n) if n > ddof else np.zeros(values.shape[1:])
    return values.mean(axis=0), sem


def moving_average(values: np.ndarray, window: int = 6) -> np.ndarray:
    """Trailing moving average over the last axis; the first ``window - 1`` steps average what exists."""
    values = np.asarray(values, dtype=float)
    cumulative = np.cumsum(values, axis=-1)
    shifted = np.zeros_like(cumulative)
    shifted[..., window:] = cumulative[..., :-window]
    counts = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return (cumulative - shifted) / counts


def temporal(values: np.ndarray, window: int = 6, ddof: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Seed mean and SEM of a per-step metric ``(N, T)``, both smoothed: the curves of Figures 3 and 5."""
    mean, sem = mean_and_sem(values, ddof=ddof)
    return moving_average(mean, window), moving_average(sem, window)
