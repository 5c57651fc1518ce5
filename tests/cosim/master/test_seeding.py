"""The master's pre-learning actions are NumPy's own draws of each seed's stream."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master.seeding import SeedStreams, random_levels


@pytest.mark.parametrize("counts", [[5], [3, 7, 2], [1, 40], []])
def test_random_levels_are_the_streams_array_draws_step_after_step(counts):
    n_levels = np.array(counts, dtype=np.int64)
    ours = [SeedStreams.from_seed(seed) for seed in (0, 3, 11)]
    reference = [SeedStreams.from_seed(seed) for seed in (0, 3, 11)]
    for _ in range(200):  # the streams stay in step: each draw consumes what NumPy's would
        expected = np.stack([s.prelearning_actions.integers(0, n_levels) for s in reference]).astype(np.int64)
        drawn = random_levels(ours, n_levels)
        assert drawn.dtype == np.int64 and drawn.shape == (3, len(counts))
        np.testing.assert_array_equal(drawn, expected)
