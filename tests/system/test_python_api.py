"""cosim.api beyond docs/python.md: a run read again, the samples of a run without windows, a
seed the run does not have, an edited model's error naming the key, not a temporary file."""

from __future__ import annotations

import pytest
from experiment_files import inflow_tank_experiment

import cosim


def tank(tmp_path, fmu, windows: bool):
    """The drain tank under its inflow, 2 + 3 interactions of 3 samples, with or without the windows stored."""
    directory = tmp_path / f"windows-{windows}"
    directory.mkdir()
    results = f"[results]\nwindows = {str(windows).lower()}\n"
    return inflow_tank_experiment(directory, fmu, prelearning=2, active=3, context=results, samples=3)


def test_a_run_read_again_is_the_run_and_its_samples_need_the_windows(tmp_path, drain_tank_fmu):
    result = cosim.run(tank(tmp_path, drain_tank_fmu, windows=False), seeds=[3], out=tmp_path / "run")
    again = cosim.RunResult.open(tmp_path / "run")
    assert again.ok and again.seeds == [3] and again.summary["rows"] == 5 == result.summary["rows"]
    assert again.units == {"level": "m"}
    with pytest.raises(ValueError, match=r"no 'window_clean' column; run with \[results\] windows = true"):
        again.samples(3)
    with pytest.raises(ValueError, match=r"no 'window' column"):
        again.samples(3, noisy=True)


def test_a_seed_the_run_lacks_is_named_with_the_seeds_it_has(tmp_path, drain_tank_fmu):
    result = cosim.run(tank(tmp_path, drain_tank_fmu, windows=True), seeds=[0, 2], out=tmp_path / "run")
    assert len(result.samples(2)) == 5 * 3
    with pytest.raises(ValueError, match=r"no rows for seed 1; the run's seeds are \[0, 2\]"):
        result.samples(1)


def test_an_edited_model_is_checked_as_its_file_would_be(tmp_path, drain_tank_fmu):
    experiment = cosim.load(tank(tmp_path, drain_tank_fmu, windows=True))
    experiment.sensor[0].output = "levl"
    with pytest.raises(cosim.ExperimentError) as raised:
        cosim.run(experiment, seeds=[0], out=tmp_path / "run")
    message = str(raised.value)
    assert message.startswith("the experiment: sensor[0].output: FMU 'drain_tank' has no variable 'levl'")
    assert "cogmech-experiment-" not in message and not (tmp_path / "run").exists()
