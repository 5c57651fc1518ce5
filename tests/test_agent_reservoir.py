"""The echo state network: its construction (paper, Methods) and the properties it relies on."""

import numpy as np
import pytest

from agent.reservoir import EchoStateReservoir
from agent.standardizer import ChannelStandardizer


@pytest.fixture(scope="module")
def windows():
    rng = np.random.default_rng(11)
    return rng.standard_normal((2, 5, 30, 3))


@pytest.fixture(scope="module")
def reservoir(windows):
    return EchoStateReservoir(n_neurons=400, spectral_radius=0.9, density=0.1, random_state=[3, 7]).fit(windows)


def test_spectral_radius_is_the_requested_one(reservoir):
    for w in reservoir.recurrent_weights_:
        radius = np.max(np.abs(np.linalg.eigvals(w.astype(np.float64))))
        assert radius == pytest.approx(0.9, rel=1e-5)


def test_weights_are_uniform_and_sparse_as_specified(reservoir):
    w_in = reservoir.input_weights_
    assert w_in.min() >= -1 and w_in.max() <= 1
    # uniform on [-1, 1]: mean 0, variance 1/3 (1200 entries per seed: 5-sigma bounds)
    assert abs(w_in.mean()) < 5 * np.sqrt(1 / 3 / w_in.size)
    assert w_in.var() == pytest.approx(1 / 3, abs=0.05)
    n2 = 400 * 400
    for w in reservoir.recurrent_weights_:
        fraction = np.count_nonzero(w) / n2
        assert abs(fraction - 0.1) < 5 * np.sqrt(0.1 * 0.9 / n2)


def test_features_match_the_recurrence_written_out(reservoir, windows):
    features = reservoir.transform(windows)
    assert features.shape == (2, 5, 400)
    for b in range(2):
        w_in = reservoir.input_weights_[b].astype(np.float64)
        w_rec = reservoir.recurrent_weights_[b].astype(np.float64)
        for w in range(5):
            h = np.zeros(400)  # reset to zero at each window
            total = np.zeros(400)
            for u in windows[b, w]:
                h = np.tanh(w_in @ u + w_rec @ h)
                total += h**2
            np.testing.assert_allclose(features[b, w], total / len(windows[b, w]), rtol=1e-4, atol=1e-6)


def test_echo_state_property_forgets_the_initial_state(reservoir):
    rng = np.random.default_rng(5)
    long_window = rng.standard_normal((2, 1, 200, 3))
    h_a = rng.uniform(-1, 1, (2, 1, 400))
    h_b = rng.uniform(-1, 1, (2, 1, 400))
    states_a = reservoir.states(long_window, initial_state=h_a)
    states_b = reservoir.states(long_window, initial_state=h_b)
    gap = np.linalg.norm(states_a - states_b, axis=-1)[:, 0]  # (B, N_l)
    initial_gap = np.linalg.norm(h_a - h_b, axis=-1)[:, 0]
    assert np.all(gap[:, -1] < 1e-3 * initial_gap)
    assert np.all(gap[:, 100] < gap[:, 10])


def test_a_batched_call_equals_separate_calls(windows):
    batched = EchoStateReservoir(random_state=[3, 7]).fit(windows).transform(windows)
    for b, seed in enumerate([3, 7]):
        alone = EchoStateReservoir(random_state=[seed]).fit(windows[b : b + 1]).transform(windows[b : b + 1])
        np.testing.assert_allclose(batched[b], alone[0], rtol=1e-5, atol=1e-7)


def test_different_seeds_draw_different_reservoirs(reservoir):
    assert not np.allclose(reservoir.recurrent_weights_[0], reservoir.recurrent_weights_[1])


def test_standardizer_uses_prelearning_statistics_per_seed_and_channel():
    rng = np.random.default_rng(2)
    scale = np.array([[1.0, 10.0, 1e-3], [5.0, 0.1, 2.0]])
    offset = np.array([[0.0, 3.0, -1.0], [100.0, 0.0, 1.0]])
    prelearning = offset[:, None, None, :] + scale[:, None, None, :] * rng.standard_normal((2, 400, 10, 3))
    standardizer = ChannelStandardizer().fit(prelearning)
    z = standardizer.transform(prelearning)
    np.testing.assert_allclose(z.mean(axis=(1, 2)), 0.0, atol=1e-10)
    np.testing.assert_allclose(z.std(axis=(1, 2)), 1.0, rtol=1e-10)
    # a later window is mapped with the pre-learning statistics, not its own
    later = offset + 2 * scale
    z_later = standardizer.transform(np.broadcast_to(later[:, None, None, :], (2, 1, 10, 3)))
    # 4000 samples per channel: the estimated mean and std are within a few percent of the truth
    np.testing.assert_allclose(z_later, 2.0, atol=0.15)
