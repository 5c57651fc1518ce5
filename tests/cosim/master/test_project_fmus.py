"""The master drives the project's FMUs; noise-free windows match the ROMs' numpy reference.

The experiment files are tests/experiments/*_random.toml, shortened here; the reference
is fmu_build/rom.py (the FMU exporter's Python evaluation of the same ROM).
"""

from __future__ import annotations

import numpy as np
import pytest
from experiment_files import beam_response, shortened

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary, windows


def test_beam_windows_are_the_static_rom_response_to_position_and_support(tmp_path, beam_fmu, beam_rom):
    path = shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=20, active=20, noise=False)
    run_dir = run_experiment(path, [0, 1, 2], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    assert recorded.shape == (3 * 40, 10, 3)
    for i, row in enumerate(log.itertuples()):
        expected = beam_response(beam_rom, row.context_index, row.action_mass_position_value)
        np.testing.assert_allclose(recorded[i], np.broadcast_to(expected, (10, 3)), rtol=1e-9, atol=1e-15)


def test_beam_noise_is_five_percent_of_each_static_channel(tmp_path, beam_fmu, beam_rom):
    path = shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=0, active=200)
    run_dir = run_experiment(path, [4], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    clean = np.stack([beam_response(beam_rom, r.context_index, r.action_mass_position_value) for r in log.itertuples()])
    z = (recorded - clean[:, None, :]) / (0.05 * np.abs(clean[:, None, :]))
    assert abs(z.mean()) < 5 / np.sqrt(z.size) and abs(z.var(ddof=1) - 1) < 5 * np.sqrt(2 / (z.size - 1))


def test_frame_windows_follow_the_newmark_reference_across_interactions(tmp_path, frame_fmu, frame_rom):
    from fmu_build.rom import NewmarkState, simulate_window

    path = shortened(tmp_path, "portal_frame_random.toml", frame_fmu, prelearning=3, active=3, noise=False)
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    loads = {"L": [981.0, 0, 0], "D": [0, 981.0, 0], "R": [0, 0, 2943.0]}
    for _seed, rows in log.groupby("seed"):
        state = NewmarkState.at_rest(frame_rom.n_modes)
        for i, row in zip(rows.index, rows.itertuples()):
            expected, state = simulate_window(
                frame_rom, state, 0.01, 100, row.action_k_c_value, row.action_k_b_value, np.array(loads[row.context])
            )
            scale = np.abs(expected).max()
            np.testing.assert_allclose(recorded[i], expected, rtol=1e-7, atol=1e-9 * scale)
    assert read_summary(run_dir)["failures"] == []


@pytest.mark.parametrize("name", ["pinball_beam_random.toml", "portal_frame_random.toml"])
def test_the_cli_runs_a_project_fmu_for_a_batch_of_eight_seeds(tmp_path, name, beam_fmu, frame_fmu):
    from cosim.cli import main

    fmu = beam_fmu if "beam" in name else frame_fmu
    path = shortened(tmp_path, name, fmu, prelearning=5, active=5)
    assert main(["run", str(path), "--seeds", "0-7", "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    summary = read_summary(tmp_path / "run")
    assert summary["status"] == "complete" and summary["rows"] == 80 and summary["fmu_seconds"] > 0


@pytest.mark.slow
def test_the_agent_policy_drives_the_beam_through_the_registry(tmp_path, beam_fmu):
    """The seam end to end: `aif` is built from the experiment, its report lands in the log."""
    path = shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=40, active=6)
    run_dir = run_experiment(path, [0, 1], policy="aif", out=tmp_path / "run")
    summary = read_summary(run_dir)
    assert summary["status"] == "complete" and summary["policy"] == "aif" and summary["failures"] == []
    log = read_step_log(run_dir)
    active = log[log["phase"] == "active"]
    assert len(active) == 2 * 6
    reported = set(log.columns) - {
        "seed",
        "step",
        "phase",
        "time",
        "context",
        "context_index",
        "window",
        "window_clean",
        "action_mass_position",
        "action_mass_position_value",
    }
    assert reported and active[sorted(reported)].notna().all().all()
    assert log[log["phase"] == "prelearning"][sorted(reported)].isna().all().all()
