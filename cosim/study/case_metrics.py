"""The paper's metrics (Supplementary B) of a sweep or a run, per agent and seed.

The step log holds what happened; this module turns its active phase into arrays
``(seeds, T)`` per agent and into the per-seed scores J_E or J_eta and J_H, with the
formulas of ``agent.metrics``, and the mechanical objective of the paper's figures (E(U)
or (E(U) o_k)^-1), which needs no agent. A policy logs what it logs: what is missing
(beliefs, signal levels of a random or custom policy) is left out and named. Which score
a case uses is the experiment's ``[metric]``:

```toml
[metric]
kind = "performance"              # J_E: time mean of the signal-norm level (beam)

[metric]
kind = "efficiency"               # J_eta (frame)
effort = ["k_c", "k_b"]           # action factors whose values add up to o_k
bounds = [0.07, 0.625]            # eta_min, eta_max
```
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy import stats

from agent import metrics
from cosim.experiment.schema import Experiment

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class MetricSpec:
    kind: str  # "performance" or "efficiency"
    effort: tuple[str, ...] = ()
    bounds: tuple[float, float] = (metrics.EFFICIENCY_MIN, metrics.EFFICIENCY_MAX)
    signal_levels: int = 6  # N_g, the o_E levels 1..N_g ([encoder] signal_levels)
    effort_range: tuple[float, float] = (1.0, 1.0)  # the least and most o_k the effort factors' levels add up to

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> MetricSpec:
        """The ``[metric]`` section as the schema validated it, and what bounds the metrics."""
        levels = {a.name: [float(v) for v in a.levels if not isinstance(v, str)] for a in experiment.action}
        effort = experiment.effort
        least = sum(min(levels[n], default=0.0) for n in effort) if effort else 1.0
        most = sum(max(levels[n], default=0.0) for n in effort) if effort else 1.0
        n_levels = int(experiment.encoder.get("signal_levels", 6))
        return cls(experiment.metric.kind, effort, experiment.metric.bounds, n_levels, (least, most))

    def limits(self, metric: str) -> tuple[float, float]:
        """What a per-step ``metric`` (``score``, ``J_H``, ``objective``) can take, hence its seed means too."""
        if metric == "score" and self.kind == "performance":
            return 1.0, float(self.signal_levels)  # J_E: the mean of levels 1..N_g
        if metric == "score" and self.effort_range[0] > 0:  # eta_t of the levels and efforts there are
            least, most = self.effort_range
            span = self.bounds[1] - self.bounds[0]
            return (1.0 / (self.signal_levels * most) - self.bounds[0]) / span, (1.0 / least - self.bounds[0]) / span
        if metric == "score":
            return -np.inf, np.inf
        return 0.0, np.inf  # J_H (nats), E(U) and 1/(E(U) o_k) are >= 0

    @property
    def score_name(self) -> str:
        return "J_E" if self.kind == "performance" else "J_eta"

    @property
    def objective_name(self) -> str:
        """The paper's mechanical objective (Fig. 3e, 5e), from the windows alone: no agent's encoder in it."""
        return "E(U)" if self.kind == "performance" else "1/(E(U) o_k)"


@dataclass
class AgentTrajectories:
    """The active phase of one agent: every array ``(seeds, T)`` or ``(seeds, T, k)``.

    What the agent's step log does not hold is None (a policy that logs no beliefs has
    no cross-entropy), and ``skipped`` says what is missing and why.
    """

    agent: str
    seeds: np.ndarray
    context: np.ndarray  # true context index
    context_beliefs: np.ndarray | None  # (seeds, T, slots)
    signal_level: np.ndarray | None  # o_E, 1..6
    score: np.ndarray | None  # o_E (performance) or eta_t (efficiency)
    cross_entropy: np.ndarray | None  # -ln Q_ctx(true context)
    actions: dict[str, np.ndarray]  # level index per action factor
    action_values: dict[str, np.ndarray]
    a_entropy: dict[str, np.ndarray]  # normalised A entropy per learned modality
    cluster: np.ndarray | None = None  # the reservoir-cluster observation, 0-based
    signal_energy: np.ndarray | None = None  # E(U) of the noisy window, units^2
    objective: np.ndarray | None = None  # E(U) (performance) or (E(U) o_k)^-1 (efficiency)
    skipped: list[str] = field(default_factory=list)


class _ActiveRows:
    """One agent's active-phase rows, seed-major, cut to the span every seed has."""

    def __init__(self, log: pd.DataFrame, agent: str):
        rows = log[(log["agent"] == agent) & (log["phase"] == "active")].sort_values(["seed", "step"])
        self.seeds = np.sort(rows["seed"].unique())
        if not len(self.seeds):
            raise ValueError(f"{agent}: no active-phase rows in the step log (did every seed fail in pre-learning?)")
        counts = rows.groupby("seed").size()
        self.T = int(counts.min())
        if int(counts.max()) != self.T:  # a seed that failed early: compare the common span
            rows = rows.groupby("seed", group_keys=False).head(self.T)
        self.rows = rows

    def logged(self, column: str) -> bool:
        """In the log and set on every row: in a sweep, another agent's columns are null for this one."""
        return column in self.rows.columns and bool(self.rows[column].notna().all())

    def grid(self, column: str) -> np.ndarray:
        values = self.rows[column].to_numpy()
        if values.dtype == object:
            values = np.stack([np.asarray(v, dtype=float) for v in values])
        return values.reshape((len(self.seeds), self.T) + values.shape[1:])


