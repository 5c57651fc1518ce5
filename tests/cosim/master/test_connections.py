"""Two FMUs connected output -> input, stepped together (Jacobi), against a numpy cascade."""

from __future__ import annotations

import pytest
from experiment_files import CASCADE
from foreign.tank_reference import level_after

from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, windows

C = 0.1  # m^2/s per valve setting, the tank's default valve_coefficient


def test_a_cascade_of_two_tanks_follows_the_jacobi_coupled_reference(tmp_path, drain_tank_fmu):
    path = tmp_path / "cascade.toml"
    path.write_text(CASCADE.format(fmu=drain_tank_fmu))
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    for _seed, rows in log.groupby("seed"):
        upper, lower = 0.4, 0.0
        for i, row in zip(rows.index, rows.itertuples()):
            s_upper, s_lower = int(row.action_upper_valve_value), int(row.action_lower_valve_value)
            for k in range(5):
                feed = C * s_upper * upper  # upper's outflow at t feeds lower over [t, t + h]
                upper = level_after(upper, row.action_supply_value, row.context == "pumping", s_upper, 0.1)
                lower = level_after(lower, feed, True, s_lower, 0.1, area=0.8)
                assert recorded[i, k, 0] == pytest.approx(upper, rel=1e-12)
                assert recorded[i, k, 1] == pytest.approx(lower, rel=1e-12, abs=1e-15)
                assert recorded[i, k, 2] == pytest.approx(C * s_lower * lower, rel=1e-12, abs=1e-15)
    assert recorded[:, :, 1].max() > 0.05  # the lower tank did fill through the connection
