"""What records a run as it goes, called by the run at named moments: libcosim's observer seam.

The run loop steps the interactions and drives the policy; what is written from the
policy's state as the run goes (its snapshots, its fitted controller, its reservoir
space) is an observer's, so that the loop need not know the files. The step log and the
summary are the ``Recorder``'s, which the run hands every interaction's rows.

An observer overrides the moments it needs; every moment's default does nothing.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from cosim.master.atomic_file import write_atomically
from cosim.policy.protocol import Policy


class RunObserver:
    def after_prelearning(self, policy: Policy, step: int) -> None:
        """``policy.prelearn`` has returned; ``step`` interactions are done."""

    def after_interaction(self, policy: Policy, step: int, active_done: int) -> None:
        """The policy has acted on an active interaction: ``step`` interactions done, ``active_done`` of them active."""

    def after_active(self, policy: Policy, step: int) -> None:
        """The active phase has run to its end (not when every seed failed before it)."""


def write_arrays(path: Path, arrays: dict[str, Any]) -> Path:
    """Named arrays as an ``.npz`` at ``path``, written whole or not at all."""
    return write_atomically(path, partial(_save_npz, arrays={key: np.asarray(v) for key, v in arrays.items()}))


def _save_npz(path: Path, arrays: dict[str, Any]) -> None:  # Any: numpy's stubs type savez's keywords as bool
    with open(path, "wb") as file:  # a file object: savez would append ".npz" to a name
        np.savez(file, **arrays)
