"""A Gymnasium environment over any experiment file: one seed's episode of the schedule.

- observation: the noisy window ``(N_l, N_s)`` (``Box``, the sensors' units);
- action: one level index per ``[[action]]`` factor (``MultiDiscrete``);
- reward: the one ``[metric] reward`` names (``cosim.gym.reward``);
- ``info``: the hidden context (``context``, ``context_index``), the seed, the step-log
  ``step`` and ``time``; the observation never holds it.

An episode is the schedule: ``reset`` runs the pre-learning interactions under the
master's random actions (their windows, actions and contexts are in the reset ``info``
under ``prelearning``, for an agent that fits an encoder on them as the AIF agent does)
and returns the last pre-learning window (zeros without pre-learning); then
``schedule.active`` steps, the last one truncated (a time limit, not a terminal state).
``reset(seed=s)`` is ``cogmech run --seeds s``: the same windows, contexts and noise
under the same actions; ``reset()`` then goes on with seed s + 1. A first ``reset()``
without a seed draws one from the env's ``np_random``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from cosim.experiment.bindings import Bindings
from cosim.experiment.schema import Experiment, ExperimentError
from cosim.gym.lockstep import LockstepEpisode, Prelearning
from cosim.gym.reward import ExperimentReward
from cosim.gym.spaces import action_space, window_space
from cosim.master.prepare import check_memory, prepare


def load(experiment_path: str | Path, seeds: int = 1) -> tuple[Experiment, Bindings, ExperimentReward]:
    """The experiment bound to its FMUs with its reward, or ExperimentError before any FMU is instantiated."""
    path = Path(experiment_path)
    experiment, bindings = prepare(path, check=False)  # the file's policy is not the env's agent
    if experiment.schedule.active < 1:
        raise ExperimentError(f"{path}: schedule.active = 0 leaves an episode without steps; expected >= 1")
    check_memory(experiment, bindings, path, seeds)
    return experiment, bindings, ExperimentReward(experiment, bindings, str(path))


def next_seed(seed: int | None, previous: int | None, rng: np.random.Generator, count: int = 1) -> int:
    """The episode's first master seed: the one given, else the one after the previous episode's seeds."""
    if seed is not None:
        return int(seed)
    if previous is not None:
        return previous + count
    return int(rng.integers(0, 2**31 - count))


def step_info(episode: LockstepEpisode, b: int) -> dict[str, Any]:
    """What the step log records of seed row ``b``'s last interaction, apart from the window and actions."""
    step = episode.step - 1
    return {
        "seed": episode.seeds[b],
        "step": step,
        "time": (step + 1) * episode.bindings.samples * episode.bindings.step,
        "context": episode.scenario.context_name(b),
        "context_index": int(episode.scenario.current[b]),
    }


def reset_info(episode: LockstepEpisode, record: Prelearning, b: int) -> dict[str, Any]:
    """What ``reset`` tells of seed row ``b``: the step info of the last pre-learning interaction
    (``time`` 0 s without one), the next ``step``, and every pre-learning window (``prelearning``)."""
    return {
        "seed": episode.seeds[b],
        "step": episode.step,  # the interactions done: the step-log ``step`` of the first ``step()``
        "time": episode.step * episode.bindings.samples * episode.bindings.step,  # s, the log's last ``time``
        "context": episode.scenario.context_name(b),
        "context_index": int(episode.scenario.current[b]),
        "prelearning": prelearning_info(record, b),
    }


def prelearning_info(record: Prelearning, b: int) -> dict[str, np.ndarray]:
    return {
        "windows": record.windows[b].copy(),
        "actions": record.actions[b].copy(),
        "context_index": record.context_index[b].copy(),
    }


class ExperimentEnv(gymnasium.Env):
    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium declares it so)

    def __init__(self, experiment: str | Path, separate_processes: bool | None = None):
        """``experiment``: an experiment file; ``separate_processes`` as for ``run_experiment``."""
        self.experiment_path = Path(experiment)
        self.experiment, self.bindings, self.reward_function = load(self.experiment_path)
        self.separate_processes = separate_processes
        self.observation_space: spaces.Box = window_space(self.bindings)
        self.action_space: spaces.MultiDiscrete = action_space(self.bindings)
        self.factor_names = tuple(a.name for a in self.bindings.actions)
        self._episode: LockstepEpisode | None = None
        self._seed: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._seed = next_seed(seed, self._seed, self.np_random)
        self._close_episode()
        self._episode = LockstepEpisode(self.experiment, self.bindings, [self._seed], self.separate_processes)
        record = self._episode.prelearn()
        self.reward_function.fit(record.windows)
        if record.windows.shape[1]:
            observation = record.windows[0, -1].copy()
        else:
            observation = np.zeros(self.observation_space.shape)
        return observation, reset_info(self._episode, record, 0)

    def step(self, action):
        if self._episode is None or self._episode.over:
            raise RuntimeError(
                f"{self.experiment_path.name}: no episode is running (after schedule.active = "
                f"{self.experiment.schedule.active} steps it is over); call reset() first"
            )
        actions = self._checked(action)[None]
        window = self._episode.interact(actions)
        reward = float(self.reward_function(window, actions)[0])
        return window[0], reward, False, self._episode.over, step_info(self._episode, 0)

    def _checked(self, action) -> np.ndarray:
        actions = np.asarray(action)
        if not (np.issubdtype(actions.dtype, np.integer) and self.action_space.contains(actions.astype(np.int64))):
            bounds = ", ".join(f"{name} in 0..{n - 1}" for name, n in zip(self.factor_names, self.action_space.nvec))
            raise ValueError(f"action {action!r} is not one level index per factor ({bounds})")
        return actions.astype(np.int64)

    def _close_episode(self) -> None:
        if self._episode is not None:
            self._episode.close()
            self._episode = None

    def close(self) -> None:
        self._close_episode()
        super().close()
