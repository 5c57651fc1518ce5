"""W_r's spectral radius, kept on disk: numpy's eigenvalues bit for bit, computed once per matrix."""

from __future__ import annotations

import numpy as np
import pytest

from agent import spectral_radius as module
from agent.reservoir import EchoStateReservoir
from agent.spectral_radius import spectral_radius


@pytest.fixture
def cache(monkeypatch, tmp_path):
    monkeypatch.setenv("COGMECH_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("COGMECH_RADIUS_CACHE", raising=False)
    return tmp_path / "cache" / "spectral_radius"


def sparse_matrix(seed, n=120):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (n, n)) * (rng.random((n, n)) < 0.1)


def test_the_radius_is_numpys_and_the_second_time_it_is_read_back(cache, monkeypatch):
    matrix = sparse_matrix(0)
    expected = np.max(np.abs(np.linalg.eigvals(matrix)))
    assert spectral_radius(matrix) == expected
    assert len(list(cache.glob("*.txt"))) == 1

    def no_eigenvalues(matrix):
        raise AssertionError("computed again")

    monkeypatch.setattr(module.np.linalg, "eigvals", no_eigenvalues)
    assert spectral_radius(matrix.copy()) == expected  # the same bytes: the same entry
    with pytest.raises(AssertionError, match="computed again"):
        spectral_radius(sparse_matrix(1))  # another matrix is not confused with it


def test_a_damaged_entry_is_computed_again_and_the_switch_turns_the_cache_off(cache, monkeypatch):
    matrix = sparse_matrix(2)
    expected = np.max(np.abs(np.linalg.eigvals(matrix)))
    spectral_radius(matrix)
    (entry,) = cache.glob("*.txt")
    entry.write_text("not a number")
    assert spectral_radius(matrix) == expected
    monkeypatch.setenv("COGMECH_RADIUS_CACHE", "0")
    entry.unlink()
    assert spectral_radius(matrix) == expected and not list(cache.glob("*.txt"))


def test_reservoirs_drawn_with_a_cold_and_a_warm_cache_are_the_same(cache):
    windows = np.zeros((2, 3, 5, 3))

    def weights():
        fitted = EchoStateReservoir(400, 0.9, 0.1, random_state=[3, 7]).fit(windows)
        return fitted.input_weights_, fitted.recurrent_weights_

    cold = weights()
    assert len(list(cache.glob("*.txt"))) == 2
    warm = weights()
    for a, b in zip(cold, warm):
        np.testing.assert_array_equal(a, b)
