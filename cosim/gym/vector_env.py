"""The lockstep batch as a Gymnasium vector env: B seeds of one experiment stepping together.

One ``SeedBatch`` steps every seed's FMUs (in worker processes in parallel, for FMUs
cogmech did not make), as ``cogmech run --seeds s,...,s+B-1`` does, and row b of every
array is seed s + b of that run. Every sub-env's episode has the schedule's length, so
all of them end at the same step; the step after that resets the whole batch with the
next B seeds (Gymnasium's next-step autoreset, for all sub-envs at once: zero rewards,
no termination, the new seeds' last pre-learning windows).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cosim.gym.env import load, next_seed, reset_info, step_info
from cosim.gym.lockstep import LockstepEpisode
from cosim.gym.spaces import action_space, window_space


class ExperimentVectorEnv(VectorEnv):
    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(self, experiment: str | Path, num_envs: int, separate_processes: bool | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs}: expected at least one seed in the batch")
        self.experiment_path = Path(experiment)
        self.experiment, self.bindings, self.reward_function = load(self.experiment_path, num_envs)
        self.num_envs = num_envs
        self.separate_processes = separate_processes
        self.single_observation_space: spaces.Box = window_space(self.bindings)
        self.single_action_space: spaces.MultiDiscrete = action_space(self.bindings)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._episode: LockstepEpisode | None = None
        self._first_seed: int | None = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """``seed``: the batch's first seed (then s, s+1, ...), or one seed per sub-env."""
        if isinstance(seed, list | tuple):
            if len(seed) != self.num_envs:
                raise ValueError(f"reset(seed={seed}): expected {self.num_envs} seeds, one per sub-env")
            seeds = [int(s) for s in seed]
            super().reset(seed=seeds[0])
        else:
            super().reset(seed=seed)
            first = next_seed(seed, self._first_seed, self.np_random, self.num_envs)
            seeds = list(range(first, first + self.num_envs))
        self._first_seed = seeds[0]
        return self._start(seeds)

    def _start(self, seeds: list[int]):
        if self._episode is not None:
            self._episode.close()
            self._episode = None
        self._episode = LockstepEpisode(self.experiment, self.bindings, seeds, self.separate_processes)
        record = self._episode.prelearn()
        self.reward_function.fit(record.windows)
        if record.windows.shape[1]:
            observations = record.windows[:, -1].copy()
        else:
            observations = np.zeros((self.num_envs, *self.single_observation_space.shape))
        info: dict[str, Any] = {}
        for b in range(len(seeds)):
            info = self._add_info(info, reset_info(self._episode, record, b), b)
        return observations, info

    def step(self, actions):
        if self._episode is None:
            raise RuntimeError(f"{self.experiment_path.name}: call reset() before step()")
        if self._episode.over:  # next-step autoreset: every sub-env's episode ended at the last step
            observations, info = self._start([s + self.num_envs for s in self._episode.seeds])
            self._first_seed = self._episode.seeds[0]
            done = np.zeros(self.num_envs, dtype=bool)
            return observations, np.zeros(self.num_envs), done, done.copy(), info
        actions = self._checked(actions)
        windows = self._episode.interact(actions)
        rewards = np.asarray(self.reward_function(windows, actions), dtype=float)
        info: dict[str, Any] = {}
        for b in range(self.num_envs):
            info = self._add_info(info, step_info(self._episode, b), b)
        truncated = np.full(self.num_envs, self._episode.over)
        return windows, rewards, np.zeros(self.num_envs, dtype=bool), truncated, info

    def _checked(self, actions) -> np.ndarray:
        actions = np.asarray(actions)
        if not (np.issubdtype(actions.dtype, np.integer) and self.action_space.contains(actions.astype(np.int64))):
            raise ValueError(
                f"actions of shape {actions.shape}: expected {self.action_space.shape} level indices "
                f"below {self.single_action_space.nvec.tolist()} per factor"
            )
        return actions.astype(np.int64)

    def close_extras(self, **kwargs: Any) -> None:
        if self._episode is not None:
            self._episode.close()
            self._episode = None
