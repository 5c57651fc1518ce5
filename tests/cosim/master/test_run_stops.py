"""How a run ends when it is not left to finish: a second run into its directory, SIGTERM,
SIGINT, every seed failing, a bug in a command. Nothing already logged is lost, and the
user sees one line, not a traceback.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary

TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"
parameters = {{ fail_time = {fail_time} }}

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.2]

[[sensor]]
output = "level"

[window]
samples = 4

[schedule]
prelearning = {prelearning}
active = {active}

[results]
flush_seconds = {flush}
"""


def tank_experiment(tmp_path, fmu, prelearning=5, active=10**7, fail_time=-1.0, flush=0.1):
    path = tmp_path / "tank.toml"
    path.write_text(TANK.format(fmu=fmu, prelearning=prelearning, active=active, fail_time=fail_time, flush=flush))
    return path


def start_run(path, run_dir) -> subprocess.Popen:
    command = [sys.executable, "-m", "cosim.cli", "run", str(path), "--seeds", "0,1", "--out", str(run_dir)]
    return subprocess.Popen(command + ["--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_parts(process, run_dir, parts=3, timeout=120.0) -> None:
    deadline = time.monotonic() + timeout
    while len(list((run_dir / "steps").glob("part-*.parquet"))) < parts:
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the run wrote no step-log parts"
        time.sleep(0.05)


def stopped(process, signum) -> tuple[int, str]:
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return process.returncode, stderr


@pytest.mark.parametrize(
    ("signum", "status"), [(signal.SIGTERM, 143), pytest.param(signal.SIGINT, 130, marks=pytest.mark.slow)]
)
def test_a_signal_stops_the_run_after_a_whole_interaction(tmp_path, drain_tank_fmu, signum, status):
    run_dir = tmp_path / "run"
    # a part per interaction or so: parts of pre-learning rows alone, then of active rows
    process = start_run(tank_experiment(tmp_path, drain_tank_fmu, prelearning=20, flush=1e-4), run_dir)
    wait_for_parts(process, run_dir, parts=30)
    code, stderr = stopped(process, signum)
    assert code == status
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1, stderr
    assert f"interrupted by {signal.Signals(signum).name}" in stderr
    summary = read_summary(run_dir)
    assert summary["status"] == "interrupted" and summary["signal"] == signal.Signals(signum).name
    log = read_step_log(run_dir)
    # every seed has every interaction up to the last complete one, and nothing after it
    for seed in (0, 1):
        assert list(log[log["seed"] == seed]["step"]) == list(range(summary["steps"]))
    # plain readers see the same rows, and the dataset holds nothing but whole parts
    steps = run_dir / "steps"
    assert {p.suffix for p in steps.iterdir() if not p.name.startswith(".")} == {".parquet"}
    assert not list(steps.glob(".*")), "a partial part was left behind"
    assert len(pd.read_parquet(steps)) == len(log) == ds.dataset(steps).count_rows()
    # every part has the same columns, the policy's report included (pre-learning rows hold nulls)
    schemas = {pq.read_schema(part) for part in steps.glob("part-*.parquet")}
    assert len(schemas) == 1 and "signal_energy" in pd.read_parquet(steps).columns
    assert set(log["phase"]) == {"prelearning", "active"}
    rows = duckdb.sql(f"select count(*) from read_parquet('{steps}/*.parquet', union_by_name=true)").fetchall()
    assert rows == [(len(log),)]


@pytest.mark.slow
def test_a_second_run_into_the_same_directory_is_refused_and_the_first_keeps_its_rows(tmp_path, drain_tank_fmu):
    path = tank_experiment(tmp_path, drain_tank_fmu)
    run_dir = tmp_path / "run"
    first = start_run(path, run_dir)
    try:
        wait_for_parts(first, run_dir)
        started = time.monotonic()
        second = subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(run_dir), "--no-progress"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode == 2
        assert f"in use by another run (pid {first.pid} on" in second.stderr, second.stderr
        assert time.monotonic() - started < 30  # refused at once, not after the first run ends
        assert first.poll() is None  # the first run goes on
    finally:
        code, _ = stopped(first, signal.SIGTERM)
    assert code == 143
    summary = read_summary(run_dir)
    log = read_step_log(run_dir)
    assert summary["steps"] > 0 and len(log) == 2 * summary["steps"]


def test_a_run_whose_every_seed_fails_stops_there_and_counts_the_interactions_made(tmp_path, drain_tank_fmu):
    # a window is 4 steps of 0.05 s: the step from t = 1.0 s, in interaction 5, fails in every seed
    path = tank_experiment(tmp_path, drain_tank_fmu, prelearning=50, active=50, fail_time=1.0)
    run_dir = run_experiment(path, [0, 1, 2], out=tmp_path / "run")
    summary = read_summary(run_dir)
    assert summary["status"] == "failed" and summary["steps"] == 5
    assert [f["step"] for f in summary["failures"]] == [5, 5, 5]
    assert len(read_step_log(run_dir)) == 3 * 5


def test_a_bug_in_a_command_is_one_line_and_a_traceback_file(tmp_path, drain_tank_fmu, monkeypatch, capsys):
    import cosim.master.run
    from cosim.cli import main

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cosim.master.run, "run_experiment", broken)
    out = tmp_path / "run"
    out.mkdir()
    assert main(["run", str(tank_experiment(tmp_path, drain_tank_fmu)), "--out", str(out), "--no-progress"]) == 70
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "internal error (ZeroDivisionError: a bug)" in message
    # the run never marked the directory as its own: the traceback goes to a temporary file
    where = Path(message.split("the traceback is in ", 1)[1].split(";", 1)[0])
    assert "Traceback" in where.read_text() and list(out.iterdir()) == []


@pytest.mark.slow
def test_a_sweep_refuses_no_workers_and_an_unreachable_scheduler_in_one_line(tmp_path, drain_tank_fmu):
    path = tank_experiment(tmp_path, drain_tank_fmu, prelearning=2, active=2)
    sweep = [sys.executable, "-m", "cosim.cli", "sweep", str(path), "--seeds", "2", "--no-progress"]
    workers = subprocess.run([*sweep, "--workers", "0"], capture_output=True, text=True, timeout=60)
    assert workers.returncode == 2 and "--workers" in workers.stderr and "Traceback" not in workers.stderr
    started = time.monotonic()
    # nothing listens on the discard port: the connection is refused or times out
    unreachable = subprocess.run(
        [*sweep, "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "2", "--out", str(tmp_path / "sweep")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert unreachable.returncode == 2, unreachable.stderr
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 2 s" in unreachable.stderr
    assert "Traceback" not in unreachable.stderr and len(unreachable.stderr.strip().splitlines()) == 1
    assert time.monotonic() - started < 60


@pytest.mark.slow
def test_the_local_cluster_listens_on_this_machine_only():
    from cosim.study.sweep import local_cluster

    with local_cluster(1) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert cluster.dashboard_link.startswith("http://127.0.0.1:")
        assert all(w.address.startswith("tcp://127.0.0.1:") for w in cluster.workers.values())


def test_a_bad_policy_setting_or_schedule_key_is_refused_before_a_run_directory_exists(tmp_path, drain_tank_fmu):
    path = tank_experiment(tmp_path, drain_tank_fmu, prelearning=2, active=2)
    path.write_text(path.read_text().replace("active = 2", "activ = 2") + "\n[agent]\ncontext_slots = 0\n")
    for command in ("run", "sweep"):
        out = tmp_path / command
        result = subprocess.run(
            [sys.executable, "-m", "cosim.cli", command, str(path), "--out", str(out), "--no-progress"]
            + (["--agents", "aif,random"] if command == "sweep" else ["--policy", "aif"]),
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert "agent.context_slots: Input should be greater than or equal to 1 (got 0)" in result.stderr
        assert "schedule.activ: unknown key; expected one of: prelearning, active" in result.stderr
        assert not out.exists()
    # the random policy reads no agent section, but a misspelt schedule key is still one
    with pytest.raises(ValueError, match="schedule.activ: unknown key"):
        run_experiment(path, [0], policy="random", out=tmp_path / "random")


def test_files_and_sizes_a_run_cannot_take_are_one_line_before_a_run_directory_exists(tmp_path, drain_tank_fmu):
    good = tank_experiment(tmp_path, drain_tank_fmu, prelearning=2, active=2)
    cases = {
        "latin1.toml": (good.read_text() + "\n# caf\xe9\n").encode("latin-1"),
        "unknown_policy.toml": ('policy = "clever"\n' + good.read_text()).encode(),
        # 10^11 pre-learning windows of 4 samples: 3.2 TB for one seed, more than any machine here has
        "huge.toml": good.read_text().replace("prelearning = 2", "prelearning = 100000000000").encode(),
    }
    expected = {
        "latin1.toml": "not UTF-8 text",
        "unknown_policy.toml": "policy = 'clever' is not a policy; expected one of aif",
        "huge.toml": "schedule.prelearning = 100000000000 windows of 4 x 1 samples need",
    }
    for name, content in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        out = tmp_path / f"run-{name}"
        result = subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(out), "--no-progress"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
        assert expected[name] in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert not out.exists()


class _Reporting:
    """A policy that reports a vector and a count but declares nothing up front (no report_template)."""

    def __init__(self, spec, seeds):
        self.seeds = seeds

    def initial_actions(self):
        return np.zeros((len(self.seeds), 1), dtype=np.int64)

    def prelearn(self, windows, actions):
        pass

    def act(self, windows, actions):
        report = {"mean_window": windows.mean(axis=1), "count": np.arange(len(self.seeds))}
        return np.zeros((len(self.seeds), 1), dtype=np.int64), report

    def snapshot(self):
        return {}


def test_a_policy_that_declares_no_report_still_gets_one_schema_in_every_part(tmp_path, drain_tank_fmu):
    # many pre-learning parts are written before the policy's first report names its columns
    path = tank_experiment(tmp_path, drain_tank_fmu, prelearning=30, active=10, flush=1e-4)
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run", policy_factory=lambda n, spec, s: _Reporting(spec, s))
    steps = run_dir / "steps"
    schemas = {pq.read_schema(part) for part in steps.glob("part-*.parquet")}
    assert len(list(steps.glob("part-*.parquet"))) > 10 and len(schemas) == 1
    log = pd.read_parquet(steps)
    assert {"mean_window", "count"} <= set(log.columns) and len(log) == 2 * 40
    active = log[log["phase"] == "active"]
    assert active["count"].notna().all() and log[log["phase"] == "prelearning"]["count"].isna().all()


@pytest.mark.slow
def test_the_local_clusters_workers_keep_glibcs_trim_threshold_and_one_thread_per_library():
    """distributed's 64 kB MALLOC_TRIM_THRESHOLD_ made every large array a run frees go back
    to the kernel and the next one fault in afresh (a fifth of a beam sweep's CPU)."""
    import os

    from distributed import Client

    from cosim.study.sweep import local_cluster

    with local_cluster(1) as cluster, Client(cluster) as client:
        (environment,) = client.run(lambda: dict(os.environ)).values()
    assert "MALLOC_TRIM_THRESHOLD_" not in environment
    assert environment["OMP_NUM_THREADS"] == environment["OPENBLAS_NUM_THREADS"] == "1"
