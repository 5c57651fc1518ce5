"""A contextual bandit on the beam through the Gymnasium env, against the AIF agent on the same seeds.

The baseline is linear Thompson sampling (Agrawal & Goyal, ICML 2013): one Bayesian linear
regression of the reward per action level, a draw of every level's weights from its
posterior at each step, the level whose draw predicts the highest reward taken. Its
context is what the agent sees: the shape of the previous window (each sensor's window
mean, divided by their norm, and a constant), which tells the supports apart once the
mass position that made it is known only through the shape itself. It learns from the
env's reward (``[metric] reward``, the signal level over the seed's pre-learning windows).

The AIF agent runs through ``cogmech run --policy aif`` (in a subprocess, as a user would)
on the same experiment file and seeds: the same pre-learning windows, context chains and
sensor-noise streams (this script checks that the pre-learning windows agree). Every
agent is then scored three ways, per seed over the active phase:

- ``J_E (AIF encoder)``: the paper's J_E, o_E from the reservoir clusters and percentiles
  the AIF agent fitted for that seed (fitted again from the seed's pre-learning windows);
- ``level``: the env's reward, o_E with percentiles over all pre-learning windows;
- ``E(U)``: the mean squared sensor amplitude, the paper's mechanical objective (m^2).

    .venv/bin/python -m benchmarks.gym_baselines [--seeds 5] [--prelearning 1000] [--active 1000] [--out DIR]

The paper's beam runs are 100 seeds of 1000 + 1000 interactions; this study is shorter.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from agent import ActiveInferencePolicy
from cosim.gym import ExperimentVectorEnv
from cosim.policy.protocol import ActionFactor, PolicySpec
from cosim.policy.random_policy import RandomPolicy
from cosim.study.case_metrics import confidence_interval
from cosim.study.results import read_step_log, windows

REPO = Path(__file__).resolve().parents[1]
BANDIT_KEY = 0x7473  # "ts": the bandit's own branch of each seed's SeedSequence


class LinearThompsonSampling:
    """Batched over seeds: ``precision_`` ``(B, K, d, d)`` and ``moment_`` ``(B, K, d)`` per arm."""

    def __init__(self, n_arms: int, n_features: int, seeds: list[int], prior_precision=1.0, noise_scale=1.0):
        self.noise_scale = noise_scale
        self.precision_ = np.tile(prior_precision * np.eye(n_features), (len(seeds), n_arms, 1, 1))
        self.moment_ = np.zeros((len(seeds), n_arms, n_features))
        self.rngs = [np.random.default_rng(np.random.SeedSequence(s, spawn_key=(BANDIT_KEY,))) for s in seeds]

    def choose(self, features: np.ndarray) -> np.ndarray:
        """The arm of every seed ``(B,)`` for its features ``(B, d)``."""
        covariance = np.linalg.inv(self.precision_)
        mean = np.einsum("bkij,bkj->bki", covariance, self.moment_)
        arms = []
        for b, rng in enumerate(self.rngs):
            weights = np.stack(
                [rng.multivariate_normal(m, self.noise_scale**2 * c) for m, c in zip(mean[b], covariance[b])]
            )
            arms.append(int(np.argmax(weights @ features[b])))
        return np.array(arms)

    def update(self, features: np.ndarray, arms: np.ndarray, rewards: np.ndarray) -> None:
        rows = np.arange(len(arms))
        self.precision_[rows, arms] += np.einsum("bi,bj->bij", features, features)
        self.moment_[rows, arms] += rewards[:, None] * features


def shape_features(window: np.ndarray) -> np.ndarray:
    """``(B, N_l, N_s)`` -> ``(B, 1 + N_s)``: a constant and the unit-norm vector of the sensors' window means."""
    means = window.mean(axis=1)
    shape = means / np.maximum(np.linalg.norm(means, axis=1, keepdims=True), np.finfo(float).tiny)
    return np.concatenate([np.ones((len(window), 1)), shape], axis=1)


def episode(envs: ExperimentVectorEnv, seeds: list[int], agent: str) -> dict[str, np.ndarray]:
    """One episode of every seed under ``agent``: the pre-learning record, active windows, actions, rewards."""
    observation, info = envs.reset(seed=seeds)
    n_levels = int(envs.single_action_space.nvec[0])
    bindings = envs.bindings
    spec = PolicySpec(
        tuple(ActionFactor(a.name, len(a.levels)) for a in bindings.actions),
        tuple(s.name for s in bindings.sensors),
        bindings.samples,
    )
    random = RandomPolicy(spec, seeds)
    bandit = LinearThompsonSampling(n_levels, 1 + len(bindings.sensors), seeds)
    actions = random.initial_actions()
    recorded, taken, rewards = [], [], []
    for _ in range(envs.experiment.schedule.active):
        features = shape_features(observation)
        if agent == "thompson_sampling":
            actions = bandit.choose(features)[:, None]
        observation, reward, _, _, _ = envs.step(actions)
        if agent == "thompson_sampling":
            bandit.update(features, actions[:, 0], reward)
        recorded.append(observation)
        taken.append(actions.copy())
        rewards.append(reward)
        if agent == "random":
            actions, _ = random.act(observation, actions)
    return {
        "prelearning_windows": info["prelearning"]["windows"],  # (B, T, N_l, N_s)
        "prelearning_actions": info["prelearning"]["actions"],
        "windows": np.stack(recorded, axis=1),  # (B, T, N_l, N_s)
        "actions": np.stack(taken, axis=1),
        "level": np.stack(rewards, axis=1),
    }


