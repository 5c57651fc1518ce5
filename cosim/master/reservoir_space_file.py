"""``reservoir_space.npz``: the policy's reservoir space of its pre-learning, stored once it is fitted.

For ``cogmech report``'s Fig. 5c, which then need not fit the encoder again: per batch row
(the summary's seeds, in order), ``points`` ``(B, T, 2)``, every pre-learning window's
reservoir features in their principal plane, and ``centroids`` ``(B, K, 2)``, the k-means
centroids in that plane. Only policies with a ``reservoir_space()`` (the agent's variants) have one.
"""

from __future__ import annotations

from pathlib import Path

from cosim.master.run_observer import RunObserver, write_arrays
from cosim.policy.protocol import Policy

RESERVOIR_SPACE_FILE = "reservoir_space.npz"


class ReservoirSpaceFile(RunObserver):
    def __init__(self, run_dir: Path):
        self.path = run_dir / RESERVOIR_SPACE_FILE

    def after_prelearning(self, policy: Policy, step: int) -> None:
        space = getattr(policy, "reservoir_space", None)  # policies without a reservoir have none
        if space is not None:
            write_arrays(self.path, space())
