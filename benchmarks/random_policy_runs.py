"""How long the master takes to drive the project FMUs with the random policy, and where the time goes.

For the Pinball beam and the portal frame (tests/experiments/*_random.toml, 50 pre-learning
+ 50 active interactions), runs a batch of 8 seeds through ``cogmech run`` (in a fresh
process each time, as a user would) several times and reports the medians of the wall
time, the time inside FMI calls, in the policy, in step-log writing and in the master
itself (everything else: FMI wrappers, noise, context, bookkeeping). The FMUs must exist:
``make fmus`` (or ``cogmech build beam|frame --out build/fmus``).

    .venv/bin/python -m benchmarks.random_policy_runs [--repeats 5] [--seeds 0-7] [--out DIR]

Timings on a shared machine are noisy; read the medians and the spread.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASES = {
    "pinball_beam": REPO / "tests" / "experiments" / "pinball_beam_random.toml",
    "portal_frame": REPO / "tests" / "experiments" / "portal_frame_random.toml",
}
KEYS = ("wall_seconds", "fmu_seconds", "policy_seconds", "log_seconds", "master_seconds")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seeds", default="0-7")
    parser.add_argument("--out", default=None, help="keep the run directories here (default: a temporary one)")
    args = parser.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="cogmech-bench-"))
    report = {}
    for case, experiment in CASES.items():
        if not (REPO / "build" / "fmus" / f"{case}.fmu").exists():
            print(f"{case}: build/fmus/{case}.fmu is missing; run `make fmus` first", file=sys.stderr)
            return 2
        samples = {key: [] for key in KEYS}
        process_seconds = []
        for repeat in range(args.repeats):
            run_dir = out / f"{case}-{repeat}"
            start = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "cosim.cli",
                    "run",
                    str(experiment),
                    "--seeds",
                    args.seeds,
                    "--out",
                    str(run_dir),
                    "--no-progress",
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            process_seconds.append(time.perf_counter() - start)
            summary = json.loads((run_dir / "summary.json").read_text())
            for key in KEYS:
                samples[key].append(summary[key])
        interactions, seeds = summary["steps"], len(summary["seeds"])
        report[case] = {
            "interactions": interactions,
            "seeds": seeds,
            "process_seconds_median": statistics.median(process_seconds),
            **{f"{key}_median": statistics.median(values) for key, values in samples.items()},
            **{f"{key}_range": [min(values), max(values)] for key, values in samples.items()},
        }
        r = report[case]
        print(
            f"{case}: {interactions} interactions x {seeds} seeds, median of {args.repeats}: "
            f"wall {r['wall_seconds_median']:.2f} s (process {r['process_seconds_median']:.2f} s incl. start-up), "
            f"inside FMUs {r['fmu_seconds_median']:.2f} s, master {r['master_seconds_median']:.2f} s "
            f"(of which step log {r['log_seconds_median']:.2f} s), policy {r['policy_seconds_median']:.3f} s"
        )
    (out / "benchmark.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"details: {out / 'benchmark.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
