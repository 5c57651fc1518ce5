"""Per-channel standardisation of sensor windows with pre-learning statistics (paper, Methods).

Windows are ``(B, W, N_l, N_s)``: seeds, windows, samples, sensor channels, in the
sensors' units. Each seed gets its own mean and standard deviation per channel, computed
over every sample of every pre-learning window of that seed.
"""

from __future__ import annotations

import numpy as np


class ChannelStandardizer:
    """Scale each sensor channel to zero mean and unit variance, per seed.

    ``fit`` learns ``mean_`` and ``scale_``, both ``(B, N_s)`` in the sensors' units.
    A channel that never varies keeps scale 1 (it would otherwise divide by zero).
    """

    def fit(self, windows: np.ndarray) -> ChannelStandardizer:
        windows = _as_windows(windows, "ChannelStandardizer.fit")
        self.mean_ = windows.mean(axis=(1, 2))
        scale = windows.std(axis=(1, 2))
        self.scale_ = np.where(scale > 0.0, scale, 1.0)
        return self

    def transform(self, windows: np.ndarray) -> np.ndarray:
        windows = _as_windows(windows, "ChannelStandardizer.transform")
        if windows.shape[0] != self.mean_.shape[0] or windows.shape[3] != self.mean_.shape[1]:
            raise ValueError(
                f"ChannelStandardizer.transform: windows {windows.shape} do not match the fitted "
                f"(B, N_s) = {self.mean_.shape}"
            )
        return (windows - self.mean_[:, None, None, :]) / self.scale_[:, None, None, :]

    def fit_transform(self, windows: np.ndarray) -> np.ndarray:
        return self.fit(windows).transform(windows)


def _as_windows(windows: np.ndarray, where: str) -> np.ndarray:
    windows = np.asarray(windows, dtype=float)
    if windows.ndim != 4:
        raise ValueError(f"{where}: expected windows of shape (B, W, N_l, N_s), got {windows.shape}")
    return windows
