"""Level indices before and after model reduction: the master's numbering vs the agent's.

The master always speaks in the ORIGINAL level indices of each action factor. After a
reduction, seed b's agent knows only the kept levels ``kept[f][b]`` (sorted, original
indices) and numbers them 0..k-1. Seeds may keep different levels.
"""

from __future__ import annotations

import warnings

import numpy as np


class RetainedLevels:
    """The original levels each seed still uses, per controlled factor: ``kept[f]`` is ``(B, k_f)``."""

    def __init__(self, action_levels: tuple[int, ...], batch: int):
        self.action_levels = tuple(action_levels)
        self.kept = [np.tile(np.arange(n), (batch, 1)) for n in action_levels]
        self._warned = False

    def keep(self, factor: int, reduced_kept: np.ndarray) -> None:
        """Keep, per seed, the current (reduced) levels ``reduced_kept`` ``(B, k)`` of ``factor``."""
        self.kept[factor] = np.take_along_axis(self.kept[factor], reduced_kept, axis=1)

    def to_reduced(self, actions: np.ndarray, seeds: list[int], factor_names: list[str]) -> np.ndarray:
        """Reduced indices ``(B, F)`` of original levels; a removed level maps to the nearest kept one.

        The master applies the actions the policy returns, so a removed level only arrives
        for a seed whose FMU failed earlier (its actions are frozen); it must not stop the batch.
        """
        reduced = np.empty_like(actions)
        for f, kept in enumerate(self.kept):
            distance = np.abs(kept - actions[:, f : f + 1])
            known = (distance == 0).any(axis=1)
            if not known.all() and not self._warned:
                bad = np.flatnonzero(~known)
                warnings.warn(
                    f"act: seeds {[seeds[b] for b in bad]} report level(s) {actions[bad, f].tolist()} of "
                    f"{factor_names[f]}, removed by model reduction; using the nearest kept level",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned = True
            reduced[:, f] = distance.argmin(axis=1)
        return reduced

    def to_original(self, reduced: np.ndarray) -> np.ndarray:
        """Original level indices ``(B, F)`` of reduced ones."""
        return np.stack(
            [np.take_along_axis(kept, reduced[:, f : f + 1], axis=1)[:, 0] for f, kept in enumerate(self.kept)], axis=1
        ).astype(np.int64)

    def policy_index(self, policies: np.ndarray) -> np.ndarray:
        """Flat index in the original action grid of each policy ``(P, F)`` (reduced levels), ``(B, P)``."""
        original = np.stack([kept[:, policies[:, f]] for f, kept in enumerate(self.kept)], axis=-1)
        return np.ravel_multi_index(tuple(np.moveaxis(original, -1, 0)), self.action_levels)

    def expand(self, array: np.ndarray, factors: list[int], offset: int) -> np.ndarray:
        """Scatter the state axes ``offset + i`` of ``array`` (factor ``factors[i]``) to the original levels.

        Removed levels get NaN. Factors that are not controlled (index >= F) are left alone.
        """
        out = array
        for position, f in enumerate(factors):
            if f >= len(self.kept) or self.kept[f].shape[1] == self.action_levels[f]:
                continue
            axis = offset + position
            shape = list(out.shape)
            shape[axis] = self.action_levels[f]
            full = np.full(shape, np.nan, dtype=np.result_type(out.dtype, np.float32))
            index_shape = [1] * out.ndim
            index_shape[0], index_shape[axis] = self.kept[f].shape
            np.put_along_axis(full, np.broadcast_to(self.kept[f].reshape(index_shape), out.shape), out, axis=axis)
            out = full
        return out
