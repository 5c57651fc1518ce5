"""Sweeps: one experiment over seeds x agent variants, batches of seeds as Dask tasks.

A batch of seeds (stepping in lockstep, as in ``cogmech run``) is the unit of work. Each
batch runs in its own run directory and, once complete, its step log is published into
one Parquet dataset partitioned by agent and batch (``sweep_layout``; read back by
``sweep_dataset``). Publishing is a directory rename, so the dataset only ever holds whole batches: a worker that dies
mid-batch leaves nothing there, Dask reruns the batch on another worker, and a rerun of
the sweep skips every batch already published.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.master.atomic_file import write_atomically
from cosim.master.seeding import check_seeds
from cosim.study import sweep_layout
from cosim.study.results import read_summary

if TYPE_CHECKING:
    from distributed import LocalCluster


@dataclass(frozen=True)
class BatchTask:
    """One batch of seeds of one agent variant."""

    experiment: str  # absolute path of the experiment file
    agent: str
    index: int
    seeds: tuple[int, ...]
    sweep_dir: str
    store_windows: bool = False  # the noisy windows are most of a step log's size

    @property
    def name(self) -> str:
        return f"{self.agent}/batch-{self.index:04d}"

    @property
    def run_dir(self) -> Path:
        return sweep_layout.run_dir(self.sweep_dir, self.agent, self.index)

    @property
    def partition(self) -> Path:
        return sweep_layout.partition(self.sweep_dir, self.agent, self.index)


def plan(
    experiment: str | Path,
    seeds: list[int],
    agents: list[str],
    batch_size: int,
    sweep_dir: str | Path,
    store_windows: bool = False,
) -> list[BatchTask]:
    """Batches of at most ``batch_size`` consecutive seeds, for every agent."""
    if batch_size < 1:
        raise ValueError(f"batch size must be at least 1, got {batch_size}")
    seeds = check_seeds(seeds)
    if not agents or len(set(agents)) != len(agents):
        raise ValueError(f"agents must be distinct and at least one, got {agents}")
    experiment = str(Path(experiment).resolve())
    sweep_dir = str(Path(sweep_dir).resolve())
    chunks = [tuple(seeds[i : i + batch_size]) for i in range(0, len(seeds), batch_size)]
    return [
        BatchTask(experiment, agent, k, chunk, sweep_dir, store_windows)
        for agent in agents
        for k, chunk in enumerate(chunks)
    ]


def is_published(task: BatchTask) -> bool:
    return task.partition.is_dir()


def run_batch(task: BatchTask) -> dict:
    """Run one batch (on a Dask worker) and publish its step log; returns its summary."""
    from cosim.master.run import run_experiment

    if is_published(task):
        return {"batch": task.name, "skipped": True, **read_summary(task.run_dir)}
    if not _resumed(task):
        if task.run_dir.exists():  # left by a worker that died before it logged anything: start again
            shutil.rmtree(task.run_dir)
        task.run_dir.mkdir(parents=True)
        (task.run_dir / "worker.json").write_text(
            json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "started": time.time()})
        )
        run_experiment(
            task.experiment, list(task.seeds), policy=task.agent, out=task.run_dir, store_windows=task.store_windows
        )
    summary = read_summary(task.run_dir)
    if summary["status"] not in ("complete", "failed"):
        raise RuntimeError(f"{task.name}: run ended with status {summary['status']!r}; see {task.run_dir}")
    _publish(task)
    return {"batch": task.name, "skipped": False, **summary}


def _resumed(task: BatchTask) -> bool:
    """Continue a half-done batch that a dead worker left (``cogmech run --resume``); False if none."""
    from cosim.master.recorder import ReplayDiverged
    from cosim.master.resume import NothingToResume, resume_run

    if not any((task.run_dir / "steps").glob("part-*.parquet")):
        return False
    summary = task.run_dir / "summary.json"
    if summary.exists() and json.loads(summary.read_text())["status"] in ("complete", "failed"):
        return True  # it ended, but its worker died before publishing it
    try:
        resume_run(task.run_dir)
    except (NothingToResume, ReplayDiverged):
        return False  # not resumable: the batch starts again
    return True


def _publish(task: BatchTask) -> None:
    staging = task.partition.parent / f".{task.partition.name}.staging"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    for part in sorted((task.run_dir / "steps").glob("*.parquet")):
        shutil.copy2(part, staging / part.name)
    os.replace(staging, task.partition)  # atomic: the partition appears whole or not at all


def run_sweep(
    experiment: str | Path,
    seeds: list[int],
    agents: list[str],
    sweep_dir: str | Path,
    batch_size: int = 25,
    scheduler: str | None = None,
    workers: int = 2,
    progress: bool = True,
    store_windows: bool = False,
    connect_timeout: float = 10.0,
) -> dict:
    """Run every unpublished batch on Dask; return the sweep record (also in sweep.json).

    ``scheduler`` is the address of a running Dask scheduler, reached within
    ``connect_timeout`` s or ``SchedulerUnreachable``; without it an embedded local cluster
    of ``workers`` single-threaded worker processes is started on 127.0.0.1.
    """
    from cosim.master.prepare import prepare

    for agent in agents:  # a bad file or setting fails here, before any worker starts
        prepare(Path(experiment), agent)
    sweep_dir = Path(sweep_dir)
    tasks = plan(experiment, seeds, agents, batch_size, sweep_dir, store_windows)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    record_path = sweep_layout.record_path(sweep_dir)
    record = _load_record(record_path, tasks, batch_size)
    pending = [t for t in tasks if not is_published(t)]
    record.pop("errors", None)
    started = time.perf_counter()
    if pending:
        errors = _run_on_dask(pending, len(tasks), record, record_path, scheduler, workers, progress, connect_timeout)
        if errors:
            record["errors"] = errors
    record["wall_seconds"] = record.get("wall_seconds", 0.0) + (time.perf_counter() - started)
    record["skipped"] = len(tasks) - len(pending)
    _write_record(record_path, record)
    return record


class SchedulerUnreachable(RuntimeError):
    """The Dask scheduler named by ``--scheduler`` did not answer within the connect timeout."""


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` single-threaded worker processes, scheduler and dashboard on this machine only."""
    import dask
    from distributed import LocalCluster

    if workers < 1:
        raise ValueError(f"a local cluster needs at least one worker, got {workers}")
    # not daemonic: a batch of foreign FMUs starts a worker process per seed. glibc's own
    # trim threshold, not distributed's 64 kB: with it every large array a run frees went
    # back to the kernel and the next one was faulted in afresh (a fifth of a beam sweep's CPU)
    environment = {
        name: value
        for name, value in dask.config.get("distributed.nanny.pre-spawn-environ").items()
        if name != "MALLOC_TRIM_THRESHOLD_"
    }
    settings = {"distributed.worker.daemon": False, "distributed.nanny.pre-spawn-environ": environment}
    with dask.config.set(settings):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",  # nothing of the cluster listens beyond this machine
            dashboard_address="127.0.0.1:0",
        )


