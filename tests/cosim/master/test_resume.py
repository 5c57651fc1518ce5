"""`cogmech run --resume RUN_DIR` ends with the log of a run that was never stopped.

Each case stops a run midway (kill -9 or SIGTERM), resumes it, and compares its whole step
log with an uninterrupted run of the same experiment and seeds, value for value.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import tomllib

import pandas as pd
import pytest
import tomli_w
from experiment_files import inflow_tank_experiment
from repo_paths import EXAMPLES

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary

THERMAL = """
[[fmu]]
path = "{fmu}"
instance = "room"

[context]
switching_probability = 0.2
[context.values]
winter = {{ ambient_temperature = 268.15 }}
summer = {{ ambient_temperature = 303.15 }}

[[action]]
name = "heater"
input = "heater_power"
levels = [0.0, 150.0, 600.0]

[[sensor]]
output = "room.temperature"

[window]
samples = 4

[schedule]
prelearning = 40
active = {active}

[results]
flush_seconds = 0.05
"""


def cogmech(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "cosim.cli", "run", *arguments, "--no-progress"]


def stop_midway(command: list[str], run_dir, signum, parts: int = 4) -> None:
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while len(list((run_dir / "steps").glob("part-*.parquet"))) < parts:
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the run wrote too few parts"
        time.sleep(0.02)
    process.send_signal(signum)
    process.communicate(timeout=120)


def _missing_as_none(log: pd.DataFrame) -> pd.DataFrame:
    """A value a row lacks reads as None from a part that has its column, as NaN from one that has not."""
    return log.astype(object).where(log.notna(), None)


def resumed_equals_uninterrupted(tmp_path, path, seeds: str, signum, parts: int = 4) -> pd.DataFrame:
    stopped = tmp_path / "stopped"
    stop_midway(cogmech(str(path), "--seeds", seeds, "--out", str(stopped)), stopped, signum, parts)
    assert read_summary(stopped)["status"] in ("died", "interrupted")
    before = len(read_step_log(stopped))
    resumed = subprocess.run(cogmech("--resume", str(stopped)), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    whole = run_experiment(path, [int(s) for s in seeds.split(",")], out=tmp_path / "whole")
    log = read_step_log(stopped)
    pd.testing.assert_frame_equal(_missing_as_none(log), _missing_as_none(read_step_log(whole)))
    summary = read_summary(stopped)
    assert summary["status"] == "complete" and summary["resumed_after"] > 0 and before < len(log)
    return log


@pytest.mark.slow
def test_a_foreign_fmu_without_state_serialization_resumes_after_kill_9(tmp_path, thermal_mass_fmu):
    path = tmp_path / "thermal.toml"
    path.write_text(THERMAL.format(fmu=thermal_mass_fmu, active=5000))  # still running at its 4th part
    with pytest.warns(UserWarning):  # pythonfmu's model structure is incomplete
        resumed_equals_uninterrupted(tmp_path, path, "0,1", signal.SIGKILL)


def _short_case(tmp_path, name: str, fmu, prelearning: int, active: int, policy: str | None = None):
    document = tomllib.loads((EXAMPLES / name).read_text())
    document["fmu"][0]["path"] = str(fmu)
    if policy:
        document["policy"] = policy
    document["schedule"].update(prelearning=prelearning, active=active)
    document["results"] = {"flush_seconds": 0.05, "snapshot_every": 0}
    path = tmp_path / name
    path.write_text(tomli_w.dumps(document))
    return path


@pytest.mark.slow
def test_the_beam_with_the_aif_agent_resumes_after_sigterm(tmp_path, beam_fmu):
    # long enough that the run is still going when its 8th part appears, on an idle machine too
    path = _short_case(tmp_path, "pinball_beam.toml", beam_fmu, prelearning=60, active=1500)
    log = resumed_equals_uninterrupted(tmp_path, path, "0,1", signal.SIGTERM, parts=8)
    assert set(log["phase"]) == {"prelearning", "active"} and "belief_context" in log.columns


@pytest.mark.slow
def test_the_frame_resumes_after_kill_9(tmp_path, frame_fmu):
    # the random policy: what is under test is the frame FMU's replay (the agent's is the beam's test)
    path = _short_case(tmp_path, "portal_frame.toml", frame_fmu, prelearning=40, active=400, policy="random")
    resumed_equals_uninterrupted(tmp_path, path, "0,1", signal.SIGKILL, parts=6)


def test_a_complete_run_or_a_log_the_replay_contradicts_is_not_resumed(tmp_path, drain_tank_fmu):
    path = tmp_path / "tank.toml"
    path.write_text(
        f'[[fmu]]\npath = "{drain_tank_fmu}"\n[[action]]\nname = "q"\ninput = "inflow"\nlevels = [0.05, 0.2]\n'
        '[[sensor]]\noutput = "level"\n[window]\nsamples = 2\n[schedule]\nprelearning = 5\nactive = 5\n'
    )
    run_dir = run_experiment(path, [0], out=tmp_path / "run")
    done = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "the run is complete; there is nothing to resume" in done.stderr
    # a log that says otherwise than the run's seeds: the replay refuses it and leaves it as it was
    summary = run_dir / "summary.json"
    summary.write_text(summary.read_text().replace('"complete"', '"interrupted"'))
    part = next((run_dir / "steps").glob("part-*.parquet"))
    log = pd.read_parquet(part)
    log.loc[3, "action_q"] = 1 - log.loc[3, "action_q"]
    log.to_parquet(part, index=False)
    before = part.read_bytes()
    refused = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "cannot resume" in refused.stderr and "Traceback" not in refused.stderr
    assert f"step {log.loc[3, 'step']}" in refused.stderr and part.read_bytes() == before


def test_a_log_made_before_window_clean_existed_resumes(tmp_path, drain_tank_fmu):
    path = inflow_tank_experiment(tmp_path, drain_tank_fmu, prelearning=5, active=5, samples=2)
    run_dir = run_experiment(path, [0], out=tmp_path / "run")
    summary = run_dir / "summary.json"
    summary.write_text(summary.read_text().replace('"complete"', '"interrupted"'))
    for part in (run_dir / "steps").glob("part-*.parquet"):  # the log as an older cogmech wrote it
        pd.read_parquet(part).drop(columns="window_clean").to_parquet(part, index=False)
    done = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert read_summary(run_dir)["status"] == "complete" and len(read_step_log(run_dir)) == 10


def _stopped_tank_run(tmp_path, drain_tank_fmu):
    """A finished tank run of several parts, its summary made to say it was interrupted."""
    path = inflow_tank_experiment(tmp_path, drain_tank_fmu, prelearning=5, active=5, samples=2)
    run_dir = run_experiment(path, [0], out=tmp_path / "run")
    summary = run_dir / "summary.json"
    summary.write_text(summary.read_text().replace('"complete"', '"interrupted"'))
    return run_dir, summary


def test_a_log_holding_one_part_twice_is_refused_and_the_summary_kept(tmp_path, drain_tank_fmu):
    run_dir, summary = _stopped_tank_run(tmp_path, drain_tank_fmu)
    steps = run_dir / "steps"
    first = sorted(steps.glob("part-*.parquet"))[0]
    count = len(list(steps.glob("part-*.parquet")))
    (steps / f"part-{count:06d}.parquet").write_bytes(first.read_bytes())  # a part copied in again
    before = summary.read_bytes()
    refused = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert f"part-{count:06d}.parquet repeats seed 0, step 0 of {first.name}" in refused.stderr
    assert summary.read_bytes() == before and len(read_step_log(run_dir)) == 10 + len(pd.read_parquet(first))


def test_a_replay_the_log_contradicts_leaves_the_summary_byte_for_byte(tmp_path, drain_tank_fmu):
    run_dir, summary = _stopped_tank_run(tmp_path, drain_tank_fmu)
    part = sorted((run_dir / "steps").glob("part-*.parquet"))[-1]
    log = pd.read_parquet(part)
    log.loc[0, "action_inflow"] = 1 - log.loc[0, "action_inflow"]
    log.to_parquet(part, index=False)
    before = summary.read_bytes()
    refused = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "cannot resume" in refused.stderr, refused.stderr
    assert summary.read_bytes() == before


def test_a_truncated_part_or_summary_is_a_user_error_naming_the_file(tmp_path, drain_tank_fmu):
    run_dir, summary = _stopped_tank_run(tmp_path, drain_tank_fmu)
    part = sorted((run_dir / "steps").glob("part-*.parquet"))[0]
    whole = part.read_bytes()
    part.write_bytes(whole[: len(whole) // 2])
    refused = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert str(part) in refused.stderr and "Traceback" not in refused.stderr
    part.write_bytes(whole)
    for damaged in (summary.read_text()[:40], "{}"):
        summary.write_text(damaged)
        refused = subprocess.run(cogmech("--resume", str(run_dir)), capture_output=True, text=True, timeout=120)
        assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
        assert str(summary) in refused.stderr
