"""The paper's metrics (Supplementary B) of a sweep or a run, per agent and seed.

The step log holds what happened; this module turns its active phase into arrays
``(seeds, T)`` per agent and into the per-seed scores J_E or J_eta and J_H, with the
formulas of ``agent.metrics``. Which score a case uses is the experiment's ``[metric]``:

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

from dataclasses import dataclass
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

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> MetricSpec:
        """The ``[metric]`` section as the schema validated it."""
        return cls(experiment.metric.kind, experiment.effort, experiment.metric.bounds)

    @property
    def score_name(self) -> str:
        return "J_E" if self.kind == "performance" else "J_eta"


@dataclass
class AgentTrajectories:
    """The active phase of one agent: every array ``(seeds, T)`` or ``(seeds, T, k)``."""

    agent: str
    seeds: np.ndarray
    context: np.ndarray  # true context index
    context_beliefs: np.ndarray  # (seeds, T, slots)
    signal_level: np.ndarray  # o_E, 1..6
    score: np.ndarray  # o_E (performance) or eta_t (efficiency)
    cross_entropy: np.ndarray  # -ln Q_ctx(true context)
    actions: dict[str, np.ndarray]  # level index per action factor
    action_values: dict[str, np.ndarray]
    a_entropy: dict[str, np.ndarray]  # normalised A entropy per learned modality
    cluster: np.ndarray | None = None  # the reservoir-cluster observation, 0-based


def trajectories(
    log: pd.DataFrame, agent: str, spec: MetricSpec, n_contexts: int, action_names: list[str]
) -> AgentTrajectories:
    """Arrays of the active phase of ``agent`` from a step log with the agent's report columns."""
    rows = log[(log["agent"] == agent) & (log["phase"] == "active")].sort_values(["seed", "step"])
    seeds = np.sort(rows["seed"].unique())
    counts = rows.groupby("seed").size()
    T = int(counts.min())
    if int(counts.max()) != T:  # a seed that failed early: compare the common span
        rows = rows.groupby("seed", group_keys=False).head(T)

    def grid(column: str) -> np.ndarray:
        values = rows[column].to_numpy()
        if values.dtype == object:
            values = np.stack([np.asarray(v, dtype=float) for v in values])
        return values.reshape((len(seeds), T) + values.shape[1:])

    context = grid("context_index").astype(int)
    beliefs = grid("belief_context")
    level = grid("obs_signal_norm").astype(float)
    actions = {name: grid(f"action_{name}").astype(int) for name in action_names}
    values = {name: grid(f"action_{name}_value").astype(float) for name in action_names}
    if spec.kind == "efficiency":
        effort = np.sum([values[name] for name in spec.effort], axis=0)
        score = metrics.efficiency(level, effort, *spec.bounds)
    else:
        score = level
    entropy = {c.removeprefix("a_entropy_"): grid(c) for c in rows.columns if c.startswith("a_entropy_")}
    return AgentTrajectories(
        agent=agent,
        seeds=seeds,
        context=context,
        context_beliefs=beliefs,
        signal_level=level,
        score=score,
        cross_entropy=metrics.contextual_cross_entropy(beliefs, context, n_contexts),
        actions=actions,
        action_values=values,
        a_entropy=entropy,
        cluster=grid("obs_context_cluster").astype(int) if "obs_context_cluster" in rows.columns else None,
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


def confidence_interval(per_seed: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the t-interval of the mean over seeds."""
    per_seed = np.asarray(per_seed, dtype=float)
    mean = float(per_seed.mean())
    if len(per_seed) < 2:
        return mean, mean, mean
    half = float(stats.t.ppf(0.5 + level / 2, len(per_seed) - 1) * stats.sem(per_seed))
    return mean, mean - half, mean + half


def scores(run: AgentTrajectories, final_steps: int = 100) -> dict[str, np.ndarray]:
    """Per-seed scores: the case's J (whole active phase and its last ``final_steps``) and J_H."""
    return {
        "score": run.score.mean(axis=1),
        "score_final": run.score[:, -final_steps:].mean(axis=1),
        "J_H": run.cross_entropy.mean(axis=1),
        "J_H_final": run.cross_entropy[:, -final_steps:].mean(axis=1),
    }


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
