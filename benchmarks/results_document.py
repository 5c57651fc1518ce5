"""Fill docs/results.md with the numbers and figures of the case-study sweeps.

    .venv/bin/python -m benchmarks.results_document results/   # after the four sweeps

For each case whose sweep directory exists under RESULTS (results/pinball_beam, ...),
`cogmech report` is run, its Markdown table replaces the block between
``<!-- generated: CASE -->`` and ``<!-- end: CASE -->`` in docs/results.md, and the
main figures are copied to docs/figures/CASE/. The text around the blocks (the
comparison with the paper) is written by hand and left untouched. Figures that need a
run's windows or its reduction snapshots (the reservoir PCA, A before/after model
reduction) come from single runs under RESULTS/single/CASE, made by

    cogmech run examples/CASE.toml --seeds 0 --out results/single/CASE
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

from cosim.study.report import build_report

REPO = Path(__file__).resolve().parents[1]
CASES = ("pinball_beam", "pinball_beam_reserve_bmr", "pinball_beam_strain", "portal_frame")
FIGURES = (
    "temporal_cross_entropy",
    "temporal_score",
    "violin_cross_entropy",
    "violin_score",
    "a_entropy_context_cluster",
    "a_entropy_signal_norm",
    "perception_action",
    "observation_model_first",
    "observation_model_last",
    "observation_model_reduction",
)
SINGLE_RUN_FIGURES = ("reservoir_space", "observation_model_reduction")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="directory holding one sweep directory per case")
    parser.add_argument("--document", type=Path, default=REPO / "docs" / "results.md")
    args = parser.parse_args()
    document = args.document.read_text()
    for case in CASES:
        sweep = args.results / case
        if not (sweep / "sweep.json").exists():
            print(f"{case}: no sweep at {sweep}, left as it is")
            continue
        out = build_report(sweep, sweep / "report")
        figures_dir = args.document.parent / "figures" / case
        figures_dir.mkdir(parents=True, exist_ok=True)
        report = json.loads((out / "report.json").read_text())
        lines = (out / "report.md").read_text().split("\n")
        table = "\n".join(line for line in lines[1:] if not line.startswith("- `") and line != "Figures:").strip()
        links = []
        for name in FIGURES:
            if name in report["figures"]:
                target = figures_dir / Path(report["figures"][name]).name
                shutil.copy2(out / report["figures"][name], target)
                links.append(f"![{name}](figures/{case}/{target.name})")
        single = args.results / "single" / case
        if (single / "summary.json").exists():
            single_report = json.loads((build_report(single, single / "report") / "report.json").read_text())
            for name in SINGLE_RUN_FIGURES:
                if name in single_report["figures"]:
                    source = single / "report" / single_report["figures"][name]
                    shutil.copy2(source, figures_dir / source.name)
                    links.append(f"![{name} (single run, seed 0)](figures/{case}/{source.name})")
        block = f"<!-- generated: {case} -->\n{table}\n\n" + "\n".join(links) + f"\n<!-- end: {case} -->"
        document = _replace_block(document, case, block, args.document)
        print(f"{case}: {report['seeds']} seeds, report in {out}")
    document = _studies(document, args.results, args.document)
    document = _replace_block(document, "uninformative_slots", _uninformative_slots(args.results), args.document)
    args.document.write_text(document)


def _replace_block(document: str, name: str, block: str, path: Path) -> str:
    pattern = re.compile(rf"<!-- generated: {name} -->.*?<!-- end: {name} -->", re.S)
    if not pattern.search(document):
        raise SystemExit(f"{path}: no <!-- generated: {name} --> ... <!-- end: {name} --> block")
    return pattern.sub(lambda _: block, document)


def _studies(document: str, results: Path, path: Path) -> str:
    """The ablation tables (benchmarks.ablation) and the degree-2 case studies, where they were run."""
    from benchmarks.ablation import tabulate

    for case in ("pinball_beam", "portal_frame"):
        ablation = results / "ablation" / case
        if ablation.is_dir():
            block = f"<!-- generated: ablation_{case} -->\n{tabulate(ablation)}<!-- end: ablation_{case} -->"
            document = _replace_block(document, f"ablation_{case}", block, path)
            print(f"ablation of {case}: from {ablation}")
        degree2 = results / "degree2" / case / "all" / "sweep"
        if (degree2 / "sweep.json").exists():
            out = build_report(degree2, degree2.parent / "report")
            lines = (out / "report.md").read_text().split("\n")
            table = "\n".join(line for line in lines[1:] if not line.startswith("- `") and line != "Figures:").strip()
            block = f"<!-- generated: degree2_{case} -->\n{table}\n<!-- end: degree2_{case} -->"
            document = _replace_block(document, f"degree2_{case}", block, path)
            print(f"degree 2 {case}: from {degree2}")
    return document


# a slot that predicts the lowest signal level with probability above this, on average over
# the mass positions, has learned no position to prefer (docs/results.md, finding 3)
UNINFORMATIVE = 0.8
BEAM_SWEEPS = {
    "3 slots": "pinball_beam",
    "5 slots + BMR": "pinball_beam_reserve_bmr",
    "strain sensors": "pinball_beam_strain",
    "3 slots, degree 2": "degree2/pinball_beam/all/sweep",
}


def _uninformative_slots(results: Path) -> str:
    """Per beam sweep and agent: the seeds whose learned signal-level model (last snapshot) has an
    uninformative slot, and how mixed the doubly-clamped support's reservoir cluster is in them."""
    import warnings

    import numpy as np
    import pyarrow.dataset as ds

    rows = [
        "| sweep | agent | seeds with an uninformative slot | doubly-clamped windows at level 1, with / without "
        "| other supports' share of the doubly-clamped cluster, median with / without |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, case in BEAM_SWEEPS.items():
        for agent in ("aif", "utility_learning"):
            flagged, at_level_1, mixed = [], [], []
            for batch in sorted((results / case / "runs" / agent).glob("batch-*")):
                model = np.load(sorted((batch / "snapshots").glob("step_*.npz"))[-1])["A_signal_norm"]
                with warnings.catch_warnings():  # positions removed by BMR are NaN: left out of the mean
                    warnings.simplefilter("ignore", RuntimeWarning)
                    # p(level 1 | position, slot), averaged over the positions: (seeds, slots)
                    flagged.extend((np.nanmean(model[:, 0], axis=1) > UNINFORMATIVE).any(axis=1))
                columns = ["seed", "phase", "context", "obs_context_cluster", "obs_signal_norm"]
                steps = ds.dataset(batch / "steps", format="parquet").to_table(columns=columns).to_pandas()
                steps = steps[steps.phase == "active"]
                for _, seed_steps in steps.groupby("seed", sort=True):
                    doubly = seed_steps[seed_steps.context == "doubly_clamped"]
                    cluster = seed_steps[seed_steps.obs_context_cluster == doubly.obs_context_cluster.mode()[0]]
                    at_level_1.append(float((doubly.obs_signal_norm == 1).mean()))
                    mixed.append(float((cluster.context != "doubly_clamped").mean()))
            if not flagged:
                continue
            flag = np.array(flagged)
            level_1 = _with_and_without(np.array(at_level_1), flag, np.mean)
            share = _with_and_without(np.array(mixed), flag, np.median)
            rows.append(f"| {label} | {agent} | {int(flag.sum())} of {flag.size} | {level_1} | {share} |")
    return "<!-- generated: uninformative_slots -->\n" + "\n".join(rows) + "\n<!-- end: uninformative_slots -->"


def _with_and_without(values, flag, summary) -> str:
    """``summary`` of the flagged seeds' values / of the others' ('-' where a group is empty)."""
    return " / ".join(f"{summary(values[part]):.2f}" if part.any() else "-" for part in (flag, ~flag))


if __name__ == "__main__":
    main()
