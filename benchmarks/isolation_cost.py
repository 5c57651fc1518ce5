"""What running the FMUs in worker processes costs per interaction, beam and frame.

Each case runs the random policy for a batch of seeds (so that the time is the master's
and the FMUs'), once with every FMU in the master's process and once with one worker
process per seed (``--processes always``), interleaved, three times; it prints the
median wall time per seed-interaction and the ratio.

    .venv/bin/python -m benchmarks.isolation_cost [--seeds 8] [--steps 300]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import tomllib
from pathlib import Path

import tomli_w

from cosim.master.run import run_experiment

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def shortened(name: str, steps: int, directory: Path) -> Path:
    document = tomllib.loads((EXAMPLES / name).read_text())
    for entry in document["fmu"]:
        entry["path"] = str((EXAMPLES / entry["path"]).resolve())
    document["policy"] = "random"
    document["schedule"] = {"prelearning": steps, "active": 0}
    document.setdefault("results", {})["windows"] = False
    path = directory / name
    path.write_text(tomli_w.dumps(document))
    return path


def seconds_per_interaction(path: Path, seeds: int, steps: int, workers: bool, out: Path) -> float:
    started = time.perf_counter()
    run_experiment(path, list(range(seeds)), out=out, separate_processes=workers)
    return (time.perf_counter() - started) / (seeds * steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        for case in ("pinball_beam.toml", "portal_frame.toml"):
            path = shortened(case, args.steps, scratch)
            times: dict[bool, list[float]] = {False: [], True: []}
            for k in range(args.repeats):
                for workers in (False, True):
                    out = scratch / f"{case}-{workers}-{k}"
                    times[workers].append(seconds_per_interaction(path, args.seeds, args.steps, workers, out))
            local, isolated = (statistics.median(times[w]) * 1e3 for w in (False, True))
            print(
                f"{case}: {local:.3f} ms per seed-interaction in process, {isolated:.3f} ms in workers "
                f"(+{isolated - local:.3f} ms, x{isolated / local:.2f}); {args.seeds} seeds x {args.steps} "
                f"interactions, median of {args.repeats}"
            )


if __name__ == "__main__":
    main()
