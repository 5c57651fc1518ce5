"""`cogmech report`: figures, tables and a Markdown summary of a sweep or of a single run.

Reads only what the runs wrote (the step log, the resolved experiment, the snapshots, the
reservoir space), computes the paper's metrics per agent and seed
(``cosim.study.case_metrics``), draws the paper's figure types (``cosim.study.figures``)
and writes ``report.json`` and ``report.md`` into the output directory.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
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
    results_path: str | Path,
    out: str | Path | None = None,
    panel_seed: int | None = None,
    final_steps: int = 100,
    time_axis: bool = False,
) -> Path:
    """Write figures, report.json and report.md for the results at ``results_path``; return ``out``.

    Any policy's runs: what a policy did not log (beliefs, signal levels, snapshots) leaves
    its metrics and figures out, and ``report.json``'s ``skipped`` says which and why.
    ``time_axis``: the figures' time axes in simulation time (s), not active interactions.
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
    axis = active_time_axis(experiment) if time_axis else None
    units = sensor_units(results)
    made = _summary_figures(runs, per_seed, spec, out, skipped, axis, units)
    panel_agent = FULL_AGENT if FULL_AGENT in runs else results.agents[0]
    seed = int(runs[panel_agent].seeds[0]) if panel_seed is None else panel_seed
    panels = PanelSettings(context_names, action_names, {a.name: list(a.levels) for a in experiment.action}, axis)
    made.update(_panels(results, runs, panel_agent, seed, panels, out, skipped, units))
    made.update(_observation_model_figures(results, panel_agent, seed, panels, spec, out, skipped))
    made.update(_reservoir_figure(results, panel_agent, seed, context_names, out, skipped))

    report = {
        "results": str(results.path),
        "experiment": experiment.fmu[0].path,
        "metric": spec.kind,
        "score": spec.score_name,
        "objective": spec.objective_name,
        "final_steps": final_steps,
        # the steps the _final scores do average, per agent: fewer when the active phase is shorter
        "final_span": {a: case_metrics.final_span(r, final_steps) for a, r in runs.items()},
        "sensor_units": units,
        "agents": _tables(per_seed, spec),
        "comparisons": _comparisons(per_seed, {a: r.seeds for a, r in runs.items()}),
        "seeds": {a: len(r.seeds) for a, r in runs.items()},
        "active_steps": {a: int(r.context.shape[1]) for a, r in runs.items()},
        "wall_seconds": _wall_seconds(results),
        "run_status": {a: [s["status"] for s in summaries] for a, summaries in results.summaries().items()},
        "figures": {k: str(Path(v).relative_to(out)) for k, v in made.items()},
        "skipped": skipped,
    }
    report.update(_what_was_learned(runs, spec, context_names))
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(markdown(report))
    return out


def _what_was_learned(runs: dict, spec, context_names: list[str]) -> dict:
    """The settled strategies (efficiency), A's entropy first and last, the reservoir clusters' purity."""
    learned: dict = {}
    if spec.kind == "efficiency":
        learned["strategies"] = {a: case_metrics.strategies(r, context_names) for a, r in runs.items()}
    learned["a_entropy_first_last"] = {
        agent: {m: [float(v[:, 0].mean()), float(v[:, -1].mean())] for m, v in run.a_entropy.items()}
        for agent, run in runs.items()
        if run.a_entropy
    }
    purity = {a: case_metrics.cluster_purity(r) for a, r in runs.items()}
    learned["cluster_purity"] = {a: float(np.median(p)) for a, p in purity.items() if p is not None}
    return learned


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


@dataclass(frozen=True)
class PanelSettings:
    """What the per-seed figures label their axes with."""

    context_names: list[str]
    action_names: list[str]
    action_levels: dict[str, list]
    time_axis: figures.TimeAxis | None


def active_time_axis(experiment) -> figures.TimeAxis:
    """Active interaction t ends at simulation time (prelearning + t + 1) N_l h."""
    window = experiment.window.samples * float(experiment.window.step)
    return figures.TimeAxis((experiment.schedule.prelearning + 1) * window, window)


