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


def add_batch_sensor_noise(clean: np.ndarray, levels: np.ndarray, rngs: list[np.random.Generator]) -> np.ndarray:
    """``add_sensor_noise`` of the windows ``clean`` ``(n, N_l, N_s)``, window i drawing from ``rngs[i]``.

    The same values as one seed at a time (the same reductions over the samples, the same
    draws in each stream), with the arithmetic done once for the batch.
    """
    rms = np.sqrt(np.mean(np.square(clean), axis=1))
    draws = np.stack([rng.standard_normal(clean.shape[1:]) for rng in rngs]) if rngs else np.zeros(clean.shape)
    return clean + draws * (np.asarray(levels) * rms)[:, None, :]
