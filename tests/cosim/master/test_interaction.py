"""One interaction of the lockstep batch (cosim/master/interaction.py), as Run and the Gymnasium episode make it.

The drain tank's step that would end after ``fail_time`` fails: with windows of 4 steps of
0.05 s, interaction 5 (t = 1.0 .. 1.2 s) is the first to fail when fail_time = 1.0 s.
"""

from __future__ import annotations

import numpy as np
from experiment_files import inflow_tank_experiment

from cosim.master.interaction import Interactions
from cosim.master.prepare import prepare


def tank(tmp_path, fmu, prelearning: int, fail_time: float):
    context = f"""
[context]
switching_probability = 0.0
[context.values]
jams = {{ fail_time = {fail_time} }}
"""
    return prepare(inflow_tank_experiment(tmp_path, fmu, prelearning, 10, context))


def test_a_failing_seed_is_marked_with_its_interaction_and_keeps_its_last_good_window(tmp_path, drain_tank_fmu):
    experiment, bindings = tank(tmp_path, drain_tank_fmu, prelearning=3, fail_time=1.0)
    interactions = Interactions(experiment, bindings, [0, 1], separate_processes=False)
    try:
        made = [interactions.interact(interactions.random_actions()) for _ in range(7)]
    finally:
        interactions.close()
    assert [i.step for i in made] == list(range(7))
    assert [i.phase for i in made] == ["prelearning"] * 3 + ["active"] * 4
    assert all(not i.failures and i.alive.all() for i in made[:5])
    failed = made[5]
    assert [(f.seed, f.step, f.phase) for f in failed.failures] == [(0, 5, "active"), (1, 5, "active")]
    assert not failed.alive.any() and not made[6].failures  # a dead seed is not stepped again
    np.testing.assert_array_equal(failed.windows, made[4].windows)
    np.testing.assert_array_equal(made[6].windows, made[4].windows)
    assert np.isfinite(made[4].windows).all() and not np.array_equal(made[4].windows, made[3].windows)


def test_the_context_moves_on_before_every_interaction_but_the_first(tmp_path, drain_tank_fmu):
    experiment, bindings = tank(tmp_path, drain_tank_fmu, prelearning=2, fail_time=-1.0)
    interactions = Interactions(experiment, bindings, [4], separate_processes=False)
    advanced = []
    interactions.scenario.advance = lambda: advanced.append(interactions.step)  # type: ignore[method-assign]
    try:
        for _ in range(3):
            interactions.interact(np.zeros((1, 1), dtype=np.int64))
    finally:
        interactions.close()
    assert advanced == [1, 2]
