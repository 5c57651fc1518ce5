"""Paired-seed ablation of the three paper-fidelity choices (issue 8), and case studies on other FMUs.

    .venv/bin/python -m benchmarks.ablation run examples/pinball_beam.toml --seeds 40 \\
        --out results/ablation/pinball_beam --all-from results/pinball_beam
    .venv/bin/python -m benchmarks.ablation table results/ablation/pinball_beam

The three choices, each either as the paper most likely ran it (pymdp.legacy, a beam that
carries its own weight: today's defaults) or as cogmech ran it before (pymdp 1.x):

- ``gravity``: the beam FMU's self-weight (``gravity = 9.81``) or none (``0``); beam only;
- ``spm``: the parameter information gain in SPM's form or pymdp 1.x's exact Dirichlet KL;
- ``sampling``: pymdp.legacy's action sampling (alpha 16) or pymdp 1.x's policy sampling
  (``sample_policy``, alpha 1).

``run`` writes one experiment file per configuration (``none``, each choice alone, ``all``)
under OUT/<config>/ and sweeps the AIF agent over the same seeds with each: the seeds give
every configuration the same context chains and sensor noise, so the comparison is paired.
``--all-from`` takes the ``all`` configuration (today's defaults) from a sweep that already
ran them (the case study's own), instead of running it again. ``table`` prints J_E or J_eta
and J_H per configuration, over the active phase and its last 100 steps, with 95 %
t-intervals and paired t-tests against ``none`` and against ``all``, and writes
OUT/ablation.md and OUT/ablation.json.

``run --fmu-dir DIR --configs all`` runs the case with its FMU taken from DIR instead (the
degree-2 meshes: ``cogmech build beam --degree 2 --out build/fmus_p2``), with ``--agents``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import tomli_w
from scipy import stats

from cosim.study import case_metrics
from cosim.study.results import Results

OLD = {  # what each choice was before issue 8: the "pymdp 1.x exact novelty, no self-weight" agent
    "gravity": {"fmu_parameters": {"gravity": 0.0}},
    "spm": {"agent": {"parameter_info_gain": "exact"}},
    "sampling": {"agent": {"action_selection": "sample_policy", "action_precision": 1.0}},
}


def configurations(has_gravity: bool) -> dict[str, tuple[str, ...]]:
    """Each configuration's name -> the choices it keeps at today's (the paper's) value."""
    choices = [c for c in OLD if has_gravity or c != "gravity"]
    out = {"none": ()}
    out.update({choice: (choice,) for choice in choices})
    out["all"] = tuple(choices)
    return out


def variant(
    document: dict, source: Path, kept: tuple[str, ...], fmu_dir: Path | None, choices: tuple[str, ...]
) -> dict:
    """The experiment ``document`` (read from ``source``) with every one of ``choices`` not in ``kept`` set back."""
    out = json.loads(json.dumps(document))  # a deep copy of plain TOML data
    for fmu in out["fmu"]:
        path = Path(fmu["path"])
        path = path if path.is_absolute() else (source.parent / path).resolve()
        fmu["path"] = str(fmu_dir.resolve() / path.name if fmu_dir else path)
    for choice, old in OLD.items():
        if choice in kept or choice not in choices:  # e.g. the frame has no self-weight to switch off
            continue
        out.setdefault("agent", {}).update(old.get("agent", {}))
        for fmu in out["fmu"]:
            fmu.setdefault("parameters", {}).update(old.get("fmu_parameters", {}))
    return out


def has_gravity(document: dict, source: Path) -> bool:
    from cosim.fmi.model_description import read_model_description

    for fmu in document["fmu"]:
        path = Path(fmu["path"])
        description = read_model_description(path if path.is_absolute() else source.parent / path)
        if any(v.name == "gravity" for v in description.modelVariables):
            return True
    return False


def run(args: argparse.Namespace) -> None:
    source = args.experiment.resolve()
    document = tomllib.loads(source.read_text())
    configs = configurations(has_gravity(document, source))
    wanted = args.configs.split(",") if args.configs else list(configs)
    unknown = set(wanted) - set(configs)
    if unknown:
        sys.exit(f"unknown configurations {sorted(unknown)}; this case has {list(configs)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in wanted:
        if name == "all" and args.all_from:
            (args.out / "all.json").write_text(json.dumps({"from": str(args.all_from.resolve())}))
            continue
        folder = args.out / name
        folder.mkdir(exist_ok=True)
        experiment = folder / "experiment.toml"
        experiment.write_text(tomli_w.dumps(variant(document, source, configs[name], args.fmu_dir, configs["all"])))
        command = [sys.executable, "-m", "cosim.cli", "sweep", str(experiment), "--seeds", args.seeds]
        command += ["--agents", args.agents, "--batch-size", str(args.batch_size), "--out", str(folder / "sweep")]
        command += ["--no-progress"]
        start = time.monotonic()
        if subprocess.run(command).returncode != 0:
            sys.exit(f"{name}: the sweep failed (its message is above); the configurations done so far are kept")
        print(f"{name}: {time.monotonic() - start:.0f} s wall", flush=True)


def _sweep_of(out: Path, name: str) -> Path | None:
    if (out / name / "sweep").is_dir():
        return out / name / "sweep"
    if (out / f"{name}.json").exists():
        return Path(json.loads((out / f"{name}.json").read_text())["from"])
    return None


def per_seed_scores(sweep: Path, seeds: int | None) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """The AIF agent's per-seed J and J_H (whole active phase, last 100), for its first ``seeds`` seeds."""
    results = Results(sweep)
    spec = case_metrics.MetricSpec.from_experiment(results.experiment)
    names = results.experiment.context_names
    actions = [a.name for a in results.experiment.action]
    run = case_metrics.trajectories(results.step_log(), "aif", spec, len(names), actions)
    values = case_metrics.scores(run)
    purity = case_metrics.cluster_purity(run)
    if purity is not None:
        values["purity"] = purity
    keep = slice(None) if seeds is None else slice(0, seeds)
    return run.seeds[keep], {k: v[keep] for k, v in values.items()}, spec.score_name


def _paired(a: np.ndarray, b: np.ndarray) -> dict:
    difference = a - b
    mean, lo, hi = case_metrics.confidence_interval(difference)
    return {"difference": mean, "ci95": [lo, hi], "p": float(stats.ttest_rel(a, b).pvalue)}


def table(args: argparse.Namespace) -> None:
    print(tabulate(args.out))


def tabulate(out: Path) -> str:
    """The ablation's Markdown table (also written to OUT/ablation.md, with OUT/ablation.json)."""
    found = {}
    for name in ("none", "gravity", "spm", "sampling", "all"):
        sweep = _sweep_of(out, name)
        if sweep is not None and (sweep / "sweep.json").exists():
            found[name] = per_seed_scores(sweep, None)
    if not found:
        sys.exit(f"{out}: no ablation sweeps")
    common = set.intersection(*(set(seeds.tolist()) for seeds, _, _ in found.values()))
    rows: dict[str, dict] = {}
    score_name = next(iter(found.values()))[2]
    for name, (seeds, values, _) in found.items():
        mask = np.isin(seeds, sorted(common))
        rows[name] = {metric: v[mask] for metric, v in values.items()}
    report = _report(rows, score_name, len(common))
    (out / "ablation.json").write_text(json.dumps(report, indent=2))
    markdown = _markdown(report)
    (out / "ablation.md").write_text(markdown)
    return markdown


def _report(rows: dict[str, dict], score_name: str, n_seeds: int) -> dict:
    metrics = [m for m in ("score", "score_final", "J_H", "J_H_final", "purity") if all(m in r for r in rows.values())]
    out: dict = {"score_name": score_name, "seeds": n_seeds, "metrics": metrics, "configurations": {}}
    for name, values in rows.items():
        entry = {}
        for metric in metrics:
            mean, lo, hi = case_metrics.confidence_interval(values[metric])
            entry[metric] = {"mean": mean, "ci95": [lo, hi]}
            for reference in ("none", "all"):
                if reference in rows and reference != name:
                    entry[metric][f"vs_{reference}"] = _paired(values[metric], rows[reference][metric])
        out["configurations"][name] = entry
    return out


def _markdown(report: dict) -> str:
    label = {"score": report["score_name"], "score_final": f"{report['score_name']} last 100"}
    label.update({"J_H": "J_H", "J_H_final": "J_H last 100", "purity": "cluster purity"})
    header = "| configuration | " + " | ".join(label[m] for m in report["metrics"]) + " |"
    lines = [
        f"AIF agent, {report['seeds']} paired seeds; mean [95 % CI]; "
        "below it, the paired difference to `none` (p, paired t):",
        "",
        header,
        "|" + " --- |" * (len(report["metrics"]) + 1),
    ]
    for name, entry in report["configurations"].items():
        cells = []
        for metric in report["metrics"]:
            e = entry[metric]
            cell = f"{e['mean']:.3f} [{e['ci95'][0]:.3f}, {e['ci95'][1]:.3f}]"
            if "vs_none" in e:
                d = e["vs_none"]
                cell += f"<br>{d['difference']:+.3f} (p {d['p']:.2g})"
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="sweep the configurations")
    run_parser.add_argument("experiment", type=Path)
    run_parser.add_argument("--seeds", default="40")
    run_parser.add_argument("--out", type=Path, required=True)
    run_parser.add_argument("--configs", default=None, help="comma-separated, default every configuration")
    run_parser.add_argument("--all-from", type=Path, default=None, help="a sweep that ran today's defaults")
    run_parser.add_argument("--fmu-dir", type=Path, default=None, help="take the FMUs from here")
    run_parser.add_argument("--agents", default="aif")
    run_parser.add_argument("--batch-size", type=int, default=20)
    table_parser = commands.add_parser("table", help="tabulate the configurations' sweeps")
    table_parser.add_argument("out", type=Path)
    args = parser.parse_args()
    run(args) if args.command == "run" else table(args)


if __name__ == "__main__":
    main()
