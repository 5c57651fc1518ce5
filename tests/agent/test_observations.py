"""Contextual observations: clusters of reservoir features and per-cluster signal-norm levels."""

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from agent.clustering import ContextClusters
from agent.signal_norm import SignalNormLevels, signal_energy


def _blobs(seed, n_per=60, dim=20):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-10, 10, (3, dim))
    labels = np.repeat(np.arange(3), n_per)
    rng.shuffle(labels)
    return centres[labels] + rng.standard_normal((labels.size, dim)) * 0.3, labels


def test_clusters_recover_separated_groups_per_seed():
    (x0, l0), (x1, l1) = _blobs(0), _blobs(1)
    clusters = ContextClusters(n_clusters=3, random_state=[0, 1]).fit(np.stack([x0, x1]))
    predicted = clusters.predict(np.stack([x0, x1]))
    for labels, found in zip((l0, l1), predicted):
        confusion = np.zeros((3, 3), int)
        np.add.at(confusion, (labels, found), 1)
        # each true group maps onto exactly one cluster
        assert sorted(confusion.max(axis=1)) == [60, 60, 60]
        assert len(set(confusion.argmax(axis=1))) == 3


def test_cluster_probabilities_are_normalised_inverse_distances():
    (x0, _), (x1, _) = _blobs(2), _blobs(3)
    features = np.stack([x0, x1])
    clusters = ContextClusters(n_clusters=3, random_state=[4, 5]).fit(features)
    probabilities = clusters.transform(features)
    for b in range(2):
        inverse = 1.0 / cdist(features[b], clusters.centroids_[b])
        np.testing.assert_allclose(probabilities[b], inverse / inverse.sum(1, keepdims=True), rtol=1e-10)
        np.testing.assert_array_equal(
            clusters.predict(features)[b], cdist(features[b], clusters.centroids_[b]).argmin(1)
        )


def test_signal_energy_is_the_mean_squared_amplitude():
    window = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])  # N_l = 2, N_s = 3
    assert signal_energy(window) == pytest.approx(91.0 / 6.0)
    assert signal_energy(np.stack([window, 2 * window])).tolist() == pytest.approx([91 / 6, 4 * 91 / 6])


@pytest.fixture
def levels():
    # cluster 0: energies 0..100 (q10 = 10, q90 = 90); cluster 1: 1000..2000 (q10 = 1100, q90 = 1900)
    energy = np.concatenate([np.linspace(0, 100, 101), np.linspace(1000, 2000, 101)])[None]
    clusters = np.concatenate([np.zeros(101, int), np.ones(101, int)])[None]
    return SignalNormLevels(6, 10, 90).fit(energy, clusters, n_clusters=3)


def test_percentiles_are_per_cluster(levels):
    np.testing.assert_allclose(levels.lower_[0, :2], [10, 1100])
    np.testing.assert_allclose(levels.upper_[0, :2], [90, 1900])
    # a cluster without pre-learning windows falls back to the seed's own percentiles
    everything = np.concatenate([np.linspace(0, 100, 101), np.linspace(1000, 2000, 101)])
    np.testing.assert_allclose([levels.lower_[0, 2], levels.upper_[0, 2]], np.percentile(everything, [10, 90]))


@pytest.mark.parametrize(
    "energy, expected",
    [
        (-5.0, 1),
        (10.0, 1),  # at or below q10: ceil(0) merged into level 1
        (10 + 80 / 6, 1),
        (10 + 80 / 6 + 1e-6, 2),  # the first level boundary
        (50.0, 3),
        (90.0, 6),
        (1e6, 6),
    ],
)
def test_levels_follow_the_ceil_formula(levels, energy, expected):
    assert levels.transform(np.array([[energy]]), np.array([[0]]))[0, 0] == expected


def test_the_same_energy_means_a_different_level_in_another_cluster(levels):
    energy = np.array([[1500.0, 1500.0]])
    assert levels.transform(energy, np.array([[0, 1]])).tolist() == [[6, 3]]


def test_levels_span_exactly_one_to_six(levels):
    energy = np.linspace(-100, 3000, 5000)[None]
    found = levels.transform(energy, np.zeros_like(energy, dtype=int))
    assert set(np.unique(found)) == {1, 2, 3, 4, 5, 6}
