"""`cogmech demo`: the main job, the Pinball-beam case with the AIF agent for one seed.

`make demo` builds the FMUs first and then calls this: it prints the FMUs' validation
summary, runs ``examples/pinball_beam.toml`` (1000 pre-learning + 1000 active
interactions) through the beam FMU, writes the run directory with the perception-action
figure and a short summary, and prints where they are.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]  # cosim/cli/demo.py -> the repository
DEFAULT_EXPERIMENT = REPO / "examples" / "pinball_beam.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--fmu-dir",
        default=str(REPO / "build" / "fmus"),
        help="where `cogmech build` put the FMUs (default: build/fmus)",
    )
    parser.add_argument(
        "--experiment", default=str(DEFAULT_EXPERIMENT), help="experiment file (default: examples/pinball_beam.toml)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    parser.add_argument(
        "--out",
        default="runs/demo",
        help="output directory (default runs/demo); a previous demo's is replaced, any other non-empty one refused",
    )


def validation_summary(fmu_dir: Path) -> list[str]:
    lines = []
    for name in ("pinball_beam", "portal_frame"):
        path = fmu_dir / f"{name}.validation.json"
        if not path.exists():
            lines.append(f"{name}: no validation report at {path} (run `cogmech build`)")
            continue
        report = json.loads(path.read_text())
        error = report["max_relative_error"]
        errors = ", ".join(f"{k} {v:.2%}" for k, v in error.items()) if isinstance(error, dict) else f"{error:.2%}"
        lines.append(
            f"{name}.fmu: {report['dofs']} DOFs -> {report['modes']} modes; max ROM-vs-FOM error {errors} "
            f"(tolerance {report['tolerance']:.1%}): {'passed' if report['passed'] else 'FAILED'}; "
            f"built in {report['build_seconds']['total']:.1f} s"
        )
    return lines


def claim(out: Path) -> str | None:
    """Make ``out`` the demo's: new, empty or a previous demo's (whose outputs are removed).

    Returns why not, for anything else: a user's directory is never emptied.
    """
    import shutil

    from cosim.master.run_directory import DEMO_MARKER, foreign_output

    refusal = foreign_output(out, DEMO_MARKER, "demo")
    if refusal:
        return refusal
    for name in ("run", "report"):  # a previous demo's outputs, replaced
        if (out / name).is_dir():
            shutil.rmtree(out / name)
    out.mkdir(parents=True, exist_ok=True)
    (out / DEMO_MARKER).write_text("a cogmech demo's output directory; `cogmech demo --out` replaces it\n")
    return None


def run(args: argparse.Namespace) -> int:
    import math
    import time
    import tomllib

    import tomli_w

    from cosim.master.process_memory import run_process
    from cosim.master.run import run_experiment
    from cosim.study.report import build_report
    from cosim.study.results import read_summary

    out = Path(args.out)
    refusal = claim(out)
    if refusal:
        print(f"cogmech demo: {refusal}", file=sys.stderr)
        return 2
    fmu_dir = Path(args.fmu_dir).resolve()
    print("\n".join(validation_summary(fmu_dir)))
    experiment_path = Path(args.experiment)
    document = tomllib.loads(experiment_path.read_text())
    for entry in document["fmu"]:  # point the experiment at the FMUs this demo was given
        entry["path"] = str(fmu_dir / Path(entry["path"]).name)
    source = out / experiment_path.name
    if source.exists() and source.resolve() == experiment_path.resolve():  # never over its input
        source = out / f"{experiment_path.stem}.demo.toml"
    source.write_text(tomli_w.dumps(document))
    print(f"running {experiment_path.name} (policy {document.get('policy', 'random')}, seed {args.seed}) ...")
    started = time.perf_counter()
    with run_process():  # small pages; the collector paused while the run sets up (docs/performance.md)
        run_dir = run_experiment(source, [args.seed], out=out / "run", progress=sys.stderr.isatty())
    summary = read_summary(run_dir)
    report_dir = build_report(run_dir, out / "report")
    report = json.loads((report_dir / "report.json").read_text())
    scores = report["agents"][summary["policy"]]
    score = report["score"]
    print(
        f"{summary['steps']} interactions in {time.perf_counter() - started:.0f} s "
        f"({summary['fmu_seconds']:.1f} s inside the FMU, {summary['policy_seconds']:.1f} s in the agent)"
    )
    print(
        f"{score} = {scores[score]['mean']:.2f} (last 100 steps {scores[score + '_final']['mean']:.2f}), "
        f"contextual cross-entropy J_H = {scores['J_H']['mean']:.3f} nats "
        f"(uniform belief: {math.log(len(document['context']['values'])):.3f})"
    )
    print(f"run directory: {run_dir}")
    print(f"perception-action figure: {report_dir / report['figures'].get('perception_action', '')}")
    print(f"summary: {report_dir / 'report.md'}")
    return 0 if summary["status"] == "complete" else 1
