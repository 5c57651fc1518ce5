"""The seam with the decision maker (cosim/policy.py): what a policy is told, given and what is logged."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master.run import run_experiment
from cosim.policy.protocol import PolicySpec
from cosim.study.results import read_step_log, read_summary, windows

PRELEARNING, ACTIVE, SAMPLES = 6, 8, 3


class RecordingPolicy:
    """Cycles through the levels and keeps everything it was given."""

    def __init__(self, spec: PolicySpec, seeds: list[int]):
        self.spec, self.seeds = spec, seeds
        self.n_levels = np.array([f.n_levels for f in spec.action_factors])
        self.prelearned = None
        self.acted: list[tuple[np.ndarray, np.ndarray]] = []
        self.returned: list[np.ndarray] = []

    def initial_actions(self) -> np.ndarray:
        return np.tile(self.n_levels - 1, (len(self.seeds), 1))

    def prelearn(self, windows, actions) -> None:
        assert self.prelearned is None, "prelearn is called once"
        self.prelearned = (windows.copy(), actions.copy())

    def act(self, windows, actions):
        self.acted.append((windows.copy(), actions.copy()))
        following = (actions + 1) % self.n_levels
        self.returned.append(following)
        return following, {
            "first_sample": windows[:, 0, 0],
            "window_mean": windows.mean(axis=1),
            # a name of the master's, and one that only looks like it
            "action_valve": np.full(len(self.seeds), -7),
            "action_posterior_valve": following,
        }

    def snapshot(self):
        return {"calls": np.array([len(self.acted)])}


def tank(tmp_path, fmu, context, prelearning=PRELEARNING, active=ACTIVE):
    path = tmp_path / "tank.toml"
    path.write_text(f"""
[[fmu]]
path = "{fmu}"
{context}
[[action]]
name = "valve"
input = "valve_setting"
levels = [1, 2, 3]

[[action]]
name = "pump"
input = "pump_on"
levels = [false, true]

[[sensor]]
output = "level"

[[sensor]]
name = "q"
output = "outflow"

[window]
samples = {SAMPLES}

[schedule]
prelearning = {prelearning}
active = {active}
model_reduction = {{ step = 4, factor = "valve" }}

[encoder]
reservoir_size = 12

[agent]
context_slots = 4

[metric]
bounds = [0.1, 0.5]

