"""What Bayesian model reduction changes: the same agent and seeds with and without it, after the reduction.

    .venv/bin/python -m benchmarks.beam_sensitivity slots 5 --agents aif --seeds 100
    .venv/bin/python -m benchmarks.bmr_effect results/pinball_beam_reserve_bmr \\
        results/sensitivity/pinball_beam-slots-5/sweep

Both sweeps run the AIF agent with 5 context slots on the same seeds (hence the same
context chains and sensor noise); the first reduces its model at the experiment's
reduction step, the second does not. Over the active steps from the reduction on, it
prints J_E and J_H of each, their paired difference with a 95 % t-interval and paired
t-test, and the share of interactions at which both chose the same action.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy import stats

from cosim.study import case_metrics
from cosim.study.results import Results


def aif_trajectories(sweep: Path) -> case_metrics.AgentTrajectories:
    results = Results(sweep)
    spec = case_metrics.MetricSpec.from_experiment(results.experiment)
    names = list(results.experiment.context_names)
    actions = [a.name for a in results.experiment.action]
    return case_metrics.trajectories(results.step_log(), "aif", spec, len(names), actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reduced", type=Path, help="sweep whose agent reduces its model")
    parser.add_argument("unreduced", type=Path, help="the same agent and seeds without reduction")
    parser.add_argument("--from-step", type=int, default=600, help="first active step after the reduction")
    args = parser.parse_args()
    reduced, unreduced = aif_trajectories(args.reduced), aif_trajectories(args.unreduced)
    seeds = np.intersect1d(reduced.seeds, unreduced.seeds)
    rows_r, rows_u = np.isin(reduced.seeds, seeds), np.isin(unreduced.seeds, seeds)
    after = slice(args.from_step, None)
    print(f"{len(seeds)} paired seeds, active steps {args.from_step}..{reduced.context.shape[1] - 1}")
    for name, r, u in (
        ("J_E", reduced.score, unreduced.score),
        ("J_H", reduced.cross_entropy, unreduced.cross_entropy),
    ):
        a, b = r[rows_r, after].mean(axis=1), u[rows_u, after].mean(axis=1)
        mean, lo, hi = case_metrics.confidence_interval(a - b)
        p = stats.ttest_rel(a, b).pvalue
        print(
            f"{name}: with BMR {a.mean():.3f}, without {b.mean():.3f}, "
            f"difference {mean:+.3f} [{lo:+.3f}, {hi:+.3f}] (paired t p = {p:.2g})"
        )
    same = [np.mean(reduced.actions[n][rows_r, after] == unreduced.actions[n][rows_u, after]) for n in reduced.actions]
    print(f"same action as without BMR: {float(np.mean(same)):.1%} of the interactions")


if __name__ == "__main__":
    main()
