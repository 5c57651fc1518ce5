"""``snapshots/step_NNNNNN.npz``: what ``policy.snapshot()`` returns, keyed by the interactions done.

Taken once pre-learning is done (the model before any active learning), every
``results.snapshot_every`` active interactions, and when the active phase ends.
"""

from __future__ import annotations

from pathlib import Path

from cosim.master.run_observer import RunObserver, write_arrays
from cosim.policy.protocol import Policy


class Snapshots(RunObserver):
    def __init__(self, run_dir: Path, every: int):
        self.directory = run_dir / "snapshots"
        self.every = every  # active interactions between snapshots; 0: at the end only

    def after_prelearning(self, policy: Policy, step: int) -> None:
        self._store(policy, step)

    def after_interaction(self, policy: Policy, step: int, active_done: int) -> None:
        if self.every and active_done % self.every == 0:
            self._store(policy, step)

    def after_active(self, policy: Policy, step: int) -> None:
        self._store(policy, step)

    def _store(self, policy: Policy, step: int) -> None:
        arrays = policy.snapshot()
        if arrays:
            self.directory.mkdir(exist_ok=True)
            write_arrays(self.directory / f"step_{step:06d}.npz", arrays)
