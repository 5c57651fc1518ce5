"""The run loop: a batch of seeds in lockstep, pre-learning then active operation.

Each interaction: the hidden context moves on (except at the first), the actions and the
context are applied through FMU inputs, every seed's FMUs advance one window of ``N_l``
communication steps, the master adds its sensor noise, and the windows go to the policy
(all at once in ``prelearn``, then one window per ``act``), which returns the next
actions. Every seed's step is a row of the step log, with the true context, the actions
(index and FMU value) and what the policy reported.

A seed whose FMU fails stops there: its error goes to the summary, its rows so far stay
in the log, and the policy keeps receiving that seed's last good window so that the
batch keeps its shape (its actions are ignored).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from cosim.experiment.bindings import Assignment, Bindings, bind
from cosim.experiment.schema import Experiment, load_experiment, resolved_document
from cosim.master.hidden_context import HiddenContext
from cosim.master.seed_batch import SeedBatch, SeedFailure
from cosim.master.seeding import SeedStreams, check_seeds
from cosim.master.sensor_noise import add_sensor_noise
from cosim.master.step_log import StepLog
from cosim.policy.protocol import ActionFactor, Policy, PolicySpec
from cosim.policy.registry import make_policy

PolicyFactory = Callable[[str, PolicySpec, list[int]], Policy]
MASTER_COLUMNS = ("seed", "step", "phase", "time", "context", "context_index", "window")


def run_experiment(
    experiment_path: str | Path,
    seeds: list[int],
    policy: str | None = None,
    out: str | Path | None = None,
    progress: bool = False,
    separate_processes: bool | None = None,
    policy_factory: PolicyFactory = make_policy,
    store_windows: bool | None = None,
) -> Path:
    """Run the experiment file for ``seeds``; return the run directory.

    ``out`` defaults to ``runs/<experiment>-<UTC time>`` next to the experiment file;
    ``separate_processes`` forces (or forbids) one worker process per seed, by default
    only FMUs that declare canBeInstantiatedOnlyOncePerProcess get them.
    ``policy_factory(name, spec, seeds)`` builds the policy; the default is the registry
    (``cosim.policy.registry``), a script may pass its own decision maker. ``store_windows``
    overrides the experiment's ``results.windows`` (sweeps leave the windows out).
    """
    experiment_path = Path(experiment_path)
    experiment, _ = load_experiment(experiment_path)
    bindings = bind(experiment, experiment_path)
    experiment.window.step = bindings.step
    if policy:
        experiment.policy = policy
    if store_windows is not None:
        experiment.results.windows = store_windows
    seeds = check_seeds(seeds)
    if out is None:
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        out = experiment_path.parent / "runs" / f"{experiment_path.stem}-{stamp}"
    run_dir = Path(out)
    if (run_dir / "steps").exists() and any((run_dir / "steps").iterdir()):
        raise FileExistsError(f"{run_dir} already holds a step log; choose another --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "experiment.toml").write_text(resolved_document(experiment))
    return Run(experiment, bindings, list(seeds), run_dir, progress, separate_processes, policy_factory).execute()


class Run:
    def __init__(
        self,
        experiment: Experiment,
        bindings: Bindings,
        seeds: list[int],
        run_dir: Path,
        progress: bool,
        separate_processes: bool | None,
        policy_factory: PolicyFactory = make_policy,
    ):
        self.experiment = experiment
        self.bindings = bindings
        self.seeds = seeds
        self.run_dir = run_dir
        self.progress = progress
        self.separate_processes = separate_processes
        self.policy_factory = policy_factory
        self.streams = [SeedStreams.from_seed(seed) for seed in seeds]
        self.n_levels = np.array([len(action.levels) for action in bindings.actions])
        # the columns a policy's report must not overwrite
        self.master_columns = set(MASTER_COLUMNS) | {
            column for a in bindings.actions for column in (f"action_{a.name}", f"action_{a.name}_value")
        }
        self.spec = PolicySpec(
            action_factors=tuple(ActionFactor(a.name, len(a.levels)) for a in bindings.actions),
            sensor_names=tuple(s.name for s in bindings.sensors),
            samples_per_window=bindings.samples,
            settings=experiment.policy_settings(),
        )
        context = experiment.context
        names = [c.name for c in bindings.contexts]
        self.context = HiddenContext(
            len(names),
            context.switching_probability if context else 0.0,
            names.index(context.initial) if context else 0,
            [s.context for s in self.streams],
        )
        self.noise_levels = np.array([s.noise for s in bindings.sensors])
        self.log = StepLog(run_dir / "steps", experiment.results.flush_seconds)
        self.last_good = np.zeros((len(seeds), bindings.samples, len(bindings.sensors)))
        self.policy_seconds = 0.0
        self.step = 0

    # the loop

    def execute(self) -> Path:
        from tqdm import tqdm

        schedule = self.experiment.schedule
        started = time.perf_counter()
        self._write_summary("running", 0.0, None)
        batch = None
        status = "interrupted"
        bar = tqdm(
            total=schedule.prelearning + schedule.active,
            disable=not self.progress,
            unit="step",
            desc=f"{self.experiment.policy} x {len(self.seeds)} seeds",
        )
        try:
            policy = self._timed(self.policy_factory, self.experiment.policy, self.spec, self.seeds)
            batch = SeedBatch(self.bindings, self.seeds, self.separate_processes)
            if schedule.prelearning:
                actions = self._random_actions()
            else:
                actions = self._checked(self._timed(policy.initial_actions))
            self._record_failures(batch.start(self._assignments(actions)), "start")
            if schedule.prelearning:
                self._prelearning(batch, policy, actions, bar)
                actions = self._checked(self._timed(policy.initial_actions))
            self._active(batch, policy, actions, bar)
            status = "complete" if batch.alive.any() else "failed"
        finally:
            bar.close()
            if batch is not None:
                batch.close()
            self.log.close()
            self._write_summary(status, time.perf_counter() - started, batch)
        return self.run_dir

    def _prelearning(self, batch: SeedBatch, policy, actions: np.ndarray, bar) -> None:
        """Random actions chosen by the master; all windows go to ``policy.prelearn`` at the end."""
        count = self.experiment.schedule.prelearning
        windows = np.empty((count, len(self.seeds)) + self.spec.window_shape)
        taken = np.empty((count, len(self.seeds), len(self.n_levels)), dtype=np.int64)
        for t in range(count):
            if t > 0:
                actions = self._random_actions()
            windows[t], alive = self._interact(batch, actions)
            taken[t] = actions
            self._write_rows("prelearning", actions, windows[t], alive, {})
            bar.update()
        self._timed(policy.prelearn, windows, taken)
        self._snapshot(policy)  # the observation model before any active learning

    def _active(self, batch: SeedBatch, policy, actions: np.ndarray, bar) -> None:
        every = self.experiment.results.snapshot_every
        for t in range(self.experiment.schedule.active):
            if not batch.alive.any():
                return  # every seed has failed: nothing left to drive
            window, alive = self._interact(batch, actions)
            next_actions, report = self._timed(policy.act, window, actions)
            self._write_rows("active", actions, window, alive, self._checked_report(report))
            actions = np.where(alive[:, None], self._checked(next_actions), actions)  # dead seeds: ignored
            if every and (t + 1) % every == 0:
                self._snapshot(policy)
            bar.set_postfix(alive=int(batch.alive.sum()), refresh=False)
            bar.update()
        self._snapshot(policy)

    def _interact(self, batch: SeedBatch, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.step > 0:
            self.context.advance()
        alive = batch.alive.copy()
        clean, failures = batch.record_windows(self._assignments(actions))
        self._record_failures(failures, self._phase())
        alive &= batch.alive
        for b in np.flatnonzero(alive):
            self.last_good[b] = add_sensor_noise(clean[b], self.noise_levels, self.streams[b].noise)
        self.step += 1
        return self.last_good.copy(), alive

    def _phase(self) -> str:
        return "prelearning" if self.step < self.experiment.schedule.prelearning else "active"

    # inputs

    def _assignments(self, actions: np.ndarray) -> list[list[Assignment]]:
        per_seed = []
        for b in range(len(self.seeds)):
            chosen = [(a.input, a.levels[int(actions[b, f])]) for f, a in enumerate(self.bindings.actions)]
            per_seed.append(chosen + list(self.bindings.contexts[self.context.current[b]].assignments))
        return per_seed

    def _random_actions(self) -> np.ndarray:
        return np.stack([s.prelearning_actions.integers(0, self.n_levels) for s in self.streams]).astype(np.int64)

    def _checked(self, actions) -> np.ndarray:
        actions = np.asarray(actions)
        expected = (len(self.seeds), len(self.n_levels))
        if actions.shape != expected or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"policy {self.experiment.policy!r} returned actions of shape {actions.shape} and dtype "
                f"{actions.dtype}; expected integer level indices of shape {expected}"
            )
        if np.any(actions < 0) or np.any(actions >= self.n_levels):
            raise ValueError(
                f"policy {self.experiment.policy!r} returned level indices outside 0..n_levels-1 "
                f"(n_levels = {self.n_levels.tolist()}): {actions.tolist()}"
            )
        return actions.astype(np.int64)

    def _checked_report(self, report: dict) -> dict:
        checked = {}
        for key, value in report.items():
            value = np.asarray(value)
            if value.ndim == 0 or value.shape[0] != len(self.seeds):
                raise ValueError(
                    f"policy {self.experiment.policy!r} reported {key!r} with shape {value.shape}; "
                    f"every report entry must lead with the batch axis ({len(self.seeds)},)"
                )
            checked[f"policy_{key}" if key in self.master_columns else key] = value
        return checked

    # records

    def _write_rows(self, phase: str, actions: np.ndarray, windows: np.ndarray, alive: np.ndarray, report: dict):
        step = self.step - 1
        time_s = self.step * self.bindings.samples * self.bindings.step
        names = [c.name for c in self.bindings.contexts]
        for b in np.flatnonzero(alive):
            row = {
                "seed": self.seeds[b],
                "step": step,
                "phase": phase,
                "time": time_s,
                "context": names[self.context.current[b]],
                "context_index": int(self.context.current[b]),
            }
            for f, action in enumerate(self.bindings.actions):
                row[f"action_{action.name}"] = int(actions[b, f])
                row[f"action_{action.name}_value"] = float(action.levels[int(actions[b, f])])
            if self.experiment.results.windows:
                row["window"] = windows[b].ravel()
            for key, value in report.items():
                row[key] = value[b]
            self.log.append(row)
        self.log.maybe_flush()

    def _record_failures(self, failures: list[SeedFailure], phase: str) -> None:
        for failure in failures:
            failure.step = self.step
            failure.phase = phase

    def _snapshot(self, policy) -> None:
        arrays = self._timed(policy.snapshot)
        if arrays:
            directory = self.run_dir / "snapshots"
            directory.mkdir(exist_ok=True)
            np.savez(directory / f"step_{self.step:06d}.npz", **{k: np.asarray(v) for k, v in arrays.items()})

    def _timed(self, function, *args):
        start = time.perf_counter()
        try:
            return function(*args)
        finally:
            self.policy_seconds += time.perf_counter() - start

    def _write_summary(self, status: str, wall_seconds: float, batch: SeedBatch | None) -> None:
        fmu_seconds = batch.fmu_seconds if batch else 0.0
        in_workers = bool(batch and batch.separate_processes)
        failures = []
        for failure in batch.failures if batch else []:
            error = failure.error
            failures.append(
                {
                    "seed": failure.seed,
                    "step": failure.step,
                    "phase": failure.phase,
                    "error": failure.describe(),
                    "fmu": getattr(error, "fmu_path", None),
                    "instance": getattr(error, "instance", None),
                    "call": getattr(error, "call", None),
                    "time": getattr(error, "time", None),
                    "fmu_log": getattr(error, "log_messages", []),
                }
            )
        summary = {
            "status": status,
            "policy": self.experiment.policy,
            "seeds": self.seeds,
            "steps": self.step,
            "prelearning": self.experiment.schedule.prelearning,
            "active": self.experiment.schedule.active,
            "rows": self.log.rows_written,
            "wall_seconds": wall_seconds,
            "fmu_seconds": fmu_seconds,  # inside FMI calls, summed over all instances
            "fmu_in_worker_processes": in_workers,
            "policy_seconds": self.policy_seconds,
            "log_seconds": self.log.seconds,
            # what the master itself costs; with worker processes the FMU time runs in parallel
            "master_seconds": wall_seconds - self.policy_seconds - (0.0 if in_workers else fmu_seconds),
            "failures": failures,
        }
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