def aif_encoder_levels(experiment, seeds: list[int], record: dict[str, np.ndarray]) -> np.ndarray:
    """o_E ``(B, T)`` of the active windows through the encoder the AIF agent fits on these pre-learning windows."""
    levels = tuple(len(a.levels) for a in experiment.action)
    settings = experiment.policy_settings()
    pre = record["prelearning_windows"]
    encoder = ActiveInferencePolicy(levels, pre.shape[3], pre.shape[2], settings, "aif", seeds)
    encoder.prelearn(np.swapaxes(pre, 0, 1), np.swapaxes(record["prelearning_actions"], 0, 1))
    return np.stack([encoder.encode(record["windows"][:, t])[1] for t in range(record["windows"].shape[1])], axis=1)


def aif_record(run_dir: Path, seeds: list[int]) -> dict[str, np.ndarray]:
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    out: dict[str, list] = {"prelearning_windows": [], "windows": [], "J_E_levels": []}
    for seed in seeds:
        rows = (log["seed"] == seed).to_numpy()
        pre = rows & (log["phase"] == "prelearning").to_numpy()
        active = rows & (log["phase"] == "active").to_numpy()
        out["prelearning_windows"].append(recorded[pre])
        out["windows"].append(recorded[active])
        out["J_E_levels"].append(log.loc[active, "obs_signal_norm"].to_numpy(dtype=float))
    return {key: np.stack(value) for key, value in out.items()}


def shortened(out: Path, prelearning: int, active: int) -> Path:
    document = tomllib.loads((REPO / "examples" / "pinball_beam.toml").read_text())
    document["fmu"][0]["path"] = str(REPO / "build" / "fmus" / "pinball_beam.fmu")
    document["schedule"].update(prelearning=prelearning, active=active)
    document["results"]["snapshot_every"] = 0
    path = out / "pinball_beam.toml"
    path.write_text(tomli_w.dumps(document))
    return path


def row(name: str, per_seed: dict[str, np.ndarray]) -> str:
    cells = []
    for key in ("J_E", "J_E_final", "level", "E(U)"):
        mean, lo, hi = confidence_interval(per_seed[key])
        digits = ".3g" if key == "E(U)" else ".3f"
        cells.append(f"{mean:{digits}} [{lo:{digits}}, {hi:{digits}}]")
    return f"| {name} | " + " | ".join(cells) + " |"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--prelearning", type=int, default=1000)
    parser.add_argument("--active", type=int, default=1000)
    parser.add_argument("--final", type=int, default=100, help="active steps at the end for J_E_final")
    parser.add_argument("--out", default="results/gym_baselines")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seeds))
    experiment_path = shortened(out, args.prelearning, args.active)
    run_dir = out / "aif"
    if not (run_dir / "summary.json").exists():
        command = [sys.executable, "-m", "cosim.cli", "run", str(experiment_path), "--policy", "aif"]
        command += ["--seeds", f"0-{args.seeds - 1}", "--out", str(run_dir), "--no-progress"]
        print("$ cogmech " + " ".join(command[3:]), flush=True)
        subprocess.run(command, check=True, cwd=REPO)
    envs = ExperimentVectorEnv(experiment_path, num_envs=len(seeds))
    per_agent = {}
    for agent in ("random", "thompson_sampling"):
        record = episode(envs, seeds, agent)
        record["J_E_levels"] = aif_encoder_levels(envs.experiment, seeds, record)
        per_agent[agent] = record
    aif = aif_record(run_dir, seeds)
    same = np.array_equal(aif["prelearning_windows"], per_agent["random"]["prelearning_windows"])
    print(f"AIF run and env episodes have the same pre-learning windows: {same}")
    # the env's reward of the AIF agent's windows: its percentiles were fitted on the same pre-learning windows
    envs.reset(seed=seeds)
    zero = np.zeros((len(seeds), 1), dtype=np.int64)
    aif["level"] = np.stack([envs.reward_function(aif["windows"][:, t], zero) for t in range(args.active)], axis=1)
    per_agent["aif"] = aif
    envs.close()
    print(f"\n{len(seeds)} seeds, {args.prelearning} pre-learning + {args.active} active interactions")
    print("| agent | J_E (AIF encoder) | J_E final | level (env reward) | E(U) (m^2) |")
    print("| --- | --- | --- | --- | --- |")
    scores = {}
    for agent, record in per_agent.items():
        scores[agent] = {
            "J_E": record["J_E_levels"].mean(axis=1),
            "J_E_final": record["J_E_levels"][:, -args.final :].mean(axis=1),
            "level": record["level"].mean(axis=1),
            "E(U)": np.mean(record["windows"] ** 2, axis=(1, 2, 3)),
        }
        print(row(agent, scores[agent]))
    from scipy import stats

    for other in ("random", "thompson_sampling"):  # paired: the same seeds, hence contexts and noise
        cells = []
        for key in ("J_E", "level", "E(U)"):
            a, b = scores["aif"][key], scores[other][key]
            cells.append(f"{key} {a.mean() / b.mean() - 1:+.1%} (p={stats.ttest_rel(a, b).pvalue:.2g})")
        print(f"aif / {other} - 1 (paired t-test): " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
