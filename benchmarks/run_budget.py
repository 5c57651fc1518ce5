"""Where the CPU of one `cogmech run` goes, part by part: imports, the agent's build, its fit
on the pre-learning windows, act(), the FMUs and the master, the step log.

Run by hand (not a test), on the beam example with its FMUs built (`make fmus`):

    .venv/bin/python -m benchmarks.run_budget [--seeds 0-31] [--prelearning 1000] [--active 1000]

The run is the one `cogmech run` makes (``run_experiment``, in this process, set up as the CLI
sets up its process: ``cosim.master.process_memory.run_process``); the parts are
timed by wrapping the functions that do them, in CPU seconds of the whole process
(``time.process_time``, so a part's count includes what JAX's and BLAS's threads do while it
runs; NumPy's import, which the example's copy needs first, is not among the "imports").
``benchmarks.paper_style_baseline`` compares whole runs against the paper-style
pipeline; this says which parts such a ratio is made of, and what it could be at best if a
part cost nothing.
"""

from __future__ import annotations

import argparse
import functools
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.paper_style_baseline import experiment_copy, parse_seeds  # the same copy of the example

cpu: dict[str, list[float]] = {}  # part -> [calls, CPU seconds]


def timed(owner, name: str, part: str) -> None:
    """Count the CPU of every call of ``owner.name`` to ``part`` (outermost calls only)."""
    function = getattr(owner, name)

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        start = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            entry = cpu.setdefault(part, [0, 0.0])
            entry[0] += 1
            entry[1] += time.process_time() - start

    setattr(owner, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0-31")
    parser.add_argument("--prelearning", type=int, default=1000)
    parser.add_argument("--active", type=int, default=1000)
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)

    from cosim.master.process_memory import run_process

    with run_process():  # as `cogmech run` sets its process up: small pages, the collector paused
        start = time.process_time()
        import agent.policy
        import cosim.master.run
        from agent import clustering, reservoir, signal_norm, standardizer
        from cosim.master import seed_batch, step_log

        cpu["imports (agent, master)"] = [1, time.process_time() - start]
        policy = agent.policy.ActiveInferencePolicy
        timed(policy, "__init__", "agent build (pymdp)")
        timed(standardizer.ChannelStandardizer, "fit", "fit: standardiser")
        timed(reservoir.EchoStateReservoir, "fit", "fit: reservoir draw")
        timed(policy, "prelearning_features", "fit: reservoir features")
        timed(clustering.ContextClusters, "fit", "fit: k-means (scikit-learn)")
        timed(clustering.ContextClusters, "predict", "fit: clusters, levels, device copy")
        timed(signal_norm.SignalNormLevels, "fit", "fit: clusters, levels, device copy")
        timed(policy, "device_reservoir", "fit: clusters, levels, device copy")
        timed(policy, "act", "act()")
        timed(seed_batch.SeedBatch, "record_windows", "FMU windows (FMI calls and their master code)")
        timed(step_log.StepLog, "flush", "step log (Parquet parts)")

        with tempfile.TemporaryDirectory() as scratch_name:
            scratch = Path(scratch_name)
            experiment = experiment_copy(scratch, args.prelearning, args.active)
            start = time.process_time()
            run_dir = cosim.master.run.run_experiment(experiment, seeds, out=scratch / "run")
            in_run = time.process_time() - start
            fmu_wall = json.loads((run_dir / "summary.json").read_text()).get("fmu_seconds")
    usage = resource.getrusage(resource.RUSAGE_SELF)
    total = usage.ru_utime + usage.ru_stime
    imports = cpu["imports (agent, master)"][1]
    fit = sum(seconds for part, (_, seconds) in cpu.items() if part.startswith("fit: "))
    inside_run = sum(seconds for _, seconds in cpu.values()) - imports
    cpu["the rest of the run (noise, contexts, actions, rows)"] = [1, in_run - inside_run]
    cpu["interpreter start, CLI"] = [1, total - in_run - imports]
    load = Path("/proc/loadavg").read_text().split()[0]
    interactions = len(seeds) * (args.prelearning + args.active)
    print(f"{len(seeds)} seeds x ({args.prelearning} + {args.active}) interactions, load {load}: CPU {total:.2f} s, "
          f"{1e3 * total / interactions:.3f} ms per seed-interaction")  # fmt: skip
    width = max(len(p) for p in cpu)
    for part, (calls, seconds) in cpu.items():
        print(f"  {part:{width}s} {seconds:7.2f} s  {100 * seconds / total:5.1f} %  ({calls} calls)")
    print(f"  {'fit, all parts':{width}s} {fit:7.2f} s  {100 * fit / total:5.1f} %")
    if fmu_wall is not None:
        print(f"  of the FMU windows, inside the FMUs' own code (wall): {fmu_wall:.2f} s")


if __name__ == "__main__":
    sys.exit(main())