def sensor_units(results: Results) -> dict[str, str | None]:
    """Each sensor's unit from the FMU's model description, as the first run stored it (summary.json)."""
    first = results.run_dirs[results.agents[0]][0]
    stored = {s["name"]: s.get("unit") for s in read_summary(first).get("sensors", [])}
    return {sensor.name: stored.get(sensor.name) for sensor in results.experiment.sensor}


def energy_unit(units: dict[str, str | None], power: int = 2) -> str:
    """The unit of E(U) = ||U||_F^2 / (N_l N_s): the sensors' unit squared, if they share one."""
    declared = set(units.values())
    if len(declared) == 1 and None not in declared:
        return f"{declared.pop()}^{power}"
    if declared - {None}:
        return f"mixed sensor units ({', '.join(sorted(d for d in declared if d))})^{power}"
    return f"sensor units^{power}"


def _summary_figures(runs: dict, per_seed: dict, spec, out: Path, skipped: list[str], axis, units) -> dict:
    """Fig. 3c-f, 3h, 4b-c, 4e-f, 5d-f: temporal curves and violins per agent, A entropy over time.

    Each metric is drawn for the agents that have it; one that no agent has is named in ``skipped``.
    """
    labels = {
        "J_H": "contextual cross-entropy (nats)",
        "score": "signal-norm level o_E" if spec.kind == "performance" else "efficiency eta",
        "objective": f"E(U) ({energy_unit(units)})"
        if spec.kind == "performance"
        else f"1/(E(U) o_k) ({energy_unit(units, -2)} / o_k)",
    }
    names = {"J_H": "J_H", "score": spec.score_name, "objective": spec.objective_name}
    made = {}
    for key, field, stem in SUMMARY_METRICS:
        curves = {a: getattr(r, field) for a, r in runs.items() if getattr(r, field) is not None}
        if not curves:
            skipped.append(f"no agent's step log has what {names[key]} needs: its temporal and violin figures")
            continue
        made[f"temporal_{stem}"] = figures.temporal(
            out / f"temporal_{stem}.png", curves, labels[key], labels[key], spec.limits(key), axis
        )
        unit = labels[key][labels[key].find(" (") :] if " (" in labels[key] else ""
        made[f"violin_{stem}"] = figures.violins(
            out / f"violin_{stem}.png", {a: per_seed[a][key] for a in curves}, f"{names[key]}{unit}"
        )
    for modality in sorted({m for r in runs.values() for m in r.a_entropy}):
        curves = {a: r.a_entropy[modality] for a, r in runs.items() if modality in r.a_entropy}
        made[f"a_entropy_{modality}"] = figures.temporal(
            out / f"a_entropy_{modality}.png", curves, "normalised entropy of A", f"A entropy: {modality}", (0, 1), axis
        )
    return made


def _panels(
    results: Results,
    runs: dict,
    panel_agent: str,
    seed: int,
    panels: PanelSettings,
    out: Path,
    skipped: list[str],
    units: dict[str, str | None],
) -> dict:
    """The perception-action loop of ``panel_agent`` if it logged one; a trace of every other agent.

    A trace (context, sensors, actions) needs only the master's columns, so every policy has one.
    """
    made = _panel(results, panel_agent, seed, panels, out)
    if not made:
        skipped.append(
            f"{panel_agent}: no perception-action figure (it needs belief_context, obs_signal_norm and "
            f"action_posterior_* in the step log)"
        )
    for agent, run in runs.items():
        if agent == panel_agent and made:
            continue
        trace_seed = seed if seed in run.seeds else int(run.seeds[0])
        made[f"trace_{agent}"] = _trace(results, agent, trace_seed, panels, out, units)
    return made


