"""Re-clustering: a new cluster from the windows that triggered novelty, and its outcome in A.

The clusters live in arrays allocated at their bound ``max_clusters`` from the start
(``GrowingClusters``), so that the batched agent's shapes never change: a seed's clusters
beyond ``n_clusters_[b]`` are reserve, their centroids ``FAR`` (never the nearest), their
``context_cluster`` outcome never observed, its Dirichlet counts 0. A new cluster of seed b

- takes the next reserve index ``k = n_clusters_[b]``: centroid the mean of the triggering
  windows' features, radius their ``radius_percentile``-th percentile distance to it (at
  least the seed's tightest cluster's: a handful of windows under-states a regime's spread),
  signal-norm percentiles those of their energies;
- gives outcome k of ``context_cluster`` the counts of an uninformative outcome,
  ``prior_concentration * clip(1/(k+1) + N(0, variance), 1e-6)`` per state, the initial
  A's law for a modality of k+1 outcomes, drawn from its own stream (seed, modality, k);
  every other count is untouched, bit for bit, and A is the counts' expected value.

Old windows keep their clusters: nothing is relabelled. At the bound a seed re-clusters no
more; its trigger is still logged.
"""

from __future__ import annotations

import numpy as np

from agent.generative_model import GenerativeModel
from agent.signal_norm import SignalNormLevels

FAR = 1e30  # a reserve centroid's coordinates: its float32 squared distance is inf, never the least


class GrowingClusters:
    """Each seed's centroids ``(B, max_clusters, N)``, radii ``(B, max_clusters)`` and cluster count ``(B,)``."""

    def __init__(self, centroids: np.ndarray, radii: np.ndarray, max_clusters: int, radius_percentile: float):
        batch, fitted, n_features = centroids.shape
        self.max_clusters = int(max_clusters)
        self.radius_percentile = float(radius_percentile)
        self.centroids_ = np.full((batch, self.max_clusters, n_features), FAR)
        self.centroids_[:, :fitted] = centroids
        self.radii_ = np.ones((batch, self.max_clusters))
        self.radii_[:, :fitted] = radii
        self.n_clusters_ = np.full(batch, fitted, np.int64)

    def add(self, b: int, features: np.ndarray, energy: np.ndarray, signal_norm: SignalNormLevels) -> int | None:
        """Seed ``b``'s new cluster from windows' features ``(W, N)`` and energies ``(W,)``; its
        index, or None at the bound. ``signal_norm``'s bounds (widened by ``widen``) get its percentiles."""
        k = int(self.n_clusters_[b])
        if k >= self.max_clusters:
            return None
        centroid = features.mean(axis=0)
        distances = np.sqrt(((features - centroid) ** 2).sum(axis=1))
        tightest = self.radii_[b, :k].min()
        self.centroids_[b, k] = centroid
        self.radii_[b, k] = max(float(np.percentile(distances, self.radius_percentile)), tightest)
        lower, upper = np.percentile(energy, [signal_norm.lower_percentile, signal_norm.upper_percentile])
        signal_norm.lower_[b, k], signal_norm.upper_[b, k] = lower, upper
        self.n_clusters_[b] = k + 1
        return k


def widen(signal_norm: SignalNormLevels, max_clusters: int) -> None:
    """``signal_norm``'s per-cluster bounds ``(B, K)`` allocated at ``(B, max_clusters)``; the
    reserve clusters take the seed-wide percentiles until a cluster takes them."""
    for name, overall in (("lower_", signal_norm.overall_lower_), ("upper_", signal_norm.overall_upper_)):
        fitted = getattr(signal_norm, name)
        wide = np.repeat(overall[:, None], max_clusters, axis=1)
        wide[:, : fitted.shape[1]] = fitted
        setattr(signal_norm, name, wide)


def with_new_outcome(
    model: GenerativeModel, modality: int, pA: np.ndarray, seed: int, outcome: int
) -> tuple[np.ndarray, np.ndarray]:
    """One seed's counts ``pA`` ``(n_outcomes, *states)`` with ``outcome`` uninformative, and their A."""
    counts = np.array(pA, dtype=np.float64, copy=True)
    rng = np.random.default_rng([seed, modality, outcome])
    noisy = model.uninformative_outcomes(rng, outcome + 1, counts.shape[1:])
    counts[outcome] = model.prior_concentration * noisy
    clipped = np.clip(counts, np.finfo(float).eps, None)  # as pymdp's dirichlet_expected_value
    return counts.astype(pA.dtype), (clipped / clipped.sum(axis=0, keepdims=True)).astype(pA.dtype)
