"""Bayesian model reduction of a controlled factor (Supplementary C).

The initial-state counts ``d_hat = d + sum_t q(s_t)`` (learning rate 1) are scored
against every reduced prior ``d_R`` that sets ``removed`` of the factor's ``n`` states
to a small concentration ``epsilon``:

    dF_R = ln B(d_hat) + ln B(d_R) - ln B(d) - ln B(d_hat + d_R - d),
    ln B(d) = sum_s ln Gamma(d_s) - ln Gamma(sum_s d_s),

the change in variational free energy (negative log evidence) of the reduced model; the
candidate with the smallest dF_R wins. The winner's states are removed from A (their
columns), pA, B (rows, columns and action slices), D and the current beliefs, which
are renormalised; the caller shrinks the factor's action space to the kept levels.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy.special import gammaln


def log_beta(concentration: np.ndarray) -> np.ndarray:
    """ln of the multivariate beta function over the last axis."""
    concentration = np.asarray(concentration, dtype=float)
    return gammaln(concentration).sum(axis=-1) - gammaln(concentration.sum(axis=-1))


def delta_free_energy(posterior: np.ndarray, prior: np.ndarray, reduced_prior: np.ndarray) -> np.ndarray:
    """dF of reduced priors ``(..., n)`` given the full model's prior and posterior ``(..., n)`` (nats)."""
    reduced_posterior = posterior + reduced_prior - prior
    return log_beta(posterior) + log_beta(reduced_prior) - log_beta(prior) - log_beta(reduced_posterior)


def candidate_retained_states(n_states: int, remove: int) -> np.ndarray:
    """Every choice of ``n_states - remove`` kept states, ``(C(n, remove), n - remove)``, sorted rows."""
    if not 0 < remove < n_states:
        raise ValueError(
            f"model reduction: cannot remove {remove} of {n_states} states; expected 0 < remove < {n_states}"
        )
    return np.array([sorted(set(range(n_states)) - set(gone)) for gone in combinations(range(n_states), remove)])


def best_reduction(
    posterior: np.ndarray, remove: int, prior_concentration: float = 1.0, removed_concentration: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """For counts ``(B, n)``: the kept states ``(B, n - remove)`` of the best candidate and all dF ``(B, C)``."""
    posterior = np.asarray(posterior, dtype=float)
    n_states = posterior.shape[-1]
    retained = candidate_retained_states(n_states, remove)
    prior = np.full(n_states, prior_concentration)
    kept = np.zeros((len(retained), n_states), dtype=bool)
    np.put_along_axis(kept, retained, True, axis=1)
    reduced_prior = np.where(kept, prior_concentration, removed_concentration)  # (C, n)
    delta = delta_free_energy(posterior[:, None, :], prior, reduced_prior[None])  # (B, C)
    return retained[np.argmin(delta, axis=1)], delta


def take_states(array: np.ndarray, axis: int, retained: np.ndarray) -> np.ndarray:
    """Keep, per batch row, the states ``retained`` ``(B, k)`` along ``axis`` of ``array`` ``(B, ...)``."""
    shape = [1] * array.ndim
    shape[0], shape[axis] = retained.shape
    return np.take_along_axis(array, retained.reshape(shape), axis=axis)


def _normalised(array: np.ndarray, axis: int) -> np.ndarray:
    return array / array.sum(axis=axis, keepdims=True)


def prune_factor(
    factor: int,
    retained: np.ndarray,
    A: list,
    pA: list,
    A_dependencies: list[list[int]],
    B: list,
    D: list,
    beliefs: list,
    pD: list,
) -> tuple[list, list, list, list, list, list]:
    """Remove the states not in ``retained`` ``(B, k)`` of ``factor`` from every batched array.

    A and pA ``(B, o, *deps)``, B ``(B, n, n, n_u)``, D, beliefs and pD ``(B, n)``.
    """
    A, pA = list(A), list(pA)
    for m, deps in enumerate(A_dependencies):
        if factor in deps:
            axis = 2 + deps.index(factor)
            A[m] = _normalised(take_states(np.asarray(A[m]), axis, retained), 1)
            pA[m] = take_states(np.asarray(pA[m]), axis, retained)
    B = list(B)
    b = np.asarray(B[factor])
    for axis in (1, 2, 3):  # next state, previous state, action: a level is a state and an action
        b = take_states(b, axis, retained)
    B[factor] = _normalised(b, 1)
    D, beliefs, pD = list(D), list(beliefs), list(pD)
    D[factor] = _normalised(take_states(np.asarray(D[factor]), 1, retained), 1)
    beliefs[factor] = _normalised(take_states(np.asarray(beliefs[factor]), 1, retained), 1)
    pD[factor] = take_states(np.asarray(pD[factor]), 1, retained)
    return A, pA, B, D, beliefs, pD