def _trace(results: Results, agent: str, seed: int, panels: PanelSettings, out: Path, units) -> Path:
    action_names = panels.action_names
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
        context_names=panels.context_names,
        actions={n: log[f"action_{n}"].to_numpy() for n in action_names},
        action_levels=panels.action_levels,
        sensor_means=sensors,
        signal_energy=energy,
        title=f"context, sensors and actions, {agent}, seed {seed}",
        energy_label=f"E(U) ({energy_unit(units)})",
        time_axis=panels.time_axis,
    )


def _panel(results: Results, agent: str, seed: int, panels: PanelSettings, out: Path) -> dict:
    action_names = panels.action_names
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
        context_names=panels.context_names,
        context_beliefs=np.stack(log["belief_context"].to_numpy()),
        signal_level=log["obs_signal_norm"].to_numpy(),
        action_posteriors={n: np.stack(log[f"action_posterior_{n}"].to_numpy()) for n in action_names},
        actions={n: log[f"action_{n}"].to_numpy() for n in action_names},
        action_levels=panels.action_levels,
        title=f"perception-action loop, {agent}, seed {seed}",
        reduction_step=reduction["step"] if reduction else None,
        time_axis=panels.time_axis,
        signal_levels=int(results.experiment.encoder.get("signal_levels", 6)),
    )
    return {"perception_action": path}


def _observation_model_figures(
    results: Results, agent: str, seed: int, panels: PanelSettings, spec, out: Path, skipped: list[str]
) -> dict:
    """Slices of the signal-norm A of one seed: first vs last snapshot (and around the reduction).

    A slice is o_E level (1..N_g) x the first controlled factor's level, labelled with that
    factor's values as the perception-action figure labels them.
    """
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
    factor = (results.experiment.agent.get("controlled_factors") or panels.action_names)[0]
    draw = ObservationModelDrawing(out, factor, panels.action_levels[factor], spec.signal_levels, agent, seed)
    # A_signal_norm is (B, levels, *controlled factors, context): slice the first controlled factor x level
    # for each context slot, as in Fig. 3g (levels x positions per slot).
    first, last = snapshots[steps[0]][key][row], snapshots[steps[-1]][key][row]
    n_slots = first.shape[-1]

    def slot_slices(A):
        reduced = A if A.ndim == 3 else np.nanmean(A.reshape(A.shape[0], A.shape[1], -1, n_slots), axis=2)
        return {f"slot {c}": reduced[:, :, c] for c in range(n_slots)}

    made = {}
    for label, step, A in (("first", steps[0], first), ("last", steps[-1], last)):
        slices = {f"{label} snapshot (step {step}), {k}": v for k, v in slot_slices(A).items()}
        made[f"observation_model_{label}"] = draw(f"observation_model_{label}.png", slices, "")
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
        made["observation_model_reduction"] = draw(
            "observation_model_reduction.png", slices, f" just before and after model reduction (step {before[0]})"
        )
    return made


@dataclass(frozen=True)
class ObservationModelDrawing:
    """One observation-model figure of ``agent``'s seed: rows the o_E levels, columns ``factor``'s values."""

    out: Path
    factor: str
    values: list
    signal_levels: int
    agent: str
    seed: int

    def __call__(self, name: str, slices: dict[str, np.ndarray], when: str) -> Path:
        columns = next(iter(slices.values())).shape[1]
        values = self.values if len(self.values) == columns else None  # else: a slice of another shape, indices
        levels = list(range(1, self.signal_levels + 1))
        rows = levels if next(iter(slices.values())).shape[0] == len(levels) else None
        return figures.observation_model(
            self.out / name,
            slices,
            self.factor,
            "o_E level" if rows else "o_E level - 1",
            f"A(signal_norm){when}, {self.agent}, seed {self.seed}",
            x_values=values,
            y_values=rows,
        )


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
    """Per agent and metric: the mean over seeds, its 95 % t-interval cut to what the metric can take, n."""
    table: dict[str, dict] = {}
    for agent, values in per_seed.items():
        table[agent] = {}
        for name, array in values.items():
            mean, lo, hi = case_metrics.confidence_interval(array, limits=spec.limits(name.removesuffix("_final")))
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
