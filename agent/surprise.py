"""The agent's surprise at a window: ``-ln p(o)`` of its learned observations under its own model.

``p(o) = sum_s prior(s) prod_m A_m[o_m | s]``, the exact marginal likelihood of the
window's ``context_cluster`` and ``signal_norm`` outcomes under the empirical prior (D at
the first window, else B applied to the previous posterior under the previous action) and
A before this window's learning; the variational free energy of state inference is this
bound from above. Logged beside the novelty statistic (docs/agent.md): it is high while A
is still flat (``ln`` of the outcome count), so it tells a new regime from a learning agent
only once the agent has learned.
"""

from __future__ import annotations

import numpy as np


def empirical_prior(B: list, posterior: list, actions: np.ndarray, D: list, first: bool) -> list[np.ndarray]:
    """Per factor ``(batch, n_states)``: D, or ``B[:, :, u] @ q`` with u each factor's previous
    action ``actions`` ``(batch, n_factors)`` (in the agent's, possibly reduced, levels)."""
    if first:
        return [np.asarray(d, np.float64) for d in D]
    rows = np.arange(actions.shape[0])
    return [
        np.einsum("bij,bj->bi", np.asarray(b, np.float64)[rows, :, :, actions[:, f]], np.asarray(q, np.float64))
        for f, (b, q) in enumerate(zip(B, posterior))
    ]


def surprise(A: list, outcomes: list, prior: list, dependencies: list[list[int]]) -> np.ndarray:
    """``(batch,)`` ``-ln p(o)`` in nats of ``outcomes`` (one ``(batch,)`` per modality of ``A``,
    each ``(batch, n_outcomes, *states of its factors)``) under the factorised ``prior``."""
    batch, sizes = prior[0].shape[0], [p.shape[1] for p in prior]
    log_joint = np.zeros((batch, *sizes))
    tiny = np.finfo(float).tiny
    for f, p in enumerate(prior):
        shape = [batch] + [n if g == f else 1 for g, n in enumerate(sizes)]
        log_joint = log_joint + np.log(np.maximum(p, tiny)).reshape(shape)
    rows = np.arange(batch)
    for a, o, deps in zip(A, outcomes, dependencies):
        likelihood = np.asarray(a, np.float64)[rows, np.asarray(o)]  # (batch, *states of deps)
        shape = [batch] + [n if g in deps else 1 for g, n in enumerate(sizes)]
        log_joint = log_joint + np.log(np.maximum(likelihood, tiny)).reshape(shape)
    flat = log_joint.reshape(batch, -1)
    peak = flat.max(axis=1)
    return -(peak + np.log(np.exp(flat - peak[:, None]).sum(axis=1)))
