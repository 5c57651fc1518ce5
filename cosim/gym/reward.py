"""The reward the experiment names (``[metric] reward``), computed from what the master records.

The paper's per-step scores (Supplementary B) rest on the signal-norm level o_E, which
the AIF agent computes with its own encoder: the window's reservoir cluster, then that
cluster's 10th/90th percentiles of E(U) from pre-learning. An environment cannot borrow
that without running the agent, and a reward that depended on one agent's fitted
reservoir would not be a fair yardstick for another (the paper's Discussion: the
context-dependent normalisation "is not an invariant measure"). So the reward is built
from the windows and the actions alone, in one of two ways:

``signal_level`` (default)
    o_E = ceil(N_g clip((E - q_lo) / (q_hi - q_lo), 0, 1)), level 1 the lowest, with the
    percentiles of E over all of the seed's pre-learning windows taken as one group
    (``agent.signal_norm.SignalNormLevels`` with a single cluster; N_g and the percentiles
    from ``[encoder]``). The reward is then the case's score: o_E (``kind =
    "performance"``) or eta_t = ((o_E o_k)^-1 - eta_min) / (eta_max - eta_min) with o_k
    the summed values of the ``effort`` factors (``kind = "efficiency"``). Same scale as
    the paper's J_E and J_eta, context-free normalisation. Needs pre-learning.
``signal_energy``
    The paper's mechanical objective itself (Fig. 3e and 5e): E(U) = ||U||_F^2 / (N_l N_s)
    (performance, units^2) or (E(U) o_k)^-1 (efficiency). Nothing fitted; in the sensors'
    units, so its scale is the FMU's.

E is taken of the noisy window, the observation the agent gets.
"""

from __future__ import annotations

import numpy as np
from pydantic import ValidationError

from agent.metrics import efficiency
from agent.settings import EncoderSettings
from agent.signal_norm import SignalNormLevels, signal_energy
from agent.validation import problems
from cosim.experiment.bindings import Bindings
from cosim.experiment.schema import Experiment, ExperimentError


class ExperimentReward:
    """The reward of every seed ``(B,)`` of a window ``(B, N_l, N_s)`` recorded under actions ``(B, F)``."""

    def __init__(self, experiment: Experiment, bindings: Bindings, source: str):
        metric = experiment.metric
        self.kind, self.name, self.bounds = metric.kind, metric.reward, metric.bounds
        if self.name == "signal_level" and experiment.schedule.prelearning == 0:
            raise ExperimentError(
                f"{source}: metric.reward = 'signal_level' takes its percentiles from the pre-learning windows, "
                f"but schedule.prelearning = 0; set schedule.prelearning >= 1 or metric.reward = 'signal_energy'"
            )
        try:
            encoder = EncoderSettings.model_validate(experiment.encoder)
        except ValidationError as error:
            raise ExperimentError(
                f"{source}: " + "; ".join(problems(error, EncoderSettings, prefix=("encoder",)))
            ) from None
        self.levels = SignalNormLevels(encoder.signal_levels, encoder.lower_percentile, encoder.upper_percentile)
        factors = [a.name for a in bindings.actions]
        self.effort_values = np.zeros((len(factors), max(len(a.levels) for a in bindings.actions)))
        for name in experiment.effort:
            f = factors.index(name)
            levels = bindings.actions[f].levels
            try:
                self.effort_values[f, : len(levels)] = [float(v) for v in levels]
            except ValueError:
                raise ExperimentError(
                    f"{source}: metric.effort names {name!r}, whose levels {levels} are not all "
                    f"numbers; the effort o_k adds up the effort factors' values"
                ) from None

    def fit(self, prelearning_windows: np.ndarray) -> ExperimentReward:
        """Learn the level bounds from the pre-learning windows ``(B, T, N_l, N_s)`` (``signal_level`` only)."""
        if self.name == "signal_level":
            energy = signal_energy(prelearning_windows)
            self.levels.fit(energy, np.zeros(energy.shape, dtype=np.int64), 1)
        return self

    def effort(self, actions: np.ndarray) -> np.ndarray:
        """o_k ``(B,)``: the summed values of the effort factors at the level indices ``actions`` ``(B, F)``."""
        factors = np.arange(self.effort_values.shape[0])
        return self.effort_values[factors[None, :], actions].sum(axis=1)

    def __call__(self, windows: np.ndarray, actions: np.ndarray) -> np.ndarray:
        energy = signal_energy(windows)
        if self.name == "signal_energy":
            return energy if self.kind == "performance" else 1.0 / (energy * self.effort(actions))
        level = self.levels.transform(energy[:, None], np.zeros((len(energy), 1), dtype=np.int64))[:, 0]
        if self.kind == "performance":
            return level.astype(float)
        return efficiency(level, self.effort(actions), *self.bounds)
