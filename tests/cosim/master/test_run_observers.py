"""The run's observers (cosim/master/run_observer.py): what the policy's state gives, written at named moments.

Once pre-learning is done a policy with ``controller_descriptions()`` gets its controller files
and one with a ``reservoir_space()`` its reservoir space; one without either gets neither.
An observer is told, in order: pre-learning done, each active interaction, the end.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from experiment_files import inflow_tank_experiment

from cosim.master.prepare import prepare
from cosim.master.run import Run, run_experiment
from cosim.master.run_observer import RunObserver

PRELEARNING, ACTIVE = 4, 5


def tank(tmp_path, fmu):
    return inflow_tank_experiment(tmp_path, fmu, PRELEARNING, ACTIVE, samples=2)


class FixedPolicy:
    """Always the first level; its state is a few numbers made from its seeds."""

    def __init__(self, seeds: list[int]):
        self.seeds = seeds
        self.prelearned = False

    def initial_actions(self):
        return np.zeros((len(self.seeds), 1), dtype=np.int64)

    def prelearn(self, windows, actions):
        self.prelearned = True

    def act(self, windows, actions):
        return actions, {}

    def snapshot(self):
        return {}


class Description:
    """What the run needs of a controller description: its seed and its own ``save``."""

    def __init__(self, seed: int):
        self.sizes = SimpleNamespace(seed=seed)

    def save(self, path):
        with open(path, "wb") as file:
            np.savez(file, W_in=np.full((2, 3), float(self.sizes.seed)), seed=np.array(self.sizes.seed))


class PolicyWithState(FixedPolicy):
    def controller_descriptions(self):
        assert self.prelearned, "the controller is stored once it is fitted"
        return [Description(seed) for seed in self.seeds]

    def reservoir_space(self):
        assert self.prelearned, "the reservoir space is stored once it is fitted"
        seeds = np.array(self.seeds, dtype=float)
        points = seeds[:, None, None] + np.arange(PRELEARNING * 2).reshape(1, PRELEARNING, 2)
        return {"points": points, "centroids": -points[:, :3]}


def test_a_policys_controller_and_reservoir_space_are_stored_once_prelearning_is_done(tmp_path, drain_tank_fmu):
    run_dir = run_experiment(
        tank(tmp_path, drain_tank_fmu),
        [3, 8],
        out=tmp_path / "run",
        policy_factory=lambda n, s, seeds: PolicyWithState(seeds),
    )
    for seed in (3, 8):
        with np.load(run_dir / "controller" / f"seed_{seed}.npz") as stored:
            assert sorted(stored.files) == ["W_in", "seed"]
            np.testing.assert_array_equal(stored["W_in"], np.full((2, 3), float(seed)))
    with np.load(run_dir / "reservoir_space.npz") as space:
        expected = np.array([3.0, 8.0])[:, None, None] + np.arange(8).reshape(1, 4, 2)
        np.testing.assert_array_equal(space["points"], expected)
        np.testing.assert_array_equal(space["centroids"], -expected[:, :3])


def test_a_policy_without_a_controller_or_reservoir_gets_neither_file(tmp_path, drain_tank_fmu):
    run_dir = run_experiment(
        tank(tmp_path, drain_tank_fmu), [3], out=tmp_path / "run", policy_factory=lambda n, s, seeds: FixedPolicy(seeds)
    )
    assert not (run_dir / "controller").exists() and not (run_dir / "reservoir_space.npz").exists()
    assert (run_dir / "summary.json").exists()


class Moments(RunObserver):
    def __init__(self):
        self.told: list[tuple] = []

    def after_prelearning(self, policy, step):
        self.told.append(("prelearning", step, policy.prelearned))

    def after_interaction(self, policy, step, active_done):
        self.told.append(("interaction", step, active_done))

    def after_active(self, policy, step):
        self.told.append(("active", step))


def test_an_observer_is_told_of_prelearning_each_active_interaction_and_the_end(tmp_path, drain_tank_fmu):
    experiment, bindings = prepare(tank(tmp_path, drain_tank_fmu))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    run = Run(experiment, bindings, [0], run_dir, False, False, lambda n, s, seeds: FixedPolicy(seeds))
    moments = Moments()
    run.observers.append(moments)
    run.execute()
    interactions = [("interaction", PRELEARNING + t, t) for t in range(1, ACTIVE + 1)]
    assert moments.told == [("prelearning", PRELEARNING, True), *interactions, ("active", PRELEARNING + ACTIVE)]
