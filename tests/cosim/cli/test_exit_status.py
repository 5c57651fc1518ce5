"""The user's input or environment is exit status 2 with one line naming the file or path (issue 30)."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest
import tomli_w
from agent_synthetic_environment import SyntheticContexts
from repo_paths import EXAMPLES

from agent import ActiveInferencePolicy
from cosim.study.results import read_step_log, read_summary


def cogmech(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *arguments], capture_output=True, text=True, timeout=600)


def one_line(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr
    return done.stderr


@pytest.fixture
def small_filesystem(tmp_path):
    """A 256 kB tmpfs (root only: skipped elsewhere), unmounted after the test."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)]).returncode:
        pytest.skip("mounting a tmpfs needs root")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)


def beam_case(tmp_path, beam_fmu, active: int):
    document = tomllib.loads((EXAMPLES / "pinball_beam.toml").read_text())
    document["fmu"][0]["path"] = str(beam_fmu)
    document["policy"] = "random"
    document["schedule"].update(prelearning=0, active=active)
    document["results"] = {"flush_seconds": 0.001, "snapshot_every": 0, "windows": True}
    path = tmp_path / "beam.toml"
    path.write_text(tomli_w.dumps(document))
    return path


def test_a_full_disk_fails_the_run_keeping_its_rows(tmp_path, beam_fmu, small_filesystem):
    path = beam_case(tmp_path, beam_fmu, active=5000)  # far more log than 256 kB
    run_dir = small_filesystem / "run"
    message = one_line(cogmech("run", str(path), "--out", str(run_dir), "--no-progress"))
    assert "No space left on device" in message and str(run_dir) in message
    summary = read_summary(run_dir)
    assert summary["status"] == "failed" and "No space left on device" in summary["error"]
    log = read_step_log(run_dir)  # the whole parts written before the disk filled
    assert 0 < len(log) == summary["rows"] < 5000 and summary["steps"] == len(log)
    assert log["step"].tolist() == list(range(len(log)))


def test_a_read_only_output_is_a_user_error(tmp_path, beam_fmu, small_filesystem):
    path = beam_case(tmp_path, beam_fmu, active=2)
    subprocess.run(["mount", "-o", "remount,ro", str(small_filesystem)], check=True)
    message = one_line(cogmech("run", str(path), "--out", str(small_filesystem / "run"), "--no-progress"))
    assert "Read-only file system" in message and str(small_filesystem / "run") in message


def test_a_summary_that_is_not_a_runs_is_named_by_report(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    for text in ("{}", '{"status": "comp'):
        (run_dir / "summary.json").write_text(text)
        assert str(run_dir / "summary.json") in one_line(cogmech("report", str(run_dir)))


def test_a_step_log_part_that_is_not_parquet_is_named_by_report(tmp_path, beam_fmu):
    path = beam_case(tmp_path, beam_fmu, active=3)
    run_dir = tmp_path / "run"
    assert cogmech("run", str(path), "--out", str(run_dir), "--no-progress").returncode == 0
    part = sorted((run_dir / "steps").glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:100])
    assert str(part) in one_line(cogmech("report", str(run_dir), "--out", str(tmp_path / "report")))


def test_export_controller_refuses_a_directory_as_out_and_writes_nothing_into_it(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    message = one_line(cogmech("export-controller", str(tmp_path), "--out", str(out)))
    assert f"--out {out} is a directory" in message and list(out.iterdir()) == []


def synthetic_controller(run_dir):
    """A run directory holding one seed's fitted controller (N_l = 10, a 20-neuron reservoir), no experiment."""
    world = SyntheticContexts([0])
    windows, actions, _ = world.prelearning(30)
    settings = {"encoder": {"reservoir_size": 20}, "agent": {"controlled_factors": ["mass_position"]}}
    policy = ActiveInferencePolicy((6,), 3, 10, settings, "aif", [0])
    policy.prelearn(windows, actions)
    (run_dir / "controller").mkdir()
    policy.controller_descriptions()[0].save(run_dir / "controller" / "seed_0.npz")
    return run_dir / "controller" / "seed_0.npz"


def test_export_controller_refuses_a_description_whose_arrays_disagree_before_writing_c(tmp_path):
    path = synthetic_controller(tmp_path)
    with np.load(path) as stored:
        arrays = dict(stored)
    arrays["cluster_centroids"] = np.ones((arrays["cluster_centroids"].shape[0], 1000))  # not the 20 neurons
    np.savez(path, **arrays)
    message = one_line(cogmech("export-controller", str(tmp_path), "--out", str(tmp_path / "c.fmu")))
    assert str(path) in message and "cluster_centroids: shape" in message
    assert not (tmp_path / "c.fmu").exists()


def test_a_window_capacity_below_the_runs_window_is_refused(tmp_path):
    synthetic_controller(tmp_path)
    for capacity in ("0", "9"):
        message = one_line(
            cogmech("export-controller", str(tmp_path), "--out", str(tmp_path / "c.fmu"), "--window-capacity", capacity)
        )
        assert f"--window-capacity {capacity}: below the run's window of 10 samples" in message
    assert not (tmp_path / "c.fmu").exists()


def test_a_traceback_never_goes_into_a_directory_that_is_not_cogmechs(tmp_path):
    """An internal error's traceback goes to the run's directory only if it is a run's."""
    code = (
        "import sys; from cosim import cli; from cosim.cli import run as command\n"
        "def broken(args): raise RuntimeError('a bug')\n"
        "command.run = broken\n"
        f"sys.exit(cli.main(['run', 'x.toml', '--out', {str(tmp_path)!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 70 and "a bug" in done.stderr
    assert list(tmp_path.iterdir()) == []  # the traceback went to a temporary file