def _run_on_dask(
    pending: list[BatchTask],
    total: int,
    record: dict,
    record_path: Path,
    scheduler: str | None,
    workers: int,
    progress: bool,
    connect_timeout: float = 10.0,
) -> list[str]:
    """Run the batches, recording each one as it ends; return the errors of the failed ones."""
    from distributed import Client, as_completed
    from tqdm import tqdm

    cluster = local_cluster(workers) if scheduler is None else None
    try:
        client = Client(scheduler or cluster, timeout=connect_timeout)
    except OSError as error:  # distributed raises OSError when it cannot connect in time
        raise SchedulerUnreachable(
            f"cannot reach the Dask scheduler at {scheduler} within {connect_timeout:g} s ({error})"
        ) from None
    errors = []
    try:
        futures = [
            client.submit(run_batch, t, key=f"cogmech-{t.agent}-{t.index:04d}-{os.getpid()}", pure=False)
            for t in pending
        ]
        bar = tqdm(total=total, initial=total - len(pending), unit="batch", desc="sweep", disable=not progress)
        for future in as_completed(futures):
            try:
                result = future.result()
            except Exception as error:  # one failed batch must not lose the others
                errors.append(f"{error}")
            else:
                record["batches"][result["batch"]] = _batch_entry(result)
                _write_record(record_path, record)
            bar.update()
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return errors


def _batch_entry(result: dict) -> dict:
    keys = ("status", "seeds", "steps", "wall_seconds", "fmu_seconds", "policy_seconds", "master_seconds")
    entry = {key: result.get(key) for key in keys}
    entry["failures"] = len(result.get("failures", []))
    return entry


def _load_record(path: Path, tasks: list[BatchTask], batch_size: int) -> dict:
    planned: dict[str, Any] = {
        "experiment": tasks[0].experiment,
        "agents": sorted({t.agent for t in tasks}),
        "seeds": sorted({s for t in tasks for s in t.seeds}),
        "batch_size": batch_size,
    }
    if path.exists():
        record = json.loads(path.read_text())
        fixed = ("experiment", "seeds", "batch_size")  # they define the batches; agents may be added
        if any(record.get(key) != planned[key] for key in fixed):
            old = {key: record.get(key) for key in fixed}
            new = {key: planned[key] for key in fixed}
            raise ValueError(f"{path} belongs to another sweep ({old}); this one is {new}: choose another --out")
        record["agents"] = sorted(set(record["agents"]) | set(planned["agents"]))
        known = {(t["agent"], t["index"]) for t in record["tasks"]}
        record["tasks"] += [asdict(t) for t in tasks if (t.agent, t.index) not in known]
        return record
    return {**planned, "batches": {}, "tasks": [asdict(t) for t in tasks]}


def _write_record(path: Path, record: dict) -> None:
    write_atomically(path, json.dumps(record, indent=2))
