"""A resumed run continues from its checkpoint, and a checkpoint that does not fit is replayed over.

The stopped runs are killed (kill -9) right after a checkpoint is written (at a step-log
part boundary) or stopped (SIGTERM) with parts written after it (mid-part: the rows after
the checkpoint are replayed and checked); every column of the resumed log must equal an
uninterrupted run's. A damaged, foreign or mismatching checkpoint is refused in one line,
and the run is replayed from its start to the same log. An FMU that cannot serialize its
state gets no checkpoint, and its run is resumed by replay.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pandas as pd
import pytest
import tomli_w
from experiment_files import inflow_tank_experiment
from repo_paths import EXAMPLES

from cosim.master.checkpoint_file import MAGIC, NAME, write_checkpoint
from cosim.master.resume import resume_run
from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary

FAST = {"flush_seconds": 1e-6, "snapshot_every": 0, "checkpoint_seconds": 1e-6}  # a part and a checkpoint a step


def cogmech(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "cosim.cli", "run", *arguments, "--no-progress"]


def _comparable(log: pd.DataFrame) -> pd.DataFrame:
    return log.astype(object).where(log.notna(), None)


def _case(tmp_path, name: str, fmu, prelearning: int, active: int, policy: str | None = None):
    document = tomllib.loads((EXAMPLES / name).read_text())
    document["fmu"][0]["path"] = str(fmu)
    if policy:
        document["policy"] = policy
    document["schedule"].update(prelearning=prelearning, active=active)
    document["results"] = {"flush_seconds": 0.05, "snapshot_every": 0, "checkpoint_seconds": 0.2}
    path = tmp_path / name
    path.write_text(tomli_w.dumps(document))
    return path


def _stop(command: list[str], run_dir, after_steps: int, at_checkpoint: bool, first_checkpoint: int = 1) -> None:
    """Kill -9 the run as soon as a checkpoint after ``after_steps`` interactions is written, or
    SIGTERM it once its log holds that many (parts written after the last checkpoint) and a
    checkpoint after ``first_checkpoint`` exists (how far the run gets between two checkpoints
    depends on its speed)."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while True:
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the run did not get far enough"
        if at_checkpoint and _checkpoint_step(run_dir) >= after_steps:
            break
        logged_enough = _logged_steps(run_dir) >= after_steps
        if not at_checkpoint and _checkpoint_step(run_dir) >= first_checkpoint and logged_enough:
            break
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL if at_checkpoint else signal.SIGTERM)
    process.communicate(timeout=120)


def _checkpoint_step(run_dir) -> int:
    try:
        return _read(run_dir / NAME)[0]["step"]
    except (OSError, ValueError, KeyError):
        return 0


def _logged_steps(run_dir) -> int:
    parts = sorted((run_dir / "steps").glob("part-*.parquet"))
    return 1 + max((int(pd.read_parquet(p, columns=["step"])["step"].max()) for p in parts), default=-1)


def _read(path) -> tuple[dict, dict[str, np.ndarray]]:
    """A checkpoint's header and arrays, read here by the file's layout (magic, SHA-256, npz)."""
    content = path.read_bytes()
    with np.load(io.BytesIO(content[len(MAGIC) + 32 :]), allow_pickle=False) as stored:
        arrays = {key: stored[key] for key in stored.files}
    return json.loads(arrays.pop("header").tobytes()), arrays


def resumed_from_checkpoint_equals_uninterrupted(tmp_path, path, seeds, after_steps, at_checkpoint, first_checkpoint=1):
    stopped = tmp_path / "stopped"
    command = cogmech(str(path), "--seeds", seeds, "--out", str(stopped))
    _stop(command, stopped, after_steps, at_checkpoint, first_checkpoint)
    checkpoint_step, logged = _checkpoint_step(stopped), _logged_steps(stopped)
    assert checkpoint_step >= (after_steps if at_checkpoint else 1) and logged >= checkpoint_step
    resumed = subprocess.run(cogmech("--resume", str(stopped)), capture_output=True, text=True, timeout=900)
    assert resumed.returncode == 0 and "replaying" not in resumed.stderr, resumed.stderr
    whole = run_experiment(path, [int(s) for s in seeds.split(",")], out=tmp_path / "whole")
    log = read_step_log(stopped)
    pd.testing.assert_frame_equal(_comparable(log), _comparable(read_step_log(whole)))
    summary = read_summary(stopped)
    assert summary["status"] == "complete" and summary["resumed_from_checkpoint"] == checkpoint_step
    return log, checkpoint_step


