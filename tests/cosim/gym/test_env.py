"""The Gymnasium environment over an experiment file: Gymnasium's checker, the run it must equal, rewards.

A seed's episode must be ``cogmech run --policy random --seeds s`` when the agent takes
the random policy's actions: the same pre-learning and active windows, contexts and
actions, row for row. The rewards are checked against the paper's formulas applied here
to the windows (E(U) = ||U||_F^2 / (N_l N_s), o_E from the 10th/90th percentiles, eta).
"""

from __future__ import annotations

import math
import tomllib
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import tomli_w
from gymnasium.utils.env_checker import check_env
from repo_paths import EXPERIMENTS

from cosim.cli import main
from cosim.experiment.schema import ExperimentError
from cosim.gym import ENV_ID, ExperimentEnv, ExperimentVectorEnv
from cosim.gym.lockstep import EpisodeFailure
from cosim.policy.protocol import ActionFactor, PolicySpec
from cosim.policy.random_policy import RandomPolicy
from cosim.study.results import read_step_log, windows


def beam_experiment(tmp_path: Path, beam_fmu: Path, prelearning=12, active=8, samples=4, **metric) -> Path:
    document = tomllib.loads((EXPERIMENTS / "pinball_beam_random.toml").read_text())
    document["fmu"][0]["path"] = str(beam_fmu)
    document["schedule"] = {"prelearning": prelearning, "active": active}
    document["window"] = {"samples": samples}
    document["context"]["switching_probability"] = 0.3  # several contexts within a short episode
    document["metric"] = metric
    path = tmp_path / f"beam-{prelearning}-{active}-{'-'.join(map(str, metric.values()))}.toml"
    path.write_text(tomli_w.dumps(document))
    return path


def run_log(tmp_path: Path, experiment: Path, seeds: list[int]):
    out = tmp_path / f"run-{experiment.stem}-{'-'.join(map(str, seeds))}"
    seed_list = ",".join(map(str, seeds))
    arguments = ["run", str(experiment), "--policy", "random", "--seeds", seed_list, "--no-progress", "--out", str(out)]
    assert main(arguments) == 0
    log = read_step_log(out)
    return log, windows(log, out)


def random_agent(env: ExperimentEnv | ExperimentVectorEnv, seeds: list[int]) -> RandomPolicy:
    """The random policy of ``cogmech run``, built as the run builds it, to choose the agent's actions."""
    bindings = env.bindings
    spec = PolicySpec(
        tuple(ActionFactor(a.name, len(a.levels)) for a in bindings.actions),
        tuple(s.name for s in bindings.sensors),
        bindings.samples,
    )
    return RandomPolicy(spec, seeds)


def test_the_env_passes_gymnasiums_checker(tmp_path, beam_fmu):
    env = gymnasium.make(ENV_ID, experiment=beam_experiment(tmp_path, beam_fmu)).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    env.close()
    # the only complaint: sensor noise is Gaussian, so the window has no bound
    assert {str(w.message).split("WARN: ")[-1].split(".")[0] for w in caught} <= {
        "A Box observation space minimum value is -infinity",
        "A Box observation space maximum value is infinity",
    }


@pytest.mark.parametrize("prelearning", [12, 0])
def test_a_random_agents_episode_is_the_random_run_of_that_seed_row_for_row(tmp_path, beam_fmu, prelearning):
    experiment = beam_experiment(tmp_path, beam_fmu, prelearning=prelearning, reward="signal_energy")
    log, recorded = run_log(tmp_path, experiment, [7])
    env = ExperimentEnv(experiment)
    observation, info = env.reset(seed=7)
    pre = log["phase"] == "prelearning"
    assert info["seed"] == 7 and info["step"] == prelearning
    assert info["time"] == (log.loc[pre, "time"].iloc[-1] if prelearning else 0.0)  # docs/gym.md lists it
    np.testing.assert_array_equal(info["prelearning"]["windows"], recorded[pre])
    np.testing.assert_array_equal(info["prelearning"]["actions"][:, 0], log.loc[pre, "action_mass_position"])
    np.testing.assert_array_equal(info["prelearning"]["context_index"], log.loc[pre, "context_index"])
    np.testing.assert_array_equal(observation, recorded[pre][-1] if prelearning else np.zeros((4, 3)))

    agent = random_agent(env, [7])
    action = agent.initial_actions()
    active = log[~pre]
    for i, (_, row) in enumerate(active.iterrows()):
        observation, reward, terminated, truncated, info = env.step(action[0])
        assert (info["step"], info["context_index"]) == (row["step"], row["context_index"])
        assert info["context"] == row["context"]
        assert action[0, 0] == row["action_mass_position"] and info["time"] == row["time"]
        np.testing.assert_array_equal(observation, recorded[~pre.to_numpy()][i])
        # the mechanical objective E(U) = ||U||_F^2 / (N_l N_s), which the random policy logs too
        assert reward == pytest.approx(np.sum(observation**2) / observation.size, rel=1e-12)
        assert reward == pytest.approx(row["signal_energy"], rel=1e-12)
        assert not terminated and truncated == (i == len(active) - 1)
        action, _ = agent.act(observation[None], action)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(action[0])
    env.close()


