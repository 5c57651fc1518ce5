"""The encoder's clusters after pre-learning, when novelty detection is on: detect, then re-cluster.

``OnlineClusters.observe`` takes a window's reservoir features and energies ``(B, ...)``
(after the agent has stepped on it, under the clusters it had), computes the novelty
statistic (agent/novelty.py), and for every seed whose trigger fired adds a cluster
(agent/reclustering.py). It returns the step log's novelty columns and the seeds that got
a new cluster; ``grown_counts`` gives their ``context_cluster`` counts and A.
"""

from __future__ import annotations

import numpy as np

from agent.clustering import ContextClusters
from agent.generative_model import GenerativeModel
from agent.novelty import NoveltyDetector, cluster_radii, nearest
from agent.reclustering import GrowingClusters, widen, with_new_outcome
from agent.settings import CLUSTER_MODALITY, NoveltySettings
from agent.signal_norm import SignalNormLevels

# the step log's columns with novelty detection on, in their order, with their dtypes
COLUMNS = {"novelty_statistic": np.float64, "novelty_triggered": np.bool_, "n_clusters": np.int64}


class OnlineClusters:
    def __init__(
        self,
        settings: NoveltySettings,
        clusters: ContextClusters,
        features: np.ndarray,
        assigned: np.ndarray,
        signal_norm: SignalNormLevels,
    ):
        """From pre-learning's fitted ``clusters``, its features ``(B, T, N)`` and their clusters
        ``(B, T)``; ``signal_norm``'s bounds are widened to the bound and grow with the clusters."""
        distances = np.take_along_axis(clusters.distances(features), assigned[..., None], axis=2)[..., 0]
        fitted = clusters.centroids_.shape[1]
        radii = cluster_radii(distances, assigned, fitted, settings.radius_percentile)
        self.clusters = GrowingClusters(clusters.centroids_, radii, settings.max_clusters, settings.radius_percentile)
        self.detector = NoveltyDetector(settings.threshold, settings.windows, features.shape[0], features.shape[2])
        widen(signal_norm, settings.max_clusters)
        self.signal_norm = signal_norm

    def statistic(self, features: np.ndarray) -> np.ndarray:
        """``(B,)``: each feature's distance to its nearest cluster over that cluster's radius."""
        cluster, distance = nearest(features, self.clusters.centroids_, self.clusters.n_clusters_)
        return distance / self.clusters.radii_[np.arange(len(cluster)), cluster]

    def observe(self, features: np.ndarray, energy: np.ndarray) -> tuple[dict[str, np.ndarray], list[int]]:
        """The novelty columns of a window and the batch rows that got a new cluster."""
        features = np.asarray(features, np.float64)
        statistic = self.statistic(features)
        triggered = self.detector.update(statistic, features, energy)
        grown = [
            b
            for b in map(int, np.flatnonzero(triggered))
            if self.clusters.add(b, self.detector.features_[b], self.detector.energy_[b], self.signal_norm) is not None
        ]
        values = (statistic, triggered, self.clusters.n_clusters_)
        return {key: np.array(value, dtype) for (key, dtype), value in zip(COLUMNS.items(), values)}, grown

    def grown_counts(
        self, model: GenerativeModel, pA: np.ndarray, A: np.ndarray, rows: list[int], seeds: list[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """``context_cluster``'s counts and A ``(B, max_clusters, *states)``, rows ``rows`` with a new outcome."""
        m = [modality.name for modality in model.modalities].index(CLUSTER_MODALITY)
        pA, A = np.array(pA, copy=True), np.array(A, copy=True)
        for b in rows:
            outcome = int(self.clusters.n_clusters_[b]) - 1
            pA[b], A[b] = with_new_outcome(model, m, pA[b], seeds[b], outcome)
        return pA, A

    @staticmethod
    def template(batch: int) -> dict[str, np.ndarray]:
        """The columns' zeros, as ``observe`` returns them."""
        return {key: np.zeros(batch, dtype) for key, dtype in COLUMNS.items()}
