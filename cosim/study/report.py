"""`cogmech report`: figures, tables and a Markdown summary of a sweep or of a single run.

Reads only what the runs wrote (the step log, the resolved experiment, the snapshots, the
reservoir space), computes the paper's metrics per agent and seed
(``cosim.study.case_metrics``), draws the paper's figure types (``cosim.study.figures``)
and writes ``report.json`` and ``report.md`` into the output directory.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cosim.master.reservoir_space_file import RESERVOIR_SPACE_FILE
from cosim.policy.registry import FULL_AGENT
from cosim.study import case_metrics, figures
from cosim.study.report_markdown import markdown
from cosim.study.results import Results, read_snapshots, read_summary

# the step-log columns the metrics read (and every action_* and a_entropy_* column); any may be missing
METRIC_COLUMNS = (
    *("agent", "seed", "step", "phase", "context_index"),
    *("belief_context", "obs_signal_norm", "obs_context_cluster", "signal_energy", "window"),
)
# per-seed metric, its AgentTrajectories field, and the figures' stem
SUMMARY_METRICS = (
    ("J_H", "cross_entropy", "cross_entropy"),
    ("score", "score", "score"),
    ("objective", "objective", "objective"),
)


def build_report(
    results_path: str | Path, out: str | Path | None = None, panel_seed: int | None = None, final_steps: int = 100
) -> Path:
    """Write figures, report.json and report.md for the results at ``results_path``; return ``out``.

    Any policy's runs: what a policy did not log (beliefs, signal levels, snapshots) leaves
    its metrics and figures out, and ``report.json``'s ``skipped`` says which and why.
    """
    results = Results(results_path)
    out = Path(out) if out else results.path / "report"
    out.mkdir(parents=True, exist_ok=True)
    experiment = results.experiment
    spec = case_metrics.MetricSpec.from_experiment(experiment)
    context_names = list(experiment.context_names)
    action_names = [a.name for a in experiment.action]
    runs = _trajectories(results, spec, len(context_names), action_names)
    per_seed = {agent: case_metrics.scores(run, final_steps) for agent, run in runs.items()}
    skipped = [line for run in runs.values() for line in run.skipped]
    made = _summary_figures(runs, per_seed, spec, out, skipped)
    panel_agent = FULL_AGENT if FULL_AGENT in runs else results.agents[0]
    seed = int(runs[panel_agent].seeds[0]) if panel_seed is None else panel_seed
    action_levels = {a.name: list(a.levels) for a in experiment.action}
    made.update(_panels(results, runs, panel_agent, seed, context_names, action_names, action_levels, out, skipped))
    made.update(_observation_model_figures(results, panel_agent, seed, action_names, out, skipped))
    made.update(_reservoir_figure(results, panel_agent, seed, context_names, out, skipped))

    report = {
        "results": str(results.path),
        "experiment": experiment.fmu[0].path,
        "metric": spec.kind,
        "score": spec.score_name,
        "objective": spec.objective_name,
        "final_steps": final_steps,
        "agents": _tables(per_seed, spec),
        "comparisons": _comparisons(per_seed, {a: r.seeds for a, r in runs.items()}),
        "seeds": {a: len(r.seeds) for a, r in runs.items()},
        "active_steps": {a: int(r.context.shape[1]) for a, r in runs.items()},
        "wall_seconds": _wall_seconds(results),
        "run_status": {a: [s["status"] for s in summaries] for a, summaries in results.summaries().items()},
        "figures": {k: str(Path(v).relative_to(out)) for k, v in made.items()},
        "skipped": skipped,
    }
    if spec.kind == "efficiency":
        report["strategies"] = {a: case_metrics.strategies(r, context_names) for a, r in runs.items()}
    report["a_entropy_first_last"] = {
        agent: {m: [float(v[:, 0].mean()), float(v[:, -1].mean())] for m, v in run.a_entropy.items()}
        for agent, run in runs.items()
        if run.a_entropy
    }
    purity = {a: case_metrics.cluster_purity(r) for a, r in runs.items()}
    report["cluster_purity"] = {a: float(np.median(p)) for a, p in purity.items() if p is not None}
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(markdown(report))
    return out


def _trajectories(results: Results, spec, n_contexts: int, action_names: list[str]) -> dict:
    """The active phase of every agent as arrays, read from the columns the metrics need only."""
    columns = [
        c
        for c in results.available_columns()
        if c in METRIC_COLUMNS
        or (c.startswith("action_") and not c.startswith("action_posterior_"))
        or c.startswith("a_entropy_")
    ]
    log = results.step_log(columns)
    return {agent: case_metrics.trajectories(log, agent, spec, n_contexts, action_names) for agent in results.agents}


def _summary_figures(runs: dict, per_seed: dict, spec, out: Path, skipped: list[str]) -> dict:
    """Fig. 3c-f, 3h, 4b-c, 4e-f, 5d-f: temporal curves and violins per agent, A entropy over time.

    Each metric is drawn for the agents that have it; one that no agent has is named in ``skipped``.
    """
    labels = {
        "J_H": "contextual cross-entropy (nats)",
        "score": "signal-norm level o_E" if spec.kind == "performance" else "efficiency eta",
        "objective": "E(U) (sensor units^2)" if spec.kind == "performance" else "1/(E(U) o_k) (sensor units^-2)",
    }
    names = {"J_H": "J_H", "score": spec.score_name, "objective": spec.objective_name}
    made = {}
    for key, field, stem in SUMMARY_METRICS:
        curves = {a: getattr(r, field) for a, r in runs.items() if getattr(r, field) is not None}
        if not curves:
            skipped.append(f"no agent's step log has what {names[key]} needs: its temporal and violin figures")
            continue
        made[f"temporal_{stem}"] = figures.temporal(
            out / f"temporal_{stem}.png", curves, labels[key], f"{labels[key]}, mean +- 2 SEM"
        )
        unit = labels[key][labels[key].find(" (") :] if " (" in labels[key] else ""
        made[f"violin_{stem}"] = figures.violins(
            out / f"violin_{stem}.png", {a: per_seed[a][key] for a in curves}, f"{names[key]}{unit}"
        )
    for modality in sorted({m for r in runs.values() for m in r.a_entropy}):
        curves = {a: r.a_entropy[modality] for a, r in runs.items() if modality in r.a_entropy}
        made[f"a_entropy_{modality}"] = figures.temporal(
            out / f"a_entropy_{modality}.png", curves, "normalised entropy of A", f"A entropy: {modality}"
        )
    return made


def _panels(
    results: Results,
    runs: dict,
    panel_agent: str,
    seed: int,
    context_names,
    action_names,
    action_levels,
    out: Path,
    skipped: list[str],
) -> dict:
    """The perception-action loop of ``panel_agent`` if it logged one; a trace of every other agent.

    A trace (context, sensors, actions) needs only the master's columns, so every policy has one.
    """
    made = _panel(results, panel_agent, seed, context_names, action_names, action_levels, out)
    if not made:
        skipped.append(
            f"{panel_agent}: no perception-action figure (it needs belief_context, obs_signal_norm and "
            f"action_posterior_* in the step log)"
        )
    for agent, run in runs.items():
        if agent == panel_agent and made:
            continue
        trace_seed = seed if seed in run.seeds else int(run.seeds[0])
        made[f"trace_{agent}"] = _trace(results, agent, trace_seed, context_names, action_names, action_levels, out)
    return made


def _trace(results: Results, agent: str, seed: int, context_names, action_names, action_levels, out: Path) -> Path:
    wanted = ["agent", "seed", "step", "phase", "context_index", "signal_energy", "window"]
    wanted += [f"action_{n}" for n in action_names]
    available = set(results.available_columns())
    log = results.step_log([c for c in wanted if c in available], seed=seed)
    log = log[(log["agent"] == agent) & (log["phase"] == "active")].sort_values("step")
    sensors, energy = None, None
    if "window" in log.columns and log["window"].notna().all():
        recorded = np.stack([np.asarray(w, dtype=float) for w in log["window"]])
        recorded = recorded.reshape(len(log), results.experiment.window.samples, -1)
        names = [s.name for s in results.experiment.sensor]
        if len(names) != recorded.shape[2]:  # a sensor naming a whole FMI 3.0 array is one channel per element
            names = [f"sensor {i}" for i in range(recorded.shape[2])]
        sensors = dict(zip(names, recorded.mean(axis=1).T))
        energy = np.mean(np.square(recorded), axis=(1, 2))
    elif "signal_energy" in log.columns and log["signal_energy"].notna().all():
        energy = log["signal_energy"].to_numpy(dtype=float)
    return figures.run_trace(
        out / f"trace_{agent}_seed{seed}.png",
        context=log["context_index"].to_numpy(),
        context_names=context_names,
        actions={n: log[f"action_{n}"].to_numpy() for n in action_names},
        action_levels=action_levels,
        sensor_means=sensors,
        signal_energy=energy,
        title=f"context, sensors and actions, {agent}, seed {seed}",
    )


def _panel(results: Results, agent: str, seed: int, context_names, action_names, action_levels, out: Path) -> dict:
    wanted = ["agent", "seed", "step", "phase", "context_index", "belief_context", "obs_signal_norm"]
    wanted += [f"action_{n}" for n in action_names] + [f"action_posterior_{n}" for n in action_names]
    available = set(results.available_columns())
    if not all(c in available for c in wanted):
        return {}
    log = results.step_log([c for c in wanted if c in available], seed=seed)
    log = log[(log["agent"] == agent) & (log["phase"] == "active")].sort_values("step")
    if log.empty or log[wanted].isna().any().any():  # in a sweep, another agent's columns are null here
        return {}
    reduction = results.experiment.policy_settings()["schedule"].get("model_reduction")
    path = figures.perception_action(
        out / f"perception_action_{agent}_seed{seed}.png",
        context=log["context_index"].to_numpy(),
        context_names=context_names,
        context_beliefs=np.stack(log["belief_context"].to_numpy()),
        signal_level=log["obs_signal_norm"].to_numpy(),
        action_posteriors={n: np.stack(log[f"action_posterior_{n}"].to_numpy()) for n in action_names},
        actions={n: log[f"action_{n}"].to_numpy() for n in action_names},
        action_levels=action_levels,
        title=f"perception-action loop, {agent}, seed {seed}",
        reduction_step=reduction["step"] if reduction else None,
    )
    return {"perception_action": path}


def _observation_model_figures(
    results: Results, agent: str, seed: int, action_names, out: Path, skipped: list[str]
) -> dict:
    """Slices of the signal-norm A of one seed: first vs last snapshot (and around the reduction)."""
    for run_dir in results.run_dirs.get(agent, []):
        seeds = read_summary(run_dir)["seeds"]
        if seed in seeds:
            break
    else:
        skipped.append(f"{agent}: no run of seed {seed}, so no observation-model figures")
        return {}
    snapshots = read_snapshots(run_dir)
    key = "A_signal_norm"
    steps = [s for s in sorted(snapshots) if key in snapshots[s]]
    if len(steps) < 2:
        skipped.append(f"{agent}: fewer than two snapshots of {key}, so no observation-model figures")
        return {}
    row = seeds.index(seed)
    made = {}
    # A_signal_norm is (B, levels, *controlled factors, context): slice the first controlled factor x level
    # for each context slot, as in Fig. 3g (levels x positions per slot).
    first, last = snapshots[steps[0]][key][row], snapshots[steps[-1]][key][row]
    n_slots = first.shape[-1]

    def slot_slices(A):
        reduced = A if A.ndim == 3 else np.nanmean(A.reshape(A.shape[0], A.shape[1], -1, n_slots), axis=2)
        return {f"slot {c}": reduced[:, :, c] for c in range(n_slots)}

    for label, A in (("first", first), ("last", last)):
        slices = {
            f"{label} snapshot (step {steps[0] if label == 'first' else steps[-1]}), {k}": v
            for k, v in slot_slices(A).items()
        }
        made[f"observation_model_{label}"] = figures.observation_model(
            out / f"observation_model_{label}.png",
            slices,
            action_names[0],
            "o_E level - 1",
            f"A(signal_norm), {agent}, seed {seed}",
        )
    before = [s for s in steps if "A_signal_norm_before_reduction" in snapshots[s]]
    if before:
        snap = snapshots[before[0]]
        prior = snap["A_signal_norm_before_reduction"][row]
        # the three most specialised slots (lowest entropy of their columns), before and after
        columns = prior.reshape(prior.shape[0], -1, n_slots)
        entropy = np.nanmean(-(columns * np.log(np.clip(columns, 1e-12, None))).sum(axis=0), axis=0)
        shown = np.argsort(entropy)[:3]
        slices = {f"before, slot {c}": prior.reshape(prior.shape[0], -1, n_slots)[:, :, c] for c in shown}
        after = snap[key][row]
        slices.update({f"after, slot {c}": after.reshape(after.shape[0], -1, n_slots)[:, :, c] for c in shown})
        made["observation_model_reduction"] = figures.observation_model(
            out / "observation_model_reduction.png",
            slices,
            action_names[0],
            "o_E level - 1",
            f"A(signal_norm) just before and after model reduction (step {before[0]}), {agent}, seed {seed}",
        )
    return made


def _reservoir_figure(results: Results, agent: str, seed: int, context_names, out: Path, skipped: list[str]) -> dict:
    """Fig. 5c: the seed's pre-learning windows in its reservoir's principal plane, the k-means partition.

    Draws what the run stored once pre-learning was done (``reservoir_space.npz``: the
    agent's own features and centroids, in that plane), coloured by the true context of
    each window (the step log's, which every run keeps).
    """
    run_dir = next((d for d in results.run_dirs.get(agent, []) if seed in read_summary(d)["seeds"]), None)
    if run_dir is None or not (run_dir / RESERVOIR_SPACE_FILE).exists():
        skipped.append(
            f"{agent}: no {RESERVOIR_SPACE_FILE} in the run of seed {seed} (a policy without a reservoir, or a "
            f"run older than that file), so no reservoir-space figure"
        )
        return {}
    row = read_summary(run_dir)["seeds"].index(seed)
    with np.load(run_dir / RESERVOIR_SPACE_FILE) as space:
        points, centroids = space["points"][row], space["centroids"][row]
    log = results.step_log(["agent", "seed", "step", "phase", "context_index"], seed=seed)
    log = log[(log["agent"] == agent) & (log["phase"] == "prelearning")].sort_values("step")
    if log.empty:
        skipped.append(f"{agent}: seed {seed} has no pre-learning rows, so no reservoir-space figure")
        return {}
    figure = figures.reservoir_space(
        out / f"reservoir_space_seed{seed}.png",
        points[log["step"].to_numpy()],  # a seed that failed has no rows after its failure
        log["context_index"].to_numpy(),
        context_names,
        centroids,
        f"reservoir features of the pre-learning windows, seed {seed}",
    )
    return {"reservoir_space": figure}


def _label(name: str, spec) -> str:
    """``score_final`` -> ``J_E_final``, ``objective`` -> ``E(U)``: the names tables and report.json use."""
    return name.replace("score", spec.score_name).replace("objective", spec.objective_name)


def _tables(per_seed: dict[str, dict[str, np.ndarray]], spec) -> dict:
    table: dict[str, dict] = {}
    for agent, values in per_seed.items():
        table[agent] = {}
        for name, array in values.items():
            mean, lo, hi = case_metrics.confidence_interval(array)
            table[agent][_label(name, spec)] = {"mean": mean, "ci95": [lo, hi], "n": len(array)}
    return table


def _comparisons(per_seed: dict[str, dict[str, np.ndarray]], seeds: dict[str, np.ndarray]) -> dict:
    """AIF against each other agent: relative difference of the means, with a p-value.

    Agents run with the same seeds see the same context chains and sensor-noise streams,
    so the comparison is paired (t-test on the per-seed differences); otherwise Welch's.
    """
    from scipy import stats

    if FULL_AGENT not in per_seed:
        return {}
    out: dict[str, dict] = {}
    for other in per_seed:
        if other == FULL_AGENT:
            continue
        paired = np.array_equal(seeds[FULL_AGENT], seeds[other])
        out[other] = {}
        for name in per_seed[FULL_AGENT]:
            if name not in per_seed[other]:  # e.g. J_H of a policy that logs no beliefs
                continue
            a, b = per_seed[FULL_AGENT][name], per_seed[other][name]
            relative = float(a.mean() / b.mean() - 1.0) if b.mean() != 0 else float("nan")
            if len(a) < 2 or len(b) < 2:
                p = float("nan")
            elif paired:
                p = float(stats.ttest_rel(a, b).pvalue)
            else:
                p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
            test = "paired t" if paired else "Welch t"
            out[other][name] = {"aif_over_other_minus_1": relative, "p": p, "test": test}
    return out


def _wall_seconds(results: Results) -> dict:
    return {agent: float(sum(s["wall_seconds"] for s in summaries)) for agent, summaries in results.summaries().items()}
