"""A failing FMU stops its own seed only, with an error that says what failed where and when.

The tank's fault inputs are driven by the hidden context: a seed whose chain reaches
``jammed`` gets fmi2Error from fmi2DoStep, one that reaches ``broken_sensor`` reads a NaN
level. Seeds whose chain stays ``healthy`` must run to the end untouched. The same batch
is then run with the only-once-per-process build of the FMU, one worker process per seed.
"""

from __future__ import annotations

import pandas as pd
import pytest
from experiment_files import FAILING_TANK_SAMPLES as SAMPLES
from experiment_files import FAILING_TANK_STEPS as STEPS
from experiment_files import failing_tank_experiment

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary

SEEDS = list(range(8))
STEP = 0.05  # s, the tank's communication step


@pytest.fixture(scope="module")
def local_run(tmp_path_factory, drain_tank_fmu):
    tmp_path = tmp_path_factory.mktemp("failures")
    run_dir = run_experiment(failing_tank_experiment(tmp_path, drain_tank_fmu), SEEDS, out=tmp_path / "run")
    return run_dir, drain_tank_fmu


def test_each_failure_stops_only_its_seed_and_says_what_where_and_when(local_run):
    run_dir, fmu = local_run
    log, summary = read_step_log(run_dir), read_summary(run_dir)
    assert summary["status"] == "complete"
    failures = {f["seed"]: f for f in summary["failures"]}
    assert 0 < len(failures) < len(SEEDS), "this seed set is chosen to have both failing and surviving seeds"
    kinds = set()
    for seed in SEEDS:
        rows = log[log["seed"] == seed]
        assert set(rows["context"]) == {"healthy"}  # everything recorded before the fault survives
        if seed not in failures:
            assert list(rows["step"]) == list(range(STEPS))
            continue
        failure = failures[seed]
        step = failure["step"]
        assert list(rows["step"]) == list(range(step))
        assert failure["fmu"] == str(fmu.resolve()) and failure["instance"] == f"tank.seed{seed}"
        assert failure["phase"] == ("prelearning" if step < 10 else "active")
        if failure["call"] == "fmi2DoStep":
            kinds.add("jammed")
            assert failure["time"] == pytest.approx(step * SAMPLES * STEP)  # the first step of the window
            assert any("valve jammed" in message for message in failure["fmu_log"])
            assert "returned Error" in failure["error"]
        else:
            kinds.add("broken_sensor")
            assert failure["call"] == "fmi2GetReal"
            assert failure["time"] == pytest.approx((step * SAMPLES + 1) * STEP)  # the first sample read
            assert "non-finite" in failure["error"] and "level = nan" in failure["error"]
    assert kinds == {"jammed", "broken_sensor"}


@pytest.mark.slow
def test_worker_processes_give_the_same_run_for_an_only_once_per_process_fmu(tmp_path, local_run, drain_tank_once_fmu):
    local_dir, _ = local_run
    run_dir = run_experiment(failing_tank_experiment(tmp_path, drain_tank_once_fmu), SEEDS, out=tmp_path / "run")
    summary = read_summary(run_dir)
    assert summary["fmu_in_worker_processes"]
    pd.testing.assert_frame_equal(read_step_log(run_dir), read_step_log(local_dir))
    expected = {(f["seed"], f["step"], f["call"]) for f in read_summary(local_dir)["failures"]}
    assert {(f["seed"], f["step"], f["call"]) for f in summary["failures"]} == expected