def trajectories(
    log: pd.DataFrame, agent: str, spec: MetricSpec, n_contexts: int, action_names: list[str]
) -> AgentTrajectories:
    """Arrays of the active phase of ``agent`` from a step log; columns it lacks leave their metrics out.

    The master's columns (context, actions, and the window if stored) are always there; the
    signal level and the beliefs only if the policy reported them (``obs_signal_norm``,
    ``belief_context``); E(U) comes from the window, else from the policy's ``signal_energy``.
    """
    active = _ActiveRows(log, agent)
    skipped = []
    context = active.grid("context_index").astype(int)
    values = {name: active.grid(f"action_{name}_value").astype(float) for name in action_names}
    effort = np.sum([values[name] for name in spec.effort], axis=0) if spec.effort else np.zeros(context.shape)
    beliefs = active.grid("belief_context") if active.logged("belief_context") else None
    if beliefs is None:
        skipped.append(f"{agent}: no belief_context in its step log, so no contextual cross-entropy J_H")
    level = active.grid("obs_signal_norm").astype(float) if active.logged("obs_signal_norm") else None
    score = None
    if level is None:
        skipped.append(f"{agent}: no obs_signal_norm (signal-norm level) in its step log, so no {spec.score_name}")
    else:
        score = metrics.efficiency(level, effort, *spec.bounds) if spec.kind == "efficiency" else level
    energy = None
    if active.logged("window"):
        energy = np.mean(np.square(active.grid("window")), axis=-1)  # over the flattened N_l x N_s samples
    elif active.logged("signal_energy"):
        energy = active.grid("signal_energy").astype(float)
    else:
        skipped.append(f"{agent}: neither windows nor signal_energy in its step log, so no {spec.objective_name}")
    objective = None
    if energy is not None:
        objective = energy if spec.kind == "performance" else 1.0 / (energy * effort)
    entropy_columns = [c for c in active.rows.columns if c.startswith("a_entropy_") and active.logged(c)]
    return AgentTrajectories(
        agent=agent,
        seeds=active.seeds,
        context=context,
        context_beliefs=beliefs,
        signal_level=level,
        score=score,
        cross_entropy=None if beliefs is None else metrics.contextual_cross_entropy(beliefs, context, n_contexts),
        actions={name: active.grid(f"action_{name}").astype(int) for name in action_names},
        action_values=values,
        a_entropy={c.removeprefix("a_entropy_"): active.grid(c) for c in entropy_columns},
        cluster=active.grid("obs_context_cluster").astype(int) if active.logged("obs_context_cluster") else None,
        signal_energy=energy,
        objective=objective,
        skipped=skipped,
    )


def cluster_purity(run: AgentTrajectories) -> np.ndarray | None:
    """Per seed, the share of windows whose cluster's most frequent true context is their own.

    1 when every reservoir cluster holds one context only; how well the encoder alone,
    before any learning, separates the hidden contexts.
    """
    if run.cluster is None:
        return None
    purity = []
    for cluster, context in zip(run.cluster, run.context):
        counts = np.zeros((cluster.max() + 1, context.max() + 1))
        np.add.at(counts, (cluster, context), 1)
        purity.append(counts.max(axis=1).sum() / counts.sum())
    return np.array(purity)


def confidence_interval(
    per_seed: np.ndarray, level: float = 0.95, limits: tuple[float, float] = (-np.inf, np.inf)
) -> tuple[float, float, float]:
    """Mean and the t-interval of the mean over seeds, cut to ``limits`` (what the metric can take:
    with 2 seeds the t-interval of J_E may reach past its levels 1..6)."""
    per_seed = np.asarray(per_seed, dtype=float)
    mean = float(per_seed.mean())
    if len(per_seed) < 2:
        return mean, mean, mean
    half = float(stats.t.ppf(0.5 + level / 2, len(per_seed) - 1) * stats.sem(per_seed))
    return mean, float(max(mean - half, limits[0])), float(min(mean + half, limits[1]))


def final_span(run: AgentTrajectories, final_steps: int = 100) -> int:
    """The active steps the ``_final`` scores average: the last ``final_steps``, or every one of a shorter phase."""
    return min(final_steps, int(run.context.shape[1]))


def scores(run: AgentTrajectories, final_steps: int = 100) -> dict[str, np.ndarray]:
    """Per-seed time means, over the active phase and its last ``final_steps``, of what the run has.

    ``score`` (the case's J), ``J_H`` and ``objective`` (the mechanical objective), each with
    its ``_final`` (over ``final_span`` steps); a metric whose trajectory is None is left out.
    """
    out = {}
    for name, values in (("score", run.score), ("J_H", run.cross_entropy), ("objective", run.objective)):
        if values is not None:
            out[name] = values.mean(axis=1)
            out[f"{name}_final"] = values[:, -final_steps:].mean(axis=1)
    return out


def strategies(run: AgentTrajectories, context_names: list[str], last_fraction: float = 0.25) -> dict:
    """What the agent settles on per true context over the last part of the active phase.

    For each context: the mean value of every action factor, and the most frequent
    combination of values with its share of the steps.
    """
    T = run.context.shape[1]
    tail = slice(int(T * (1 - last_fraction)), T)
    names = list(run.action_values)
    out = {}
    for c, context in enumerate(context_names):
        mask = run.context[:, tail] == c
        if not mask.any():
            continue
        chosen = np.stack([run.action_values[n][:, tail][mask] for n in names], axis=-1)
        combos, counts = np.unique(chosen, axis=0, return_counts=True)
        best = int(np.argmax(counts))
        out[context] = {
            "steps": int(mask.sum()),
            "mean": {n: float(chosen[:, i].mean()) for i, n in enumerate(names)},
            "most_frequent": {n: float(combos[best, i]) for i, n in enumerate(names)},
            "most_frequent_share": float(counts[best] / counts.sum()),
        }
    return out