def test_signal_level_reward_takes_the_percentiles_of_the_seeds_prelearning_energies(tmp_path, beam_fmu):
    env = ExperimentEnv(beam_experiment(tmp_path, beam_fmu, prelearning=40, active=30))
    _, info = env.reset(seed=2)
    energy = np.mean(info["prelearning"]["windows"] ** 2, axis=(1, 2))
    q10, q90 = np.percentile(energy, [10, 90])
    levels = []
    for _ in range(30):
        observation, reward, *_ = env.step(env.action_space.sample())
        e = np.mean(observation**2)
        # o_E = ceil(6 clip((E - q10) / (q90 - q10), 0, 1)), level 1 the lowest (paper, Methods)
        assert reward == max(math.ceil(6 * min(max((e - q10) / (q90 - q10), 0.0), 1.0)), 1)
        levels.append(reward)
    assert len(set(levels)) > 2  # the check saw several levels, not one clipped end
    env.close()


def test_the_vector_env_is_the_lockstep_run_of_consecutive_seeds_and_resets_to_the_next_ones(tmp_path, beam_fmu):
    experiment = beam_experiment(tmp_path, beam_fmu, prelearning=6, active=5)
    log, recorded = run_log(tmp_path, experiment, [4, 5, 6])
    envs = ExperimentVectorEnv(experiment, num_envs=3)
    assert envs.observation_space.shape == (3, 4, 3) and envs.action_space.high.tolist() == [[9]] * 3
    observations, info = envs.reset(seed=4)
    assert info["seed"].tolist() == [4, 5, 6]
    assert info["time"].tolist() == [log.loc[log["phase"] == "prelearning", "time"].max()] * 3  # the last window's
    agent = random_agent(envs, [4, 5, 6])
    actions = agent.initial_actions()
    for t in range(5):
        observations, rewards, terminated, truncated, info = envs.step(actions)
        rows = log[log["step"] == 6 + t].sort_values("seed")
        np.testing.assert_array_equal(observations, recorded[rows.index])
        np.testing.assert_array_equal(info["context_index"], rows["context_index"])
        np.testing.assert_array_equal(actions[:, 0], rows["action_mass_position"])
        assert rewards.shape == (3,) and not terminated.any() and truncated.all() == (t == 4)
        actions, _ = agent.act(observations, actions)
    observations, rewards, terminated, truncated, info = envs.step(actions)  # the autoreset step
    assert info["seed"].tolist() == [7, 8, 9] and not rewards.any() and not (terminated | truncated).any()
    single = ExperimentEnv(experiment)
    np.testing.assert_array_equal(single.reset(seed=8)[0], observations[1])
    single.close()
    envs.close()


def tank_experiment(tmp_path: Path, fmu: Path, reward: str, context: str = "pump_on = true") -> Path:
    path = tmp_path / f"tank-{reward}.toml"
    path.write_text(f"""
[[fmu]]
path = "{fmu}"
instance = "tank"

[context]
switching_probability = 0.0
[context.values]
on = {{ {context} }}

[[action]]
name = "valve"
input = "valve_setting"
levels = [1, 2, 3]

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.1, 0.2]

[[sensor]]
output = "level"

[window]
samples = 3

[schedule]
prelearning = 20
active = 10

[metric]
kind = "efficiency"
effort = ["valve", "inflow"]
reward = "{reward}"
""")
    return path


@pytest.mark.parametrize("reward", ["signal_energy", "signal_level"])
def test_efficiency_rewards_are_the_papers_eta_and_objective_with_the_summed_effort(tmp_path, drain_tank_fmu, reward):
    env = ExperimentEnv(tank_experiment(tmp_path, drain_tank_fmu, reward), separate_processes=False)
    _, info = env.reset(seed=1)
    q10, q90 = np.percentile(np.mean(info["prelearning"]["windows"] ** 2, axis=(1, 2)), [10, 90])
    valve, inflow = [1, 2, 3], [0.05, 0.1, 0.2]
    for action in ([0, 0], [2, 1], [1, 2], [2, 2]):
        observation, value, *_ = env.step(np.array(action))
        e, effort = np.mean(observation**2), valve[action[0]] + inflow[action[1]]
        if reward == "signal_energy":  # (E(U) o_k)^-1, the paper's Fig. 5e
            assert value == pytest.approx(1 / (e * effort), rel=1e-12)
        else:  # eta_t = ((o_E o_k)^-1 - 0.07) / (0.625 - 0.07), Supplementary B
            level = max(math.ceil(6 * min(max((e - q10) / (q90 - q10), 0.0), 1.0)), 1)
            assert value == pytest.approx((1 / (level * effort) - 0.07) / (0.625 - 0.07), rel=1e-12)
    env.close()


def test_a_failing_fmu_ends_the_episode_with_an_error_naming_the_seed(tmp_path, drain_tank_fmu):
    experiment = tank_experiment(tmp_path, drain_tank_fmu, "signal_energy", "fail_time = 0.0")
    env = ExperimentEnv(experiment, separate_processes=False)
    with pytest.raises(EpisodeFailure, match=r"seed 3: its FMU failed in interaction 0 \(prelearning\)"):
        env.reset(seed=3)
    env.close()


def test_experiment_files_the_env_cannot_serve_are_refused_before_any_fmu_starts(tmp_path, beam_fmu):
    with pytest.raises(ExperimentError, match="metric.reward"):
        ExperimentEnv(beam_experiment(tmp_path, beam_fmu, reward="return"))
    with pytest.raises(ExperimentError, match=r"schedule.prelearning = 0; set schedule.prelearning >= 1"):
        ExperimentEnv(beam_experiment(tmp_path, beam_fmu, prelearning=0))
    with pytest.raises(ExperimentError, match="schedule.active = 0"):
        ExperimentEnv(beam_experiment(tmp_path, beam_fmu, active=0, reward="signal_energy"))
    env = ExperimentEnv(beam_experiment(tmp_path, beam_fmu, reward="signal_energy"))
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.array([0]))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"mass_position in 0..9"):
        env.step(np.array([10]))
    env.close()
