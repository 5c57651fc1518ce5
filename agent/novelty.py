"""Novelty detection: is a window's reservoir feature far from every cluster pre-learning found?

Per window and seed, the statistic is ``r = d(s, c*) / R_c*``: the distance of the feature
``s`` to its nearest centroid ``c*``, over that cluster's radius ``R_c``, the
``radius_percentile``-th percentile of its members' distances to it. Under the
pre-learning's own distribution a window exceeds ``r = 1`` with probability about
``1 - radius_percentile / 100``; a regime is new when ``r > threshold`` for ``windows``
windows running (``NoveltyDetector.update``). The windows of that run are kept (a buffer
of ``windows`` features and energies per seed, the bound of what is held) to make the new
cluster from (agent/reclustering.py).

Batch-first like the rest of the agent: every array leads with the seed axis, and each
seed's run, buffer and clusters are its own.
"""

from __future__ import annotations

import numpy as np


def cluster_radii(distances: np.ndarray, assigned: np.ndarray, n_clusters: int, percentile: float) -> np.ndarray:
    """``(B, n_clusters)``: each cluster's ``percentile``-th percentile of its members' distances
    ``distances`` ``(B, W)`` (to their own centroid); a cluster without members gets its seed's."""
    radii = np.empty((distances.shape[0], n_clusters))
    for b in range(distances.shape[0]):
        seed_wide = np.percentile(distances[b], percentile)
        for c in range(n_clusters):
            members = distances[b, assigned[b] == c]
            radii[b, c] = np.percentile(members, percentile) if members.size else seed_wide
    return np.maximum(radii, np.finfo(float).tiny)


def nearest(features: np.ndarray, centroids: np.ndarray, n_clusters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest centroid among each seed's first ``n_clusters[b]`` and the distance to it, each ``(B,)``,
    of features ``(B, N)`` and centroids ``(B, K_max, N)``."""
    difference = features[:, None, :] - centroids
    distances = np.sqrt(np.einsum("bkn,bkn->bk", difference, difference))
    in_use = np.arange(centroids.shape[1])[None, :] < n_clusters[:, None]
    distances = np.where(in_use, distances, np.inf)
    cluster = np.argmin(distances, axis=1)
    return cluster, distances[np.arange(len(cluster)), cluster]


class NoveltyDetector:
    """The run of windows above ``threshold`` per seed, and their features and energies.

    ``update(statistic, features, energy)`` counts each seed's run (reset by a window at or
    below the threshold) and returns the seeds whose run has just reached ``windows``; their
    run restarts from 0, so a regime that stays new triggers again only after another full run.
    """

    def __init__(self, threshold: float, windows: int, batch: int, n_features: int):
        self.threshold = float(threshold)
        self.windows = int(windows)
        self.run_ = np.zeros(batch, np.int64)
        self.features_ = np.zeros((batch, self.windows, n_features))
        self.energy_ = np.zeros((batch, self.windows))

    def update(self, statistic: np.ndarray, features: np.ndarray, energy: np.ndarray) -> np.ndarray:
        """The seeds ``(B,)`` bool whose statistic has been above the threshold ``windows`` windows running."""
        above = np.asarray(statistic) > self.threshold
        self.run_ = np.where(above, self.run_ + 1, 0)
        rows = np.flatnonzero(above)
        slot = self.run_[rows] - 1
        self.features_[rows, slot] = features[rows]
        self.energy_[rows, slot] = energy[rows]
        triggered = self.run_ >= self.windows
        self.run_[triggered] = 0
        return triggered
