"""A run that was stopped, killed or died, continued to the end of its schedule.

The run is deterministic given its seeds, so it is run again from the start: every
interaction already in the log is replayed and checked against it, value for value, and
not written again; from the first interaction the log lacks, rows are appended as in any
run. The log it ends with equals, row for row, the log of a run never stopped. This needs
nothing from the FMUs (no state serialization) or the policy; it costs the replayed
interactions' time once more.
"""

from __future__ import annotations

import json
from pathlib import Path

from cosim.master.prepare import prepare
from cosim.master.run import Run
from cosim.master.run_lock import RunLock
from cosim.master.step_log import PART_PATTERN


class NothingToResume(ValueError):
    """The directory holds no run to resume, or one that completed."""


def resume_run(run_dir: str | Path, progress: bool = False, separate_processes: bool | None = None) -> Path:
    """Continue the run in ``run_dir`` (interrupted, died or stopped by an error); return it."""
    run_dir = Path(run_dir)
    if not (run_dir / "summary.json").exists() or not (run_dir / "experiment.toml").exists():
        raise NothingToResume(f"{run_dir}: not a run directory (no summary.json and experiment.toml)")
    with RunLock(run_dir):  # a run still alive holds it: refused here
        summary = json.loads((run_dir / "summary.json").read_text())
        if summary["status"] in ("complete", "failed"):
            raise NothingToResume(f"{run_dir}: the run is {summary['status']}; there is nothing to resume")
        experiment, bindings = prepare(run_dir / "experiment.toml", summary["policy"])
        run = Run(experiment, bindings, summary["seeds"], run_dir, progress, separate_processes)
        run.recorder.replay(_logged_rows(run_dir / "steps"))
        return run.execute()


def _logged_rows(steps: Path) -> dict[tuple[int, int], dict]:
    import pyarrow.parquet as pq

    rows = {}
    for part in sorted(steps.glob(PART_PATTERN.replace("{:06d}", "*"))):
        for row in pq.read_table(part).to_pylist():
            rows[(row["seed"], row["step"])] = row
    return rows
