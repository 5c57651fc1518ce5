"""Each seed's reservoir features and centroids in the features' principal plane (the paper's Fig. 5c).

The plane of the first two principal components of a seed's pre-learning features,
found as the two leading eigenvectors of their scatter matrix: the plane an SVD of the
centred features gives, at a fifth of its cost for 1000 windows of 400 features. Each
component is signed so that its largest loading is positive, which fixes the picture's
orientation whatever the LAPACK build.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits


def principal_plane(features: np.ndarray, centroids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Features ``(B, T, N)`` and centroids ``(B, K, N)`` projected: ``(B, T, 2)`` and ``(B, K, 2)``."""
    features = np.asarray(features, dtype=np.float64)
    centroids = np.asarray(centroids, dtype=np.float64)
    points, centres = [], []
    with threadpool_limits(limits=1):  # small products, many seeds: BLAS threads would only contend
        for seed_features, seed_centroids in zip(features, centroids):
            mean = seed_features.mean(axis=0)
            centred = seed_features - mean
            _, vectors = np.linalg.eigh(centred.T @ centred)  # ascending eigenvalues
            basis = np.zeros((len(mean), 2))  # a one-unit reservoir's plane: its line, and zeros
            leading = vectors[:, ::-1][:, :2]
            basis[:, : leading.shape[1]] = leading
            largest = basis[np.abs(basis).argmax(axis=0), [0, 1]]
            basis = basis * np.where(largest < 0, -1.0, 1.0)
            points.append(centred @ basis)
            centres.append((seed_centroids - mean) @ basis)
    return np.stack(points), np.stack(centres)
