"""``controller/seed_<seed>.npz``: each seed's fitted controller, stored once pre-learning is done.

What ``cogmech export-controller`` turns into a native controller FMU (docs/controller_fmu.md).
Only policies with ``controller_descriptions()`` (the agent's variants) have one; each
description writes its own file (``ControllerDescription.save``, agent/controller_description.py).
"""

from __future__ import annotations

from pathlib import Path

from cosim.master.atomic_file import write_atomically
from cosim.master.run_observer import RunObserver
from cosim.policy.protocol import Policy


class ControllerFiles(RunObserver):
    def __init__(self, run_dir: Path):
        self.directory = run_dir / "controller"

    def after_prelearning(self, policy: Policy, step: int) -> None:
        describe = getattr(policy, "controller_descriptions", None)  # policies other than the agent have none
        if describe is None:
            return
        self.directory.mkdir(exist_ok=True)
        for description in describe():
            write_atomically(self.directory / f"seed_{description.sizes.seed}.npz", description.save)
