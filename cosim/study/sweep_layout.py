"""Where a sweep keeps its files; the sweep writes them and the readers find them here.

Layout of a sweep directory::

    sweep.json                         the plan, and the wall time of each batch
    runs/<agent>/batch-<k>/            run directories (experiment, summary, snapshots)
    steps/agent=<agent>/batch=<k>/     the published step logs (part-NNNNNN.parquet)

The step logs form one Parquet dataset partitioned by agent and batch (hive style), so
pandas, pyarrow and DuckDB read ``steps/`` as a single table.
"""

from __future__ import annotations

from pathlib import Path

RECORD = "sweep.json"
RUNS = "runs"
STEPS = "steps"


def record_path(sweep_dir: str | Path) -> Path:
    return Path(sweep_dir) / RECORD


def is_sweep(path: str | Path) -> bool:
    return record_path(path).exists()


def run_dir(sweep_dir: str | Path, agent: str, index: int) -> Path:
    return Path(sweep_dir) / RUNS / agent / f"batch-{index:04d}"


def partition(sweep_dir: str | Path, agent: str, index: int) -> Path:
    return steps_dir(sweep_dir) / f"agent={agent}" / f"batch={index:04d}"


def steps_dir(sweep_dir: str | Path) -> Path:
    return Path(sweep_dir) / STEPS
