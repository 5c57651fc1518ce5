"""The master's sensor noise: additive, zero-mean Gaussian, relative to the signal.

For each seed and channel, std = noise level x RMS of the clean channel over the window;
for a one-sample window that is the sample's magnitude |u|. A static response stepped
N_l times thus gives N_l samples with independent draws.
"""

from __future__ import annotations

import numpy as np


def add_sensor_noise(clean: np.ndarray, levels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Noisy copy of one seed's window ``clean`` ``(N_l, N_s)``; ``levels`` ``(N_s,)`` are relative."""
    rms = np.sqrt(np.mean(np.square(clean), axis=0))
    return clean + rng.standard_normal(clean.shape) * (np.asarray(levels) * rms)
