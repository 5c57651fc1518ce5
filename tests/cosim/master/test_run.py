"""The run loop end to end on the hand-written tank FMU: what reaches the FMU, seeds, the step log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import duckdb
import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
from foreign.tank_reference import level_after

from cosim.master.run import run_experiment
from cosim.study.results import read_experiment, read_step_log, read_summary, windows

TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"
parameters = {{ initial_level = 0.2 }}

[context]
switching_probability = 0.2
[context.values]
filling = {{ pump_on = true }}
idle = {{ pump_on = false }}

[[action]]
name = "valve"
input = "valve_setting"
levels = [0, 1, 2, 3]

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.1, 0.2]

[[sensor]]
output = "level"
noise = {noise}

[[sensor]]
output = "steps_taken"
noise = 0.0

[window]
samples = {samples}

[schedule]
prelearning = {prelearning}
active = {active}

[results]
flush_seconds = {flush}
"""


def experiment(tmp_path, fmu, noise=0.05, samples=8, prelearning=20, active=30, flush=2.0, name="tank.toml"):
    path = tmp_path / name
    path.write_text(
        TANK.format(fmu=fmu, noise=noise, samples=samples, prelearning=prelearning, active=active, flush=flush)
    )
    return path


def test_windows_follow_the_exact_tank_response_to_the_logged_actions_and_contexts(tmp_path, drain_tank_fmu):
    path = experiment(tmp_path, drain_tank_fmu, noise=0.0, samples=5)
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    assert recorded.shape == (2 * 50, 5, 2)
    assert set(log["phase"]) == {"prelearning", "active"} and (log["phase"] == "prelearning").sum() == 2 * 20
    for _seed, rows in log.groupby("seed"):
        level, count = 0.2, 0
        for (_, row), window in zip(rows.iterrows(), recorded[rows.index]):
            for k in range(5):
                level = level_after(
                    level, row["action_inflow_value"], row["context"] == "filling", int(row["action_valve_value"]), 0.05
                )
                count += 1
                assert window[k, 0] == pytest.approx(level, rel=1e-12, abs=1e-15)
                assert window[k, 1] == count
            assert row["time"] == pytest.approx(count * 0.05)
        assert list(rows["step"]) == list(range(50))


def test_the_same_seed_gives_an_identical_step_log(tmp_path, drain_tank_fmu):
    path = experiment(tmp_path, drain_tank_fmu)
    first = read_step_log(run_experiment(path, [3], out=tmp_path / "a"))
    second = read_step_log(run_experiment(path, [3], out=tmp_path / "b"))
    pd.testing.assert_frame_equal(first, second)
    third = read_step_log(run_experiment(path, [5], out=tmp_path / "c"))
    assert not np.array_equal(np.stack(first["window"]), np.stack(third["window"]))


def test_a_seed_does_not_depend_on_its_batch(tmp_path, drain_tank_fmu):
    path = experiment(tmp_path, drain_tank_fmu)
    together = read_step_log(run_experiment(path, [3, 4], out=tmp_path / "both"))
    alone = pd.concat(
        [read_step_log(run_experiment(path, [s], out=tmp_path / f"only{s}")) for s in (3, 4)], ignore_index=True
    )
    pd.testing.assert_frame_equal(together, alone)


def test_the_run_directory_holds_the_resolved_experiment_and_a_summary(tmp_path, drain_tank_fmu):
    path = experiment(tmp_path, drain_tank_fmu)
    run_dir = run_experiment(path, [0, 1, 2], out=tmp_path / "run")
    resolved = read_experiment(run_dir)
    assert resolved.fmu[0].path == str(drain_tank_fmu.resolve())
    assert resolved.window.step == 0.05 and resolved.context.initial == "filling"
    summary = read_summary(run_dir)
    assert summary["status"] == "complete" and summary["seeds"] == [0, 1, 2]
    assert summary["steps"] == 50 and summary["rows"] == 150 and summary["failures"] == []
    assert 0 < summary["fmu_seconds"] < summary["wall_seconds"]
    # a foreign FMU runs in worker processes, whose FMU time runs beside the master's
    assert summary["fmu_in_worker_processes"]
    assert summary["master_seconds"] == pytest.approx(summary["wall_seconds"] - summary["policy_seconds"])
    log = read_step_log(run_dir)
    active = log[log["phase"] == "active"]
    # the random policy's report: E(U) = ||U||_F^2 / (N_l N_s), recomputed from the stored windows
    energy = np.mean(np.square(windows(active, run_dir)), axis=(1, 2))
    np.testing.assert_allclose(active["signal_energy"].to_numpy(), energy, rtol=1e-12)


@pytest.mark.slow
def test_a_run_killed_midway_leaves_the_log_readable_up_to_the_last_flush(tmp_path, drain_tank_fmu):
    path = experiment(tmp_path, drain_tank_fmu, prelearning=5, active=10**7, flush=0.2, samples=20)
    run_dir = tmp_path / "killed"
    command = [
        sys.executable,
        "-m",
        "cosim.cli",
        "run",
        str(path),
        "--seeds",
        "0,1",
        "--out",
        str(run_dir),
        "--no-progress",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(list((run_dir / "steps").glob("part-*.parquet"))) < 3:
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "the run wrote no step-log parts"
            time.sleep(0.05)
        os.kill(process.pid, signal.SIGKILL)
        process.wait(10)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == -signal.SIGKILL
    killed = read_step_log(run_dir)
    # plain readers see the same rows: the dataset holds whole parts only
    steps_dir = run_dir / "steps"
    assert not [p for p in steps_dir.iterdir() if p.suffix != ".parquet"], "a temporary file was left in the log"
    assert len(pd.read_parquet(steps_dir)) == len(killed) == ds.dataset(steps_dir).count_rows()
    sql = f"select count(*) from read_parquet('{steps_dir}/*.parquet', union_by_name=true)"
    assert duckdb.sql(sql).fetchall() == [(len(killed),)]
    steps = killed.groupby("seed")["step"].agg(list)
    written = len(steps[0])
    assert written > 5 and steps[0] == list(range(written)) and steps[1] == list(range(written))
    # it never got to write its final summary, which still says "running": the reader sees it died
    assert read_summary(run_dir)["status"] == "died"
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "running"
    # the rows up to the last flush are those of an uninterrupted run of the same length
    complete = read_step_log(
        run_experiment(
            experiment(tmp_path, drain_tank_fmu, prelearning=5, active=written - 5, samples=20, name="short.toml"),
            [0, 1],
            out=tmp_path / "complete",
        )
    )
    pd.testing.assert_frame_equal(killed, complete)


def test_the_summary_holds_each_phase_cpu_within_the_process_cpu_of_the_run(tmp_path, drain_tank_fmu):
    """Each phase's CPU is this process's CPU inside that phase: positive, and the two together
    no more than the process's user + system time over the whole run (getrusage, the kernel's count)."""
    import resource

    path = experiment(tmp_path, drain_tank_fmu, prelearning=30, active=60)
    before = resource.getrusage(resource.RUSAGE_SELF)
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    after = resource.getrusage(resource.RUSAGE_SELF)
    process = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    phases = read_summary(run_dir)["phase_cpu_seconds"]
    assert set(phases) == {"prelearning", "active"}
    assert phases["prelearning"] > 0 and phases["active"] > 0
    assert phases["prelearning"] + phases["active"] <= process + 0.02  # the kernel counts in ticks
    # twice the interactions, and no fit at the end of the active phase as at pre-learning's:
    # the active phase is the dearer of the two for the random policy
    assert phases["active"] > phases["prelearning"]
