"""A run directory as a script reads it: status, reason, step log, and per seed the samples in FMPy's shape."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.experiment.schema import Experiment
from cosim.study.results import read_experiment, read_step_log, read_summary

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa


class RunFailed(RuntimeError):
    """A run that did not complete, or in which seeds failed; ``result`` is its :class:`RunResult`."""

    def __init__(self, result: RunResult):
        super().__init__(result.reason())
        self.result = result


@dataclass(frozen=True)
class RunResult:
    """A run directory, read: ``status`` and ``summary`` as ``summary.json`` says, the step log on demand."""

    run_dir: Path
    summary: dict = field(repr=False)

    @classmethod
    def open(cls, run_dir: str | Path) -> RunResult:
        """The result of a run made earlier (by ``cogmech run``, a sweep or a script)."""
        return cls(Path(run_dir), read_summary(run_dir))

    @property
    def status(self) -> str:
        """``complete``, ``failed`` (every seed failed), ``interrupted``, ``error``, ``running`` or ``died``."""
        return self.summary["status"]

    @property
    def seeds(self) -> list[int]:
        return list(self.summary["seeds"])

    @property
    def failures(self) -> list[dict]:
        """One record per failed seed: seed, step, error, FMU, instance, FMI call, simulation time, FMU log."""
        return list(self.summary.get("failures", []))

    @property
    def ok(self) -> bool:
        """The run completed and no seed failed (``cogmech run``'s exit status 0)."""
        return self.status == "complete" and not self.failures

    def reason(self) -> str:
        """One line per problem: the run's status and each failed seed's error."""
        lines = [
            f"{self.run_dir}: run {self.status}" + (f" ({self.summary['error']})" if "error" in self.summary else "")
        ]
        lines += [f"  seed {f['seed']} failed at step {f['step']}: {f['error']}" for f in self.failures]
        return "\n".join(lines)

    def raise_for_status(self) -> RunResult:
        """Raise :class:`RunFailed` unless the run completed with every seed; return the result otherwise."""
        if not self.ok:
            raise RunFailed(self)
        return self

    @cached_property
    def experiment(self) -> Experiment:
        """The experiment as the run resolved it (absolute paths, every default filled in)."""
        return read_experiment(self.run_dir)

    @property
    def sensors(self) -> list[str]:
        """The sensors' names, in the windows' column order."""
        return [sensor.name for sensor in self.experiment.sensor]

    @property
    def units(self) -> dict[str, str | None]:
        """Each sensor's unit as its FMU declares it (None: none declared, or a run made before units were stored)."""
        stored = {s["name"]: s["unit"] for s in self.summary.get("sensors", [])}
        return {name: stored.get(name) for name in self.sensors}

    @property
    def steps_dir(self) -> Path:
        """The step log's Parquet parts (``part-*.parquet``), for pyarrow, DuckDB or polars."""
        return self.run_dir / "steps"

    def step_log(self) -> pd.DataFrame:
        """Every row of the step log, sorted by seed and step (docs/experiment.md lists the columns)."""
        return read_step_log(self.run_dir)

    def arrow(self) -> pa.Table:
        """The step log as one pyarrow Table, in the parts' order."""
        import pyarrow.dataset as ds

        return ds.dataset(self.steps_dir, format="parquet").to_table()

    def samples(self, seed: int, noisy: bool = False) -> np.ndarray:
        """Seed ``seed``'s sensors sample by sample, as FMPy's ``simulate_fmu`` returns a result.

        A structured array, one record per sample of every window in step order: ``time``
        (s, simulation time at the end of the sample's communication step) and one float
        field per sensor, named as the sensor. Noise-free (the FMUs' own values) by default;
        ``noisy=True`` gives the windows the policy saw. Both need ``[results] windows``.
        """
        column = "window" if noisy else "window_clean"
        log = read_step_log(self.run_dir)
        if column not in log.columns or log[column].isna().any():
            raise ValueError(
                f"{self.run_dir}: the step log has no {column!r} column; run with [results] windows = true "
                "(a run made before noise-free windows were stored has the noisy ones only)"
            )
        rows = log[log["seed"] == seed]
        if rows.empty:
            raise ValueError(f"{self.run_dir}: no rows for seed {seed}; the run's seeds are {self.seeds}")
        samples, step = self.experiment.window.samples, float(self.experiment.window.step or 0.0)
        values = np.stack([np.asarray(w, dtype=float) for w in rows[column]]).reshape(-1, len(self.sensors))
        # a window's sample j ends communication step j of N_l; its last one at the log's ``time``
        before_end = (samples - 1 - np.arange(samples)) * step
        times = (rows["time"].to_numpy()[:, None] - before_end[None, :]).reshape(-1)
        result = np.empty(len(times), dtype=[("time", "f8")] + [(name, "f8") for name in self.sensors])
        result["time"] = times
        for i, name in enumerate(self.sensors):
            result[name] = values[:, i]
        return result
