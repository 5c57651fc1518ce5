"""One integer seed per run, and the independent random streams the master derives from it.

The master's streams are spawned from ``SeedSequence(seed, spawn_key=(MASTER_KEY,))``:
a branch of the seed's tree that a policy seeding itself with ``default_rng(seed)`` or
``SeedSequence(seed).spawn(n)`` never reaches, so the policy's randomness and the
master's stay independent while both follow from the one seed. Each seed has its own
streams, so a seed's run does not depend on the batch it is in.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

MASTER_KEY = 0x636F73  # "cos"
STREAMS = ("context", "noise", "prelearning_actions")


def check_seeds(seeds: Iterable[int]) -> list[int]:
    """The batch's seeds as a list, or ValueError: distinct integers >= 0, at least one."""
    seeds = list(seeds)
    if (
        not seeds
        or len(set(seeds)) != len(seeds)
        or any(isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0 for s in seeds)
    ):
        raise ValueError(f"seeds must be distinct integers >= 0, at least one; got {seeds}")
    return [int(s) for s in seeds]


def random_levels(streams: list[SeedStreams], n_levels: np.ndarray) -> np.ndarray:
    """The master's pre-learning actions: a uniform level per factor and seed, ``(B, F)``.

    The same draws as ``integers(0, n_levels)`` with the array of level counts (NumPy draws
    an array's elements one after another, as here), at a third of its cost: the array
    form's broadcasting checks cost more than the draws (450 against 130 us for 32 seeds).
    """
    counts = [int(n) for n in n_levels]
    return np.array([[s.prelearning_actions.integers(0, n) for n in counts] for s in streams], dtype=np.int64)


@dataclass(frozen=True)
class SeedStreams:
    seed: int
    context: np.random.Generator  # the hidden context's Markov chain
    noise: np.random.Generator  # sensor noise
    prelearning_actions: np.random.Generator  # the master's random actions before active operation

    @classmethod
    def from_seed(cls, seed: int) -> SeedStreams:
        (seed,) = check_seeds([seed])
        root = np.random.SeedSequence(seed, spawn_key=(MASTER_KEY,))
        children = root.spawn(len(STREAMS))
        return cls(seed, *(np.random.default_rng(child) for child in children))
