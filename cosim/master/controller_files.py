"""``controller/seed_<seed>.npz``: each seed's fitted controller, stored once pre-learning is done.

What ``cogmech export-controller`` turns into a native controller FMU (docs/controller_fmu.md).
Only policies with a ``controller_state()`` (the agent's variants) have one.
"""

from __future__ import annotations

from pathlib import Path

from cosim.master.run_observer import RunObserver, write_arrays
from cosim.policy.protocol import Policy


class ControllerFiles(RunObserver):
    def __init__(self, run_dir: Path):
        self.directory = run_dir / "controller"

    def after_prelearning(self, policy: Policy, step: int) -> None:
        state = getattr(policy, "controller_state", None)  # policies other than the agent have none
        if state is None:
            return
        self.directory.mkdir(exist_ok=True)
        for seed, arrays in state().items():
            write_arrays(self.directory / f"seed_{seed}.npz", arrays)
