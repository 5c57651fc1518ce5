"""What an agent sees and does, as Gymnasium spaces: the noisy window and the action factors' levels."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from cosim.experiment.bindings import Bindings


def window_space(bindings: Bindings) -> spaces.Box:
    """One noisy window ``(N_l, N_s)`` in the sensors' units; Gaussian noise has no bound."""
    return spaces.Box(-np.inf, np.inf, (bindings.samples, len(bindings.sensors)), np.float64)


def action_space(bindings: Bindings) -> spaces.MultiDiscrete:
    """One level index per action factor, in the experiment's ``[[action]]`` order."""
    return spaces.MultiDiscrete([len(a.levels) for a in bindings.actions], dtype=np.int64)
