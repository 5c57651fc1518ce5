"""The reservoir space's plane (agent/principal_plane.py): the first two principal components, signed."""

from __future__ import annotations

import numpy as np

from agent.principal_plane import principal_plane


def test_the_plane_is_the_svds_first_two_components_with_the_largest_loading_positive():
    rng = np.random.default_rng(5)
    features = rng.standard_normal((2, 60, 9)) * np.linspace(4.0, 0.5, 9)  # distinct variances: a unique plane
    centroids = rng.standard_normal((2, 3, 9))
    points, centres = principal_plane(features, centroids)
    assert points.shape == (2, 60, 2) and centres.shape == (2, 3, 2)
    for b in range(2):
        mean = features[b].mean(axis=0)
        _, _, vt = np.linalg.svd(features[b] - mean, full_matrices=False)
        basis = vt[:2].T * np.sign(vt[:2].T[np.abs(vt[:2].T).argmax(axis=0), [0, 1]])
        np.testing.assert_allclose(points[b], (features[b] - mean) @ basis, atol=1e-10)
        np.testing.assert_allclose(centres[b], (centroids[b] - mean) @ basis, atol=1e-10)


def test_a_one_unit_reservoir_lies_on_the_first_axis():
    features = np.array([[[1.0], [3.0], [2.0]]])
    points, centres = principal_plane(features, np.array([[[0.0]]]))
    np.testing.assert_allclose(points[0], [[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(centres[0], [[-2.0, 0.0]])
