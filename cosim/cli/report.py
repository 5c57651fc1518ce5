"""`cogmech report RESULTS [--out DIR] [--seed N] [--time]`: figures and tables of a sweep or a run."""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results", help="a sweep directory (cogmech sweep) or a run directory (cogmech run)")
    parser.add_argument("--out", default=None, help="where to write the report (default: RESULTS/report)")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the perception-action panel (default: the first seed of the aif agent)",
    )
    parser.add_argument(
        "--final-steps",
        type=int,
        default=100,
        help="active steps at the end over which the *_final scores average (default 100; a shorter active "
        "phase is averaged whole, and the tables say so)",
    )
    parser.add_argument(
        "--time",
        action="store_true",
        help="time axes in simulation time (s) instead of active interactions",
    )


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cosim.master.run_directory import foreign_output
    from cosim.study.report import build_report

    refusal = foreign_output(Path(args.out), "report.json", "report") if args.out else None
    if refusal:  # a report overwrites report.md and its figures: never in a user's directory
        print(f"cogmech report: {refusal}", file=sys.stderr)
        return 2
    try:
        out = build_report(args.results, args.out, args.seed, args.final_steps, time_axis=args.time)
    except (FileNotFoundError, ValueError) as error:
        print(f"cogmech report: {error}", file=sys.stderr)
        return 2
    print((out / "report.md").read_text())
    print(f"report written to {out}")
    return 0
