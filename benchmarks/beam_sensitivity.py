"""Sensitivity of the Pinball-beam results to choices the paper leaves open.

    .venv/bin/python -m benchmarks.beam_sensitivity samples 1 10 30      # N_l, samples per window
    .venv/bin/python -m benchmarks.beam_sensitivity novelty exact spm    # parameter-info-gain formula
    .venv/bin/python -m benchmarks.beam_sensitivity precision 1 4 16     # action precision alpha
    .venv/bin/python -m benchmarks.beam_sensitivity samples 1 30 --seeds 100 --agents aif,utility_learning

Each value gets a copy of examples/pinball_beam.toml with that one setting changed,
written under results/sensitivity/<setting>-<value>/, swept with `cogmech sweep` (the
same seeds for every value and agent, so the comparison is paired), and summarised in a
table of J_E and J_H with 95 % intervals. Nothing else differs between the runs.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import tomli_w

from cosim.study.report import build_report
from cosim.study.sweep import run_sweep

REPO = Path(__file__).resolve().parents[1]
SETTINGS = {
    "samples": lambda doc, value: doc["window"].__setitem__("samples", int(value)),
    "novelty": lambda doc, value: doc["agent"].__setitem__("parameter_info_gain", value),
    "selection": lambda doc, value: doc["agent"].__setitem__("action_selection", value),
    "precision": lambda doc, value: doc["agent"].__setitem__("action_precision", float(value)),
    "slots": lambda doc, value: doc["agent"].__setitem__("context_slots", int(value)),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("setting", choices=sorted(SETTINGS))
    parser.add_argument("values", nargs="+")
    parser.add_argument("--experiment", type=Path, default=REPO / "examples" / "pinball_beam.toml")
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--agents", default="aif,utility_learning")
    parser.add_argument("--batch-size", type=int, default=50)
    parser.add_argument("--out", type=Path, default=REPO / "results" / "sensitivity")
    args = parser.parse_args()
    rows = []
    for value in args.values:
        document = tomllib.loads(args.experiment.read_text())
        for entry in document["fmu"]:
            entry["path"] = str((args.experiment.parent / entry["path"]).resolve())
        SETTINGS[args.setting](document, value)
        case_dir = args.out / f"{args.experiment.stem}-{args.setting}-{value}"
        case_dir.mkdir(parents=True, exist_ok=True)
        experiment = case_dir / "experiment.toml"
        experiment.write_text(tomli_w.dumps(document))
        run_sweep(
            experiment,
            list(range(args.seeds)),
            args.agents.split(","),
            case_dir / "sweep",
            args.batch_size,
            progress=False,
        )
        report = json.loads((build_report(case_dir / "sweep", case_dir / "report") / "report.json").read_text())
        for agent, table in report["agents"].items():
            rows.append(
                (
                    value,
                    agent,
                    table[report["score"]],
                    table["J_H"],
                    report["comparisons"].get("utility_learning", {}).get("score") if agent == "aif" else None,
                )
            )
    print(f"| {args.setting} | agent | J_E | J_H (nats) | AIF vs utility+learning (J_E) |")
    print("| --- | --- | --- | --- | --- |")
    for value, agent, score, entropy, comparison in rows:
        versus = f"{comparison['aif_over_other_minus_1']:+.1%} (p={comparison['p']:.2g})" if comparison else ""
        print(
            f"| {value} | {agent} | {score['mean']:.3f} [{score['ci95'][0]:.3f}, {score['ci95'][1]:.3f}] "
            f"| {entropy['mean']:.3f} [{entropy['ci95'][0]:.3f}, {entropy['ci95'][1]:.3f}] | {versus} |"
        )


if __name__ == "__main__":
    main()