@pytest.mark.slow
@pytest.mark.parametrize("at_checkpoint", [True, False])
def test_the_beam_with_the_aif_agent_resumes_from_its_checkpoint(tmp_path, beam_fmu, at_checkpoint):
    path = _case(tmp_path, "pinball_beam_reserve_bmr.toml", beam_fmu, prelearning=60, active=400)
    document = tomllib.loads(path.read_text())
    document["schedule"]["model_reduction"]["step"] = 20  # the agent reduced before the checkpoint
    path.write_text(tomli_w.dumps(document))
    log, step = resumed_from_checkpoint_equals_uninterrupted(tmp_path, path, "0,1", 100, at_checkpoint, 60 + 20 + 1)
    assert step > 60 + 20 and "belief_context" in log.columns  # active, after the reduction


@pytest.mark.slow
@pytest.mark.parametrize("at_checkpoint", [True, False])
def test_the_frame_resumes_from_its_checkpoint(tmp_path, frame_fmu, at_checkpoint):
    path = _case(tmp_path, "portal_frame.toml", frame_fmu, prelearning=40, active=400, policy="random")
    resumed_from_checkpoint_equals_uninterrupted(tmp_path, path, "0,1", 150, at_checkpoint)


@pytest.mark.slow
def test_the_frame_in_jacobi_order_resumes_from_its_checkpoint(tmp_path, frame_fmu):
    """``step_order = "jacobi"``: a window's first sample is the reading before its inputs are written,
    carried from the window before; after a restore it is read again from the restored FMU, the same."""
    path = _case(tmp_path, "portal_frame.toml", frame_fmu, prelearning=40, active=400, policy="random")
    document = tomllib.loads(path.read_text())
    document["window"]["step_order"] = "jacobi"
    path.write_text(tomli_w.dumps(document))
    resumed_from_checkpoint_equals_uninterrupted(tmp_path, path, "0,1", 150, True)


@pytest.mark.slow
def test_the_frame_resumes_from_a_checkpoint_in_prelearning(tmp_path, frame_fmu):
    path = _case(tmp_path, "portal_frame.toml", frame_fmu, prelearning=300, active=40, policy="random")
    _, step = resumed_from_checkpoint_equals_uninterrupted(tmp_path, path, "0,1", 40, True)
    assert step < 300


# hostile checkpoints: the drain tank (a foreign FMU that serializes, in worker processes), fast


def _stopped_tank_run(tmp_path, fmu, name="run", levels="[0.05, 0.2]"):
    """A finished tank run with a checkpoint every step, its summary made to say it was interrupted."""
    tmp_path.mkdir(exist_ok=True)
    path = inflow_tank_experiment(tmp_path, fmu, prelearning=5, active=25, samples=2)
    text = path.read_text().replace("[0.05, 0.2]", levels)
    path.write_text(text + "[results]\n" + "".join(f"{k} = {v}\n" for k, v in FAST.items()))
    run_dir = run_experiment(path, [0, 1], out=tmp_path / name)
    summary = run_dir / "summary.json"
    summary.write_text(summary.read_text().replace('"complete"', '"interrupted"'))
    return run_dir, read_step_log(run_dir)


def test_a_run_resumes_from_its_checkpoint_through_worker_processes(tmp_path, drain_tank_fmu, capsys):
    run_dir, log = _stopped_tank_run(tmp_path, drain_tank_fmu)
    step = _read(run_dir / NAME)[0]["step"]
    assert 5 < step <= 29  # active; none after the last interaction's part
    resume_run(run_dir)
    assert capsys.readouterr().err == ""
    summary = read_summary(run_dir)
    assert summary["status"] == "complete" and summary["resumed_from_checkpoint"] == step
    pd.testing.assert_frame_equal(_comparable(read_step_log(run_dir)), _comparable(log))


def _rewritten(path, change) -> None:
    """The checkpoint with ``change(header, arrays)`` made, written with a valid checksum."""
    header, arrays = _read(path)
    change(header, arrays)
    header.pop("format")
    write_checkpoint(path, header, arrays)