[results]
snapshot_every = 3
""")
    return path


def run_recorded(path, seeds, out):
    made = []

    def factory(name, spec, seeds):
        made.append(RecordingPolicy(spec, seeds))
        return made[-1]

    run_dir = run_experiment(path, seeds, out=out, policy_factory=factory)
    return run_dir, made[0]


def test_the_policy_is_told_the_shapes_names_and_its_sections(tmp_path, drain_tank_fmu):
    _run_dir, policy = run_recorded(tank(tmp_path, drain_tank_fmu, ""), [5, 9], tmp_path / "run")
    spec = policy.spec
    assert policy.seeds == [5, 9]
    assert [(f.name, f.n_levels) for f in spec.action_factors] == [("valve", 3), ("pump", 2)]
    assert spec.sensor_names == ("level", "q") and spec.samples_per_window == SAMPLES
    assert spec.settings["encoder"] == {"reservoir_size": 12} and spec.settings["agent"] == {"context_slots": 4}
    assert spec.settings["metric"] == {"bounds": [0.1, 0.5]}
    assert spec.settings["schedule"] == {
        "prelearning": PRELEARNING,
        "active": ACTIVE,
        "model_reduction": {"step": 4, "factor": "valve"},
    }


def test_prelearn_gets_every_recorded_window_and_act_gets_each_new_one(tmp_path, drain_tank_fmu):
    run_dir, policy = run_recorded(tank(tmp_path, drain_tank_fmu, ""), [5, 9], tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    index = {(row.seed, row.step): i for i, row in enumerate(log.itertuples())}
    actions = np.stack([log["action_valve"], log["action_pump"]], axis=1)

    prelearn_windows, prelearn_actions = policy.prelearned
    assert prelearn_windows.shape == (PRELEARNING, 2, SAMPLES, 2)
    for t in range(PRELEARNING):
        for b, seed in enumerate([5, 9]):
            np.testing.assert_array_equal(prelearn_windows[t, b], recorded[index[(seed, t)]])
            np.testing.assert_array_equal(prelearn_actions[t, b], actions[index[(seed, t)]])

    assert len(policy.acted) == ACTIVE
    for t, (given, under) in enumerate(policy.acted):
        step = PRELEARNING + t
        expected_actions = policy.initial_actions() if t == 0 else policy.returned[t - 1]
        np.testing.assert_array_equal(under, expected_actions)
        for b, seed in enumerate([5, 9]):
            np.testing.assert_array_equal(given[b], recorded[index[(seed, step)]])
            np.testing.assert_array_equal(actions[index[(seed, step)]], expected_actions[b])
    active = log[log["phase"] == "active"]
    np.testing.assert_array_equal(active["first_sample"], recorded[active.index, 0, 0])
    np.testing.assert_allclose(np.stack(active["window_mean"]), recorded[active.index].mean(axis=1))
    assert np.all(log.loc[log["phase"] == "prelearning", "first_sample"].isna())
    # a report key that would overwrite a master column is prefixed; others keep their name
    assert (active["policy_action_valve"] == -7).all()
    for row in active.itertuples():
        b = [5, 9].index(row.seed)
        np.testing.assert_array_equal(row.action_posterior_valve, policy.returned[row.step - PRELEARNING][b])


def test_snapshots_are_stored_on_the_configured_interactions_and_at_the_end(tmp_path, drain_tank_fmu):
    from cosim.study.results import read_snapshots

    run_dir, _ = run_recorded(tank(tmp_path, drain_tank_fmu, ""), [0], tmp_path / "run")
    snapshots = read_snapshots(run_dir)
    # after pre-learning (the untrained model), active interactions 3 and 6, and at the end (8);
    # keyed by interactions done
    assert {step: int(s["calls"][0]) for step, s in snapshots.items()} == {
        PRELEARNING: 0,
        PRELEARNING + 3: 3,
        PRELEARNING + 6: 6,
        PRELEARNING + 8: 8,
    }


def test_a_dead_seed_keeps_giving_the_policy_its_last_good_window(tmp_path, drain_tank_fmu):
    context = """
[context]
switching_probability = 0.15
[context.values]
healthy = { fail_time = -1.0 }
jammed = { fail_time = 0.0 }
"""
    seeds = list(range(6))
    path = tank(tmp_path, drain_tank_fmu, context, prelearning=2, active=30)
    run_dir, policy = run_recorded(path, seeds, tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    failures = {f["seed"]: f["step"] for f in read_summary(run_dir)["failures"]}
    dead_in_active = {seed: step for seed, step in failures.items() if step > 2}
    assert dead_in_active, "these seeds are chosen so that some fail during active operation"
    for seed, step in dead_in_active.items():
        b = seeds.index(seed)
        last = recorded[log.index[(log["seed"] == seed) & (log["step"] == step - 1)][0]]
        for t in range(step - 2, len(policy.acted)):  # the run stops early once every seed is dead
            np.testing.assert_array_equal(policy.acted[t][0][b], last)
        assert log.loc[log["seed"] == seed, "step"].max() == step - 1


@pytest.mark.parametrize("bad", ["shape", "range"])
def test_a_policy_returning_impossible_actions_is_stopped_with_a_clear_error(tmp_path, drain_tank_fmu, bad):
    class Broken(RecordingPolicy):
        def act(self, windows, actions):
            wrong = np.zeros((len(self.seeds), 3), dtype=int) if bad == "shape" else actions + 5
            return wrong, {}

    path = tank(tmp_path, drain_tank_fmu, "")
    with pytest.raises(ValueError, match="expected integer level indices of shape|outside 0..n_levels-1"):
        run_experiment(path, [0], out=tmp_path / "run", policy_factory=lambda n, spec, s: Broken(spec, s))
    summary = read_summary(tmp_path / "run")
    assert summary["status"] == "error" and summary["error"].startswith("ValueError: policy")
