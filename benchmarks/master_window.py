"""CPU per seed and window of the master's FMU path: the inputs written, the window stepped and read.

Run by hand (not a test), with the FMUs built (`make fmus`):

    .venv/bin/python -m benchmarks.master_window [EXPERIMENT] [--seeds 32] [--windows 1000]

For the experiment's FMUs in this process (as cogmech's own FMUs run), ``--seeds`` seeds
in lockstep, random levels each window as in pre-learning: the hidden contexts advanced,
the inputs assigned, ``SeedBatch.record_windows`` (change-only writes, doStep, the sensor
reading, the finiteness check). The noise, the agent and the step log are not in it. Prints
the CPU microseconds per seed-window (``time.process_time``) and the share inside the
FMUs' own code (their wall time, as the run's summary counts it).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cosim.master.prepare import prepare
from cosim.master.scenario import Scenario
from cosim.master.seed_batch import SeedBatch
from cosim.master.seeding import SeedStreams, random_levels

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("experiment", nargs="?", type=Path, default=REPO / "examples" / "pinball_beam.toml")
    parser.add_argument("--seeds", type=int, default=32)
    parser.add_argument("--windows", type=int, default=1000)
    args = parser.parse_args()
    experiment, bindings = prepare(args.experiment)
    streams = [SeedStreams.from_seed(seed) for seed in range(args.seeds)]
    scenario = Scenario(bindings, experiment.context, streams)
    n_levels = [len(action.levels) for action in bindings.actions]
    actions = [random_levels(streams, n_levels) for _ in range(args.windows + 1)]
    batch = SeedBatch(bindings, list(range(args.seeds)), separate_processes=False)
    try:
        batch.start(scenario.inputs(bindings, actions[0]))
        batch.record_windows(scenario.inputs(bindings, actions[0]))  # the first window is read sample by sample
        inside = batch.fmu_seconds
        start = time.process_time()
        for t in range(1, args.windows + 1):
            scenario.advance()
            batch.record_windows(scenario.inputs(bindings, actions[t]))
        cpu = time.process_time() - start
        inside = batch.fmu_seconds - inside
    finally:
        batch.close()
    per = 1e6 / (args.seeds * args.windows)
    print(
        f"{args.experiment.name}: {args.seeds} seeds x {args.windows} windows: {cpu * per:.1f} us CPU per "
        f"seed-window, of which inside the FMUs {inside * per:.1f} us (wall)"
    )


if __name__ == "__main__":
    main()
