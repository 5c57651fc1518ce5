"""A foreign FMU that crashes, aborts, hangs or fails in one seed fails that seed alone.

The drain tank's fault modes (tests/foreign/drain_tank.c, input ``fault_kind``) are
switched on by the hidden context, so the seeds meet the fault at different interactions
and some never do. Foreign FMUs run in a worker process per seed by default.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary

SAMPLES, STEP = 4, 0.05
SEEDS = [0, 1, 2, 3, 4, 5]

FAULTY_TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"
timeout = {timeout}

[context]
switching_probability = 0.06
initial = "healthy"
[context.values]
healthy = {{ fail_time = -1.0, fault_kind = 0 }}
faulty = {{ fail_time = 0.0, fault_kind = {kind} }}

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.2]

[[sensor]]
output = "level"

[window]
samples = {samples}

[schedule]
prelearning = 5
active = {active}

[results]
flush_seconds = 0.1
"""

KINDS = {"error": 0, "segfault": 1, "abort": 2, "hang": 3, "discard": 4, "fatal": 5, "flood": 6}
WHAT = {
    "error": "returned Error",
    "segfault": "the worker process died of SIGSEGV",
    "abort": "the worker process died of SIGABRT",
    "hang": "no answer within its timeout of 1 s",
    "discard": "returned Discard",
    "fatal": "returned Fatal",
    "flood": "returned Error",
}


def faulty_experiment(tmp_path, fmu, kind, active=15, timeout=1.0):
    path = tmp_path / f"{kind}.toml"
    text = FAULTY_TANK.format(fmu=fmu, kind=KINDS[kind], samples=SAMPLES, active=active, timeout=timeout)
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "kind", [pytest.param(kind, marks=pytest.mark.slow) if kind == "hang" else kind for kind in KINDS]
)
def test_a_fault_in_one_seeds_fmu_fails_that_seed_alone_and_says_where(tmp_path, drain_tank_fmu, kind):
    # only the hang needs a short timeout: a flood's logging can take seconds on a loaded machine
    timeout = 1.0 if kind == "hang" else 60.0
    run_dir = run_experiment(
        faulty_experiment(tmp_path, drain_tank_fmu, kind, timeout=timeout), SEEDS, out=tmp_path / "run"
    )
    summary, log = read_summary(run_dir), read_step_log(run_dir)
    assert summary["fmu_in_worker_processes"]  # a foreign FMU, isolated by default
    assert summary["status"] == "complete" and summary["steps"] == 20
    failures = {f["seed"]: f for f in summary["failures"]}
    assert 0 < len(failures) < len(SEEDS), "these seeds meet the fault at different times, some never"
    for seed in SEEDS:
        rows = log[log["seed"] == seed]
        if seed not in failures:
            assert list(rows["step"]) == list(range(20))  # the other seeds are all there
            continue
        failure = failures[seed]
        # the seed's rows stop where the faulty context first applied
        assert list(rows["step"]) == list(range(failure["step"]))
        assert set(rows["context"]) == {"healthy"}
        assert failure["call"] == "fmi2DoStep" and failure["instance"] == f"tank.seed{seed}"
        assert failure["time"] == pytest.approx(failure["step"] * SAMPLES * STEP)  # the window's first step
        assert WHAT[kind] in failure["error"]
        # the FMU's log in the report is bounded, however much it wrote
        assert len(failure["fmu_log"]) <= 20 and all(len(m) < 2100 for m in failure["fmu_log"])


@pytest.mark.slow
def test_ctrl_c_stops_a_run_whose_fmu_hangs(tmp_path, drain_tank_fmu):
    path = faulty_experiment(tmp_path, drain_tank_fmu, "hang", active=10**6, timeout=600.0)
    run_dir = tmp_path / "run"
    command = [sys.executable, "-m", "cosim.cli", "run", str(path), "--seeds", "0-5", "--out", str(run_dir)]
    process = subprocess.Popen([*command, "--no-progress"], stderr=subprocess.PIPE, text=True)
    try:
        # the run is hung once the log stops growing: it flushes every 0.1 s while it steps
        deadline, parts, quiet_since = time.monotonic() + 120, 0, time.monotonic()
        while time.monotonic() - quiet_since < 2.0 or parts == 0:
            assert process.poll() is None and time.monotonic() < deadline, "the run never hung"
            now = len(list((run_dir / "steps").glob("part-*.parquet")))
            if now != parts:
                parts, quiet_since = now, time.monotonic()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        time.sleep(0.5)
        process.send_signal(signal.SIGINT)  # the second one stops at once, hung call or not
        started = time.monotonic()
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130 and time.monotonic() - started < 30
    assert "Traceback" not in stderr
    assert read_summary(run_dir)["status"] == "interrupted"


def test_the_cli_says_which_seeds_failed_and_how_and_exits_with_1(tmp_path, drain_tank_fmu):
    path = faulty_experiment(tmp_path, drain_tank_fmu, "segfault")
    command = [sys.executable, "-m", "cosim.cli", "run", str(path), "--seeds", "0-5", "--out", str(tmp_path / "run")]
    result = subprocess.run([*command, "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    failed = [line for line in result.stderr.splitlines() if line.strip().startswith("seed ")]
    assert failed and all("the worker process died of SIGSEGV" in line for line in failed)
    assert len(failed) == len(read_summary(tmp_path / "run")["failures"])
