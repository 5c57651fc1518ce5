"""Read a run directory (step log, summary, experiment, snapshots) or a sweep of them (``Results``)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.experiment.loader import parse_experiment
from cosim.experiment.schema import Experiment
from cosim.master.run_directory import resolved_experiment
from cosim.master.step_log import PART_PATTERN
from cosim.policy.registry import POLICY_NAMES
from cosim.study import sweep_layout
from cosim.study.sweep_dataset import read_sweep, sweep_columns

if TYPE_CHECKING:
    import pandas as pd

SUMMARY_KEYS = ("status", "policy", "seeds", "steps")  # what every run's summary.json holds


def read_step_log(run_dir: str | Path) -> pd.DataFrame:
    """Every row written so far (whole part files only), sorted by seed and step."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    steps = Path(run_dir) / "steps"
    parts = sorted(steps.glob(PART_PATTERN.replace("{:06d}", "*")))
    if not parts:
        raise FileNotFoundError(f"{steps}: no step-log parts (is {run_dir} a run directory?)")
    frames = []
    for part in parts:
        try:
            frames.append(pq.read_table(part).to_pandas())
        except (pa.ArrowException, OSError) as error:
            raise ValueError(f"{part}: not a whole step-log part ({error})") from None
    log = pd.concat(frames, ignore_index=True)
    return log.sort_values(["seed", "step"], kind="stable").reset_index(drop=True)


def windows(log: pd.DataFrame, run_dir: str | Path) -> np.ndarray:
    """The noisy windows of the rows of ``log``, as an array ``(rows, N_l, N_s)``."""
    experiment = read_experiment(run_dir)
    shape = (experiment.window.samples, len(experiment.sensor))
    return np.stack([np.asarray(w, dtype=float).reshape(shape) for w in log["window"]])


def read_summary(run_dir: str | Path) -> dict:
    """The run's summary; a run that says "running" but whose process is gone says "died".

    A file that is not a run's summary (truncated, edited, ``{}``) is a ValueError naming it.
    """
    path = Path(run_dir) / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except ValueError as error:
        raise ValueError(f"{path}: not a run's summary ({error})") from None
    missing = [key for key in SUMMARY_KEYS if not isinstance(summary, dict) or key not in summary]
    if missing:
        raise ValueError(f"{path}: not a run's summary (no {', '.join(missing)})")
    if summary["status"] == "running" and not _alive(summary.get("pid"), summary.get("host")):
        summary["status"] = "died"
    return summary


def _alive(pid: int | None, host: str | None) -> bool:
    """Whether the process is alive; one on another host (or unnamed) is taken to be."""
    import os
    import socket

    if pid is None or host != socket.gethostname():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def read_experiment(run_dir: str | Path) -> Experiment:
    """The resolved experiment the run used (absolute paths, defaults filled in), parsed."""
    path = resolved_experiment(run_dir)
    try:
        document = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not a TOML file ({error})") from None
    return parse_experiment(document, str(path))


def read_snapshots(run_dir: str | Path) -> dict[int, dict[str, np.ndarray]]:
    """Observation-model snapshots by step."""
    snapshots = {}
    for path in sorted((Path(run_dir) / "snapshots").glob("step_*.npz")):
        with np.load(path) as data:
            snapshots[int(path.stem.split("_")[1])] = {key: data[key] for key in data.files}
    return snapshots


class Results:
    """A sweep directory or a run directory, seen the same way: run directories per agent.

    ``agents`` are in the registry's order; ``experiment`` is the first run's, parsed.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if sweep_layout.is_sweep(self.path):
            self.sweep = json.loads(sweep_layout.record_path(self.path).read_text())
            self.run_dirs: dict[str, list[Path]] = {}
            for task in self.sweep["tasks"]:
                agent, index = task["agent"], task["index"]
                if sweep_layout.partition(self.path, agent, index).is_dir():  # published: the batch is whole
                    self.run_dirs.setdefault(agent, []).append(sweep_layout.run_dir(self.path, agent, index))
        elif (self.path / "summary.json").exists():
            self.sweep = None
            self.run_dirs = {read_summary(self.path)["policy"]: [self.path]}
        else:
            raise FileNotFoundError(
                f"{self.path} is neither a sweep directory (sweep.json) nor a run directory (summary.json)"
            )
        if not self.run_dirs:
            raise FileNotFoundError(f"{self.path}: no finished batches yet")
        self.agents = [a for a in POLICY_NAMES if a in self.run_dirs] + sorted(set(self.run_dirs) - set(POLICY_NAMES))
        self.experiment = read_experiment(self.run_dirs[self.agents[0]][0])

    def step_log(self, columns: list[str] | None = None, seed: int | None = None) -> pd.DataFrame:
        import pyarrow.dataset as ds

        if self.sweep is not None:
            return read_sweep(self.path, columns=columns, filters=None if seed is None else ds.field("seed") == seed)
        log = read_step_log(self.path)
        log["agent"] = self.agents[0]
        if seed is not None:
            log = log[log["seed"] == seed]
        return log if columns is None else log[[c for c in columns if c in log.columns]]

    def available_columns(self) -> list[str]:
        if self.sweep is not None:
            return sweep_columns(self.path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        schemas = []
        for part in sorted((self.path / "steps").glob("*.parquet")):
            try:
                schemas.append(pq.read_schema(part))
            except (pa.ArrowException, OSError) as error:
                raise ValueError(f"{part}: not a whole step-log part ({error})") from None
        return list(pa.unify_schemas(schemas).names) + ["agent"]

    def summaries(self) -> dict[str, list[dict]]:
        return {agent: [read_summary(d) for d in dirs] for agent, dirs in self.run_dirs.items()}
