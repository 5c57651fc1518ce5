"""Sweeps on Dask: the embedded cluster, an external scheduler, a worker killed mid-batch, reruns.

The runs are the beam FMU with the random policy (the agents are tested elsewhere); what
is checked here is the machinery: every (agent, seed) row of every interaction lands in
one dataset exactly once, whatever happens to the workers.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from repo_paths import EXPERIMENTS

from cosim.study.results import read_step_log
from cosim.study.sweep import plan, run_sweep
from cosim.study.sweep_dataset import read_sweep


def _experiment(tmp_path: Path, beam_fmu: Path, prelearning: int, active: int) -> Path:
    text = (EXPERIMENTS / "pinball_beam_random.toml").read_text()
    text = text.replace('path = "../../build/fmus/pinball_beam.fmu"', f'path = "{beam_fmu}"')
    text = text.replace("prelearning = 50", f"prelearning = {prelearning}").replace("active = 50", f"active = {active}")
    path = tmp_path / "beam.toml"
    path.write_text(text)
    return path


def _assert_complete(sweep_dir: Path, agents: list[str], seeds: list[int], steps: int) -> None:
    log = read_sweep(sweep_dir, columns=["agent", "seed", "step"])
    assert sorted(log["agent"].unique()) == sorted(agents)
    for agent in agents:
        rows = log[log["agent"] == agent]
        assert sorted(rows["seed"].unique()) == seeds
        # every seed has every step exactly once
        counts = rows.groupby(["seed", "step"]).size()
        assert len(counts) == len(seeds) * steps and (counts == 1).all()


def test_plan_batches_every_agent_over_consecutive_seeds(tmp_path):
    tasks = plan(tmp_path / "x.toml", list(range(7)), ["aif", "random"], 3, tmp_path)
    assert [(t.agent, t.seeds) for t in tasks] == [
        ("aif", (0, 1, 2)),
        ("aif", (3, 4, 5)),
        ("aif", (6,)),
        ("random", (0, 1, 2)),
        ("random", (3, 4, 5)),
        ("random", (6,)),
    ]
    with pytest.raises(ValueError, match="distinct"):
        plan(tmp_path / "x.toml", [1, 1], ["aif"], 3, tmp_path)


@pytest.mark.slow
def test_local_cluster_sweep_equals_single_runs_and_reruns_skip(tmp_path, beam_fmu):
    experiment = _experiment(tmp_path, beam_fmu, prelearning=5, active=5)
    sweep_dir = tmp_path / "sweep"
    record = run_sweep(
        experiment, [0, 1, 2], ["random"], sweep_dir, batch_size=2, workers=2, progress=False, store_windows=True
    )
    assert record["skipped"] == 0 and len(record["batches"]) == 2
    _assert_complete(sweep_dir, ["random"], [0, 1, 2], 10)

    # a seed's rows in the sweep are those of `cogmech run` of that seed alone
    from cosim.master.run import run_experiment

    alone = read_step_log(run_experiment(experiment, [2], policy="random", out=tmp_path / "alone"))
    swept = read_sweep(sweep_dir)
    swept = swept[swept["seed"] == 2].sort_values("step").reset_index(drop=True)
    np.testing.assert_array_equal(swept["action_mass_position"], alone["action_mass_position"])
    np.testing.assert_array_equal(np.stack(swept["window"]), np.stack(alone["window"]))

    before = {p: p.stat().st_mtime_ns for p in (sweep_dir / "steps").rglob("*.parquet")}
    again = run_sweep(
        experiment, [0, 1, 2], ["random"], sweep_dir, batch_size=2, workers=2, progress=False, store_windows=True
    )
    assert again["skipped"] == 2
    assert {p: p.stat().st_mtime_ns for p in (sweep_dir / "steps").rglob("*.parquet")} == before


def _start(command: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _wait_for(condition, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited {seconds} s for {what}")
        time.sleep(0.1)


@pytest.fixture
def dask_cluster(tmp_path):
    """A real `dask scheduler` and two `dask worker`s (with nannies) on localhost."""
    scheduler_file = tmp_path / "scheduler.json"
    python = sys.executable
    processes = [
        _start(
            [
                python,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            tmp_path / "scheduler.log",
        )
    ]
    try:
        _wait_for(scheduler_file.exists, 60, "the scheduler file")
        for k in range(2):
            processes.append(
                _start(
                    [
                        python,
                        "-m",
                        "distributed.cli.dask_worker",
                        "--scheduler-file",
                        str(scheduler_file),
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    tmp_path / f"worker{k}.log",
                )
            )
        address = json.loads(scheduler_file.read_text())["address"]
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            process.wait(timeout=30)


@pytest.mark.slow
def test_sweep_through_an_external_scheduler_survives_a_killed_worker(tmp_path, beam_fmu, dask_cluster):
    experiment = _experiment(tmp_path, beam_fmu, prelearning=200, active=2800)  # a few seconds a batch
    sweep_dir = tmp_path / "sweep"
    seeds = [0, 1, 2, 3]
    outcome = {}
    thread = threading.Thread(
        target=lambda: outcome.update(
            record=run_sweep(
                experiment, seeds, ["random"], sweep_dir, batch_size=1, scheduler=dask_cluster, progress=False
            )
        )
    )
    thread.start()
    try:
        runs = sweep_dir / "runs" / "random"
        published = sweep_dir / "steps" / "agent=random"

        def running_batch():
            """A batch that started less than a second ago: it is surely still running when killed."""
            for worker_file in sorted(runs.glob("batch-*/worker.json")):
                batch = worker_file.parent.name.split("-")[1]
                worker = json.loads(worker_file.read_text())
                if not (published / f"batch={batch}").exists() and time.time() - worker["started"] < 1.0:
                    return batch, worker["pid"]
            return None

        def published_batches():
            """Whole partitions only: a `.batch=....staging` folder is one being copied in."""
            return {p.name for p in published.iterdir() if not p.name.startswith(".")} if published.is_dir() else set()

        # wait for one batch to be published and another to be half-way, then kill its worker
        _wait_for(
            lambda: published_batches() and running_batch(),
            240,
            "a published batch and a running one",
        )
        done_before = published_batches()
        victim_batch, victim_pid = running_batch()
        os.kill(victim_pid, signal.SIGKILL)
    finally:
        thread.join(timeout=600)
    assert not thread.is_alive()
    record = outcome["record"]
    assert not record.get("errors"), record.get("errors")
    _assert_complete(sweep_dir, ["random"], seeds, 3000)
    assert done_before <= published_batches()  # what was finished stayed finished
    rerun_worker = json.loads((runs / f"batch-{victim_batch}" / "worker.json").read_text())
    assert rerun_worker["pid"] != victim_pid  # the killed batch ran again elsewhere
