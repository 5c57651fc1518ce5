"""The hidden context: a Markov chain per seed over the experiment's named contexts.

At every interaction the context switches with probability ``p``; a switch goes to one
of the other ``K - 1`` contexts with equal probability. It switches during pre-learning
as during active operation. The master applies it through FMU inputs and records it; the
policy never sees it.
"""

from __future__ import annotations

import numpy as np


class HiddenContext:
    def __init__(self, n_contexts: int, switching_probability: float, initial: int, rngs: list[np.random.Generator]):
        if not 0 <= initial < n_contexts:
            raise ValueError(f"initial context {initial} is not in 0..{n_contexts - 1}")
        if not 0.0 <= switching_probability <= 1.0:
            raise ValueError(f"switching probability {switching_probability} is not in [0, 1]")
        self.n_contexts = n_contexts
        self.switching_probability = switching_probability if n_contexts > 1 else 0.0
        self.rngs = rngs
        self.current = np.full(len(rngs), initial, dtype=np.int64)  # (B,) context index per seed

    def advance(self) -> np.ndarray:
        """Move every seed's chain one interaction on; return the new contexts ``(B,)``."""
        for b, rng in enumerate(self.rngs):
            # two draws per seed and interaction, whether or not it switches, so that a seed's
            # chain is the same function of its stream in any run
            switch = rng.random() < self.switching_probability
            offset = int(rng.integers(1, self.n_contexts)) if self.n_contexts > 1 else 0
            if switch:
                self.current[b] = (self.current[b] + offset) % self.n_contexts
        return self.current.copy()
