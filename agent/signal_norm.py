"""Signal-norm observation: the window's mean squared amplitude, discretised per cluster.

Paper, Methods: ``E(U) = ||U||_F^2 / (N_l N_s)`` and
``o_E = ceil(N_g clip((E - q10_c) / (q90_c - q10_c), 0, 1))`` with the 10th/90th
percentiles of the pre-learning windows assigned to cluster ``c``.

Levels are 1..N_g, 1 the lowest. ``ceil(0) = 0`` would be a seventh level for every
window at or below ``q10_c``; it is merged into level 1, so level 1 covers
``E <= q10 + (q90 - q10)/N_g`` and level N_g covers ``E > q10 + (N_g - 1)(q90 - q10)/N_g``.
This keeps the efficiency bounds of Supplementary B: 1/(6*2.4) = 0.07 needs the top
level 6, 1/(1*1.6) = 0.625 the bottom level 1.
"""

from __future__ import annotations

import numpy as np


def signal_energy(windows: np.ndarray) -> np.ndarray:
    """Mean squared amplitude ``||U||_F^2 / (N_l N_s)`` of windows ``(..., N_l, N_s)``, in units^2."""
    windows = np.asarray(windows, dtype=float)
    return np.mean(windows * windows, axis=(-2, -1))


class SignalNormLevels:
    """Discretise window energies ``(B, W)`` into ``n_levels`` levels relative to their cluster.

    ``fit(energy, clusters, n_clusters)`` learns ``lower_`` and ``upper_`` ``(B, n_clusters)``,
    the percentiles of each cluster's energies (units^2). A cluster that received no
    pre-learning window takes the percentiles of all of that seed's windows, which are kept
    as ``overall_lower_`` and ``overall_upper_`` ``(B,)``.
    """

    def __init__(self, n_levels: int = 6, lower_percentile: float = 10.0, upper_percentile: float = 90.0):
        self.n_levels = n_levels
        self.lower_percentile = lower_percentile
        self.upper_percentile = upper_percentile

    def fit(self, energy: np.ndarray, clusters: np.ndarray, n_clusters: int) -> SignalNormLevels:
        energy = np.asarray(energy, dtype=float)
        clusters = np.asarray(clusters)
        if energy.ndim != 2 or clusters.shape != energy.shape:
            raise ValueError(
                f"SignalNormLevels.fit: expected energy and clusters of the same shape (B, W), "
                f"got {energy.shape} and {clusters.shape}"
            )
        percentiles = [self.lower_percentile, self.upper_percentile]
        bounds = np.empty((energy.shape[0], n_clusters, 2))
        overall = np.empty((energy.shape[0], 2))
        for b in range(energy.shape[0]):
            seed_wide = overall[b] = np.percentile(energy[b], percentiles)
            for c in range(n_clusters):
                members = energy[b, clusters[b] == c]
                bounds[b, c] = np.percentile(members, percentiles) if members.size else seed_wide
        self.lower_, self.upper_ = bounds[..., 0], bounds[..., 1]
        self.overall_lower_, self.overall_upper_ = overall[:, 0], overall[:, 1]
        return self

    def transform(self, energy: np.ndarray, clusters: np.ndarray) -> np.ndarray:
        """Levels 1..n_levels ``(B, W)`` of energies ``(B, W)`` given their clusters ``(B, W)``."""
        energy = np.asarray(energy, dtype=float)
        clusters = np.asarray(clusters)
        lower = np.take_along_axis(self.lower_, clusters, axis=1)
        upper = np.take_along_axis(self.upper_, clusters, axis=1)
        return self._levels(energy, lower, upper)

    def levels_by_cluster(self, energy: np.ndarray) -> np.ndarray:
        """Levels ``(B, n_clusters)`` that one energy per seed ``(B,)`` gets in each of the seed's clusters."""
        energy = np.asarray(energy, dtype=float)
        return self._levels(energy[:, None], self.lower_, self.upper_)

    def _levels(self, energy: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        # a cluster whose percentiles coincide puts everything above them in the top level
        span = np.maximum(upper - lower, np.finfo(float).tiny)
        fraction = np.clip((energy - lower) / span, 0.0, 1.0)
        return np.maximum(np.ceil(self.n_levels * fraction), 1).astype(np.int64)
