"""One episode of an experiment for a batch of seeds in lockstep: the schedule, driven from outside.

``cogmech run`` calls its policy; here the caller is the agent (a Gymnasium env's user):
it hands in the next actions and gets the window back. An interaction is the master's
own (``cosim.master.interaction``), the one ``Run`` makes, so that a seed's episode is
the run of that seed: the same pre-learning actions, context chain, sensor noise and
windows, row for row (tests/cosim/gym/test_env.py holds the two together).

- Pre-learning (``schedule.prelearning`` interactions) is the master's: random actions
  from each seed's ``prelearning_actions`` stream, the hidden context switching as usual.
- Active interactions (``schedule.active``) take the caller's actions.

An FMU that fails ends the episode for the whole batch with ``EpisodeFailure`` (the run
loop instead lets the other seeds go on; an RL batch has no use for a seed that stops).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.experiment.bindings import Bindings
from cosim.experiment.schema import Experiment
from cosim.master.interaction import Interactions
from cosim.master.seed_batch import SeedFailure
from cosim.master.seeding import check_seeds


class EpisodeFailure(RuntimeError):
    """A seed's FMU failed during an episode; the message names the seed, the interaction and the FMU's error."""

    def __init__(self, failure: SeedFailure):
        super().__init__(
            f"seed {failure.seed}: its FMU failed in interaction {failure.step} ({failure.phase}): {failure.describe()}"
        )
        self.failure = failure


@dataclass(frozen=True)
class Prelearning:
    """The pre-learning record of every seed: what ``Policy.prelearn`` receives, and the hidden context."""

    windows: np.ndarray  # (B, T, N_l, N_s), noisy, in the sensors' units
    actions: np.ndarray  # (B, T, F) level indices, the master's random choices
    context_index: np.ndarray  # (B, T)


class LockstepEpisode:
    def __init__(
        self, experiment: Experiment, bindings: Bindings, seeds: list[int], separate_processes: bool | None = None
    ):
        self.experiment = experiment
        self.bindings = bindings
        self.seeds = check_seeds(seeds)
        self.interactions = Interactions(experiment, bindings, self.seeds, separate_processes)
        self.scenario = self.interactions.scenario

    @property
    def step(self) -> int:
        """Interactions done, pre-learning included: the step log's ``step`` of the next one."""
        return self.interactions.step

    @property
    def active_done(self) -> int:
        return max(self.step - self.experiment.schedule.prelearning, 0)

    @property
    def over(self) -> bool:
        schedule = self.experiment.schedule
        return self.step >= schedule.prelearning + schedule.active

    def prelearn(self) -> Prelearning:
        """Run the schedule's pre-learning interactions under the master's random actions."""
        count = self.experiment.schedule.prelearning
        shape = (len(self.seeds), count)
        windows = np.empty(shape + (self.bindings.samples, len(self.bindings.sensors)))
        actions = np.empty(shape + (len(self.bindings.actions),), dtype=np.int64)
        contexts = np.empty(shape, dtype=np.int64)
        for t in range(count):
            actions[:, t] = self.interactions.random_actions()
            windows[:, t] = self.interact(actions[:, t])
            contexts[:, t] = self.scenario.current
        return Prelearning(windows, actions, contexts)

    def interact(self, actions: np.ndarray) -> np.ndarray:
        """Apply ``actions`` ``(B, F)`` (level indices), advance one window; the noisy windows ``(B, N_l, N_s)``."""
        interaction = self.interactions.interact(actions)
        if interaction.failures:
            failure = interaction.failures[0]
            raise EpisodeFailure(failure) from failure.error
        return interaction.windows

    def close(self) -> None:
        self.interactions.close()
