"""Contextual observation: mini-batch k-means on reservoir features, one clustering per seed.

Paper, Methods: MiniBatchKMeans fitted on the pre-learning features with as many clusters
as context slots; ``o_ctx = argmax_c p(c | s)`` with ``p`` the normalised inverse
distances from the feature ``s`` to the centroids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.cluster import MiniBatchKMeans
from threadpoolctl import threadpool_limits


class ContextClusters:
    """Cluster reservoir features ``(B, W, N_n)`` into ``n_clusters`` contexts per seed.

    ``fit`` learns ``centroids_`` ``(B, n_clusters, N_n)``; ``transform`` returns the
    cluster probabilities ``(B, W, n_clusters)``; ``predict`` the cluster indices
    ``(B, W)`` (0-based), the argmax of those probabilities.
    """

    def __init__(
        self, n_clusters: int = 3, batch_size: int = 1024, n_init: int = 3, random_state: int | Sequence[int] = 0
    ):
        self.n_clusters = n_clusters
        self.batch_size = batch_size
        self.n_init = n_init
        self.random_state = random_state

    def fit(self, features: np.ndarray) -> ContextClusters:
        features = np.asarray(features, dtype=np.float64)
        seeds = [int(self.random_state)] if np.isscalar(self.random_state) else [int(s) for s in self.random_state]
        if features.ndim != 3 or features.shape[0] != len(seeds):
            raise ValueError(f"ContextClusters.fit: expected features (B={len(seeds)}, W, N_n), got {features.shape}")
        if features.shape[1] < self.n_clusters:
            raise ValueError(
                f"ContextClusters.fit: {features.shape[1]} pre-learning windows cannot make "
                f"{self.n_clusters} clusters; record at least as many windows as context slots"
            )
        centroids = []
        # one thread per fit: with other processes on the cores, OpenMP/BLAS threads
        # spinning against them made each fit 30x slower; the seeds are many, the fits small
        with threadpool_limits(limits=1):
            for seed, seed_features in zip(seeds, features):
                kmeans = MiniBatchKMeans(
                    n_clusters=self.n_clusters, batch_size=self.batch_size, n_init=self.n_init, random_state=seed
                )
                centroids.append(kmeans.fit(seed_features).cluster_centers_)
        self.centroids_ = np.stack(centroids)
        return self

    def distances(self, features: np.ndarray) -> np.ndarray:
        features = np.asarray(features, dtype=np.float64)
        if (
            features.ndim != 3
            or features.shape[0] != self.centroids_.shape[0]
            or features.shape[2] != self.centroids_.shape[2]
        ):
            raise ValueError(
                f"ContextClusters: expected features (B={self.centroids_.shape[0]}, W, "
                f"N_n={self.centroids_.shape[2]}), got {features.shape}"
            )
        # one seed and centroid at a time: the same sums as one broadcast over (B, W, K, N_n),
        # bit for bit, without its temporary (300 MB for 32 seeds' pre-learning) and 3x faster
        distances = np.empty(features.shape[:2] + (self.centroids_.shape[1],))
        for seed, (seed_features, seed_centroids) in enumerate(zip(features, self.centroids_)):
            for k, centroid in enumerate(seed_centroids):
                difference = seed_features - centroid
                distances[seed, :, k] = np.sqrt(np.einsum("wn,wn->w", difference, difference))
        return distances

    def transform(self, features: np.ndarray) -> np.ndarray:
        inverse = 1.0 / np.maximum(self.distances(features), np.finfo(float).tiny)
        return inverse / inverse.sum(axis=-1, keepdims=True)

    def predict(self, features: np.ndarray) -> np.ndarray:
        return np.argmax(self.transform(features), axis=-1)
