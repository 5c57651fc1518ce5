"""A small synthetic world for the agent's tests and benchmark: hidden contexts, one action factor.

Each context drives the three sensor channels in its own pattern (one channel strong, two
weak) with a gain that depends on the context and the action, so that the best action
(largest mean squared amplitude) differs between contexts. The context switches to either
other one with a fixed probability per interaction, as the beam's supports do.
"""

from __future__ import annotations

import numpy as np

PATTERNS = 0.2 + 0.8 * np.eye(3)  # (context, channel)
GAINS = 1.0 + 0.6 * np.array(
    [  # (context, action): best actions 0, 2, 3
        [1.0, 0.5, 0.0, 0.2],
        [0.0, 0.3, 1.0, 0.5],
        [0.2, 0.0, 0.5, 1.0],
    ]
)
BEST_ACTION = GAINS.argmax(axis=1)


class SyntheticContexts:
    """B independent copies of the world, one per seed; windows are (B, N_l, 3)."""

    def __init__(self, seeds, samples_per_window=10, switch_probability=1 / 30, noise=0.05):
        self.rngs = [np.random.default_rng([seed, 99]) for seed in seeds]
        self.samples_per_window = samples_per_window
        self.switch_probability = switch_probability
        self.noise = noise
        self.context = np.array([rng.integers(3) for rng in self.rngs])

    @property
    def n_actions(self) -> int:
        return GAINS.shape[1]

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Advance one interaction under ``actions`` (B,) and return its windows (B, N_l, 3)."""
        windows = []
        for b, rng in enumerate(self.rngs):
            if rng.random() < self.switch_probability:
                self.context[b] = (self.context[b] + rng.integers(1, 3)) % 3
            clean = PATTERNS[self.context[b]] * GAINS[self.context[b], actions[b]]
            sample = np.broadcast_to(clean, (self.samples_per_window, 3))
            windows.append(sample * (1 + self.noise * rng.standard_normal(sample.shape)))
        return np.stack(windows)

    def prelearning(self, n_windows: int):
        """Windows (T, B, N_l, 3) under uniformly random actions (T, B, 1), and the contexts (T, B)."""
        windows, actions, contexts = [], [], []
        for _ in range(n_windows):
            a = np.array([rng.integers(self.n_actions) for rng in self.rngs])
            windows.append(self.step(a))
            actions.append(a[:, None])
            contexts.append(self.context.copy())
        return np.stack(windows), np.stack(actions), np.stack(contexts)
