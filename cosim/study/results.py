"""Read a run directory: the step log as a pandas DataFrame, the summary, the snapshots."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from cosim.master.step_log import PART_PATTERN


def read_step_log(run_dir: str | Path):
    """Every row written so far (whole part files only), sorted by seed and step."""
    import pandas as pd
    import pyarrow.parquet as pq

    steps = Path(run_dir) / "steps"
    parts = sorted(steps.glob(PART_PATTERN.replace("{:06d}", "*")))
    if not parts:
        raise FileNotFoundError(f"{steps}: no step-log parts (is {run_dir} a run directory?)")
    frames = [pq.read_table(part).to_pandas() for part in parts]
    log = pd.concat(frames, ignore_index=True)
    return log.sort_values(["seed", "step"], kind="stable").reset_index(drop=True)


def windows(log, run_dir: str | Path) -> np.ndarray:
    """The noisy windows of the rows of ``log``, as an array ``(rows, N_l, N_s)``."""
    experiment = read_experiment(run_dir)
    shape = (experiment["window"]["samples"], len(experiment["sensor"]))
    return np.stack([np.asarray(w, dtype=float).reshape(shape) for w in log["window"]])


def read_summary(run_dir: str | Path) -> dict:
    return json.loads((Path(run_dir) / "summary.json").read_text())


def read_experiment(run_dir: str | Path) -> dict:
    """The resolved experiment the run used (absolute paths, defaults filled in)."""
    return tomllib.loads((Path(run_dir) / "experiment.toml").read_text())


def read_snapshots(run_dir: str | Path) -> dict[int, dict[str, np.ndarray]]:
    """Observation-model snapshots by step."""
    snapshots = {}
    for path in sorted((Path(run_dir) / "snapshots").glob("step_*.npz")):
        with np.load(path) as data:
            snapshots[int(path.stem.split("_")[1])] = {key: data[key] for key in data.files}
    return snapshots