def _flipped(path) -> None:
    content = bytearray(path.read_bytes())
    content[len(content) // 2] ^= 0xFF
    path.write_bytes(bytes(content))


def _wrong_shape(key, shape):
    def change(header, arrays):
        arrays[key] = np.zeros(shape, arrays[key].dtype)

    return change


def _fmu_bytes_cut(header, arrays):
    arrays["fmu.1.tank"] = arrays["fmu.1.tank"][:-3]  # the tank refuses a state of another size


def _levels_out_of_range(header, arrays):
    arrays["run.actions"] = arrays["run.actions"] + 7


def _last_parts_removed(checkpoint) -> None:
    """The parts of the checkpoint's last interaction before it and every later one, so that the log
    holds 2 (step - 1) rows before the checkpoint's step."""
    step = _read(checkpoint)[0]["step"]
    for part in (checkpoint.parent / "steps").glob("part-*.parquet"):
        if pd.read_parquet(part, columns=["step"])["step"].max() >= step - 1:
            part.unlink()


HOSTILE = {
    "bytes flipped": (_flipped, "checksum does not match"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:-100]), "checksum does not match"),
    "not a checkpoint": (lambda p: p.write_bytes(b"PK\x03\x04" + bytes(100)), "not a cogmech checkpoint"),
    "windows of another shape": (
        lambda p: _rewritten(p, _wrong_shape("master.windows", (2, 3, 1))),
        "windows: shape (2, 3, 1), expected (2, 2, 1)",
    ),
    "noise blocks of another shape": (
        lambda p: _rewritten(p, _wrong_shape("master.noise_draws", (2, 1, 2, 1))),
        "noise blocks of shape",
    ),
    "an FMU state cut short": (lambda p: _rewritten(p, _fmu_bytes_cut), "fmi2DeSerializeFMUstate"),
    "levels out of range": (lambda p: _rewritten(p, _levels_out_of_range), "level indices outside"),
    "another format": (lambda p: _rewritten(p, lambda h, a: None) or _format(p, 99), "format 99"),
    "a step past the log": (_last_parts_removed, "rows before it, not"),
    "a step past the schedule": (lambda p: _rewritten(p, _later), "step 30 in phase 'active' is not in"),
}


def _later(header, arrays):
    header["step"] = 30


def _format(path, version: int) -> None:
    header, arrays = _read(path)
    text = json.dumps(header | {"format": version}).encode()
    buffer = io.BytesIO()
    np.savez(buffer, header=np.frombuffer(text, np.uint8), **arrays)
    payload = buffer.getvalue()
    path.write_bytes(MAGIC + hashlib.sha256(payload).digest() + payload)


@pytest.mark.parametrize("case", list(HOSTILE))
def test_a_checkpoint_that_does_not_fit_is_refused_in_one_line_and_the_run_replayed(
    tmp_path, drain_tank_fmu, capsys, case
):
    run_dir, log = _stopped_tank_run(tmp_path, drain_tank_fmu)
    damage, reason = HOSTILE[case]
    damage(run_dir / NAME)
    resume_run(run_dir)
    notice = capsys.readouterr().err.strip().splitlines()
    assert len(notice) == 1 and reason in notice[0] and notice[0].endswith("replaying the run from its start")
    assert str(run_dir / NAME) in notice[0]
    summary = read_summary(run_dir)
    assert summary["status"] == "complete" and "resumed_from_checkpoint" not in summary
    pd.testing.assert_frame_equal(_comparable(read_step_log(run_dir)), _comparable(log))


def test_a_checkpoint_of_another_experiment_is_refused(tmp_path, drain_tank_fmu, capsys):
    other, _ = _stopped_tank_run(tmp_path / "a", drain_tank_fmu, levels="[0.05, 0.1]")
    run_dir, log = _stopped_tank_run(tmp_path / "b", drain_tank_fmu)
    shutil.copy(other / NAME, run_dir / NAME)
    resume_run(run_dir)
    assert "made by another run" in capsys.readouterr().err
    pd.testing.assert_frame_equal(_comparable(read_step_log(run_dir)), _comparable(log))


def test_an_fmu_that_cannot_serialize_gets_no_checkpoint_and_resumes_by_replay(tmp_path, thermal_mass_fmu, capsys):
    path = tmp_path / "thermal.toml"
    path.write_text(
        f'[[fmu]]\npath = "{thermal_mass_fmu}"\ninstance = "room"\n[[action]]\nname = "heater"\n'
        'input = "heater_power"\nlevels = [0.0, 600.0]\n[[sensor]]\noutput = "room.temperature"\n'
        "[window]\nsamples = 2\n[schedule]\nprelearning = 4\nactive = 6\n[results]\n"
        + "".join(f"{k} = {v}\n" for k, v in FAST.items())
    )
    with pytest.warns(UserWarning):  # pythonfmu's model structure is incomplete
        run_dir = run_experiment(path, [0], out=tmp_path / "run")
    assert not (run_dir / NAME).exists()
    log = read_step_log(run_dir)
    summary = run_dir / "summary.json"
    summary.write_text(summary.read_text().replace('"complete"', '"interrupted"'))
    with pytest.warns(UserWarning):
        resume_run(run_dir)
    assert capsys.readouterr().err == ""
    assert read_summary(run_dir)["resumed_after"] == 10 and "resumed_from_checkpoint" not in read_summary(run_dir)
    pd.testing.assert_frame_equal(_comparable(read_step_log(run_dir)), _comparable(log))
