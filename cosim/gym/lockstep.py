"""One episode of an experiment for a batch of seeds in lockstep: the schedule, driven from outside.

``cogmech run`` calls its policy; here the caller is the agent (a Gymnasium env's user):
it hands in the next actions and gets the window back. The parts are the master's own
(``SeedBatch``, ``Scenario``, ``SeedStreams``), composed in the order ``Run`` uses, so that
a seed's episode is the run of that seed: the same pre-learning actions, context chain,
sensor noise and windows, row for row (tests/cosim/gym/test_env.py holds the two together).

- Pre-learning (``schedule.prelearning`` interactions) is the master's: random actions
  from each seed's ``prelearning_actions`` stream, the hidden context switching as usual.
- Active interactions (``schedule.active``) take the caller's actions.
- The hidden context moves on before every interaction but the first; the FMUs start
  (instantiate, initialize) with the first interaction's inputs, as in ``Run``.

An FMU that fails ends the episode for the whole batch with ``EpisodeFailure`` (the run
loop instead lets the other seeds go on; an RL batch has no use for a seed that stops).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.experiment.bindings import Bindings
from cosim.experiment.schema import Experiment
from cosim.master.scenario import Scenario
from cosim.master.seed_batch import SeedBatch, SeedFailure
from cosim.master.seeding import SeedStreams, check_seeds, random_levels


class EpisodeFailure(RuntimeError):
    """A seed's FMU failed during an episode; the message names the seed, the interaction and the FMU's error."""

    def __init__(self, failure: SeedFailure, step: int, phase: str):
        super().__init__(f"seed {failure.seed}: its FMU failed in interaction {step} ({phase}): {failure.describe()}")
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
        self.streams = [SeedStreams.from_seed(seed) for seed in self.seeds]
        self.scenario = Scenario(bindings, experiment.context, self.streams)
        self.n_levels = np.array([len(action.levels) for action in bindings.actions])
        self.batch = SeedBatch(bindings, self.seeds, separate_processes)
        self.step = 0  # interactions done, pre-learning included: the step log's ``step`` of the next one
        self._started = False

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
        actions = np.empty(shape + (len(self.n_levels),), dtype=np.int64)
        contexts = np.empty(shape, dtype=np.int64)
        for t in range(count):
            actions[:, t] = random_levels(self.streams, self.n_levels)
            windows[:, t] = self.interact(actions[:, t])
            contexts[:, t] = self.scenario.current
        return Prelearning(windows, actions, contexts)

    def interact(self, actions: np.ndarray) -> np.ndarray:
        """Apply ``actions`` ``(B, F)`` (level indices), advance one window; the noisy windows ``(B, N_l, N_s)``."""
        if self.step > 0:
            self.scenario.advance()
        assignments = self.scenario.inputs(self.bindings, actions)
        if not self._started:
            self._raise(self.batch.start(assignments))
            self._started = True
        clean, failures = self.batch.record_windows(assignments)
        self._raise(failures)
        noisy = np.stack([self.scenario.observe(b, clean[b]) for b in range(len(self.seeds))])
        self.step += 1
        return noisy

    def _raise(self, failures: list[SeedFailure]) -> None:
        if failures:
            phase = "prelearning" if self.step < self.experiment.schedule.prelearning else "active"
            raise EpisodeFailure(failures[0], self.step, phase) from failures[0].error

    def close(self) -> None:
        self.batch.close()
