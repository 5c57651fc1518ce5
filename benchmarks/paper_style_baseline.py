"""CPU time per seed-interaction: a paper-style pipeline against ``cogmech run``, Pinball beam.

Run by hand (not a test; the baseline at 32 seeds takes several CPU minutes):

    .venv/bin/python -m benchmarks.paper_style_baseline [--seeds 0-31] [--rounds 1]
    .venv/bin/python -m benchmarks.paper_style_baseline --prelearning 200 --active 200  # shorter
    .venv/bin/python -m benchmarks.paper_style_baseline batch-sizes  # cogmech run per batch size

The paper-style pipeline is what the paper's authors would run (Methods): the same case as
``examples/pinball_beam.toml`` (contexts, positions, sensors, noise, schedule, agent
settings), the seeds one after another, and for each seed and window a solve of the
DOLFINx full-order model (``fmu_build.pinball_beam.BeamFOM``, its LU factor of each support
kept, as anyone would), the master's noise, the reservoir in float64 NumPy, scikit-learn's
MiniBatchKMeans, the per-cluster percentiles, and a ``pymdp.legacy`` agent per seed
(infer_states, infer_policies, sample_action with alpha 16, update_A with lr 0.6: the
agent's defaults). It uses one BLAS thread, so that spinning library threads do not
inflate its CPU time (that can only make it cheaper, never dearer).

Both pipelines run as child processes, interleaved round by round; CPU time is the child's
user + system time (``resource.getrusage(RUSAGE_CHILDREN)``, worker processes included).

- whole run: everything the process does, fixed costs included (imports, assembling the
  FOM or loading the FMUs, compilations, the encoder's fits, writing the step log);
- active phase alone: both measured inside the run, for ``cogmech run`` its process's CPU
  in the active phase (``phase_cpu_seconds`` of its ``summary.json``), for the baseline the
  CPU time of its active loops. (Before, cogmech's was the run minus the same run with
  ``active = 0``: the difference of two runs, as noisy as both together.)

Each is divided by seeds x interactions (of the phase) and the ratio baseline / cogmech
printed, with the load average at the start of each round. Every round runs ``cogmech run``
once before and once after the baseline and takes their mean: the baseline's minutes and
cogmech's seconds then sample the host's speed over the same stretch of time. ``cogmech run`` uses the JAX
compilation cache as a repeated run does (``--cold-cache`` points it at an empty one).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "pinball_beam.toml"


def child_cpu(command: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    """Run ``command``; its CPU seconds (user + system, its children included) and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=REPO)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), done.stdout


# ---- the paper-style pipeline (runs in a child: ``-m benchmarks.paper_style_baseline baseline ...``) --------


class BeamCase:
    """What the experiment file says, read without the FMU: contexts, positions, sensors, noise, schedule."""

    def __init__(self, path: Path, prelearning: int, active: int):
        from fmu_build.pinball_beam import OUTPUT_NAMES, SUPPORTS

        document = tomllib.loads(path.read_text())
        context = document["context"]
        self.context_names = list(context["values"])
        self.supports = [SUPPORTS[int(context["values"][n]["support"])] for n in self.context_names]
        self.switching_probability = float(context["switching_probability"])
        self.initial_context = self.context_names.index(context["initial"])
        (action,) = document["action"]
        self.positions = np.asarray(action["levels"], dtype=float)  # m
        self.channels = [OUTPUT_NAMES.index(s["output"]) for s in document["sensor"]]
        self.noise = np.array([float(s.get("noise", 0.05)) for s in document["sensor"]])
        self.samples = int(document["window"]["samples"])
        self.prelearning, self.active = prelearning, active
        self.settings = {k: document.get(k, {}) for k in ("encoder", "agent", "schedule", "metric")}


def draw_reservoir(seed: int, n_neurons: int, n_sensors: int, radius: float, density: float):
    """W_i and W_r as the paper describes them, float64: uniform [-1, 1], W_r sparse and rescaled."""
    rng = np.random.default_rng(seed)
    w_in = rng.uniform(-1.0, 1.0, (n_neurons, n_sensors))
    w_rec = rng.uniform(-1.0, 1.0, (n_neurons, n_neurons)) * (rng.random((n_neurons, n_neurons)) < density)
    return w_in, w_rec * (radius / np.max(np.abs(np.linalg.eigvals(w_rec))))


def reservoir_features(windows: np.ndarray, w_in: np.ndarray, w_rec: np.ndarray) -> np.ndarray:
    """mean_l h_l^2 of standardised windows ``(W, N_l, N_s)``, the W windows side by side."""
    h = np.zeros((windows.shape[0], w_rec.shape[0]))
    total = np.zeros_like(h)
    for sample in np.moveaxis(windows, 1, 0):
        h = np.tanh(sample @ w_in.T + h @ w_rec.T)
        total += h * h
    return total / windows.shape[1]


class PaperStyleSeed:
    """One seed's whole run: FOM windows, NumPy reservoir, k-means, percentiles, a pymdp.legacy agent."""

    def __init__(self, case: BeamCase, fom, seed: int):
        from cosim.master.hidden_context import HiddenContext
        from cosim.master.seeding import SeedStreams

        self.case, self.fom, self.seed = case, fom, seed
        self.streams = SeedStreams.from_seed(seed)
        self.context = HiddenContext(
            len(case.supports), case.switching_probability, case.initial_context, [self.streams.context]
        )

    def window(self, level: int) -> np.ndarray:
        """One window ``(N_l, N_s)``: the FOM solved for the current support and position, plus the noise."""
        from cosim.master.sensor_noise import add_sensor_noise

        support = self.case.supports[self.context.current[0]]
        clean = self.fom.sensor_response(support, [self.case.positions[level]])[0, self.case.channels]
        return add_sensor_noise(np.tile(clean, (self.case.samples, 1)), self.case.noise, self.streams.noise)

    def prelearn(self) -> None:
        """Random actions, then the encoder fitted on the pre-learning windows."""
        from sklearn.cluster import MiniBatchKMeans

        from agent.settings import parse_settings

        settings = parse_settings(self.case.settings, (len(self.case.positions),))
        self.settings = settings
        windows = []
        for t in range(self.case.prelearning):
            if t > 0:
                self.context.advance()
            windows.append(self.window(int(self.streams.prelearning_actions.integers(len(self.case.positions)))))
        windows = np.stack(windows)
        self.mean, self.scale = windows.mean(axis=(0, 1)), windows.std(axis=(0, 1))
        e = settings.encoder
        self.w_in, self.w_rec = draw_reservoir(
            self.seed, e.reservoir_size, windows.shape[2], e.spectral_radius, e.density
        )
        features = reservoir_features((windows - self.mean) / self.scale, self.w_in, self.w_rec)
        kmeans = MiniBatchKMeans(
            settings.agent.context_slots, batch_size=e.kmeans_batch_size, n_init=e.kmeans_n_init, random_state=self.seed
        )
        self.centroids = kmeans.fit(features).cluster_centers_
        clusters = self.cluster(features)
        energy = np.mean(windows**2, axis=(1, 2))
        percentiles = [e.lower_percentile, e.upper_percentile]
        self.bounds = np.array(
            [np.percentile(energy[clusters == c] if (clusters == c).any() else energy, percentiles)
             for c in range(settings.agent.context_slots)]
        )  # fmt: skip

    def cluster(self, features: np.ndarray) -> np.ndarray:
        distance = np.linalg.norm(features[:, None, :] - self.centroids[None], axis=-1)
        inverse = 1.0 / np.maximum(distance, np.finfo(float).tiny)
        return np.argmax(inverse / inverse.sum(axis=1, keepdims=True), axis=1)

    def observe(self, window: np.ndarray) -> list[int]:
        """o_ctx (0-based) and o_E - 1 of one window."""
        features = reservoir_features(((window - self.mean) / self.scale)[None], self.w_in, self.w_rec)
        c = int(self.cluster(features)[0])
        lower, upper = self.bounds[c]
        fraction = np.clip((np.mean(window**2) - lower) / max(upper - lower, np.finfo(float).tiny), 0.0, 1.0)
        level = max(int(np.ceil(self.settings.encoder.signal_levels * fraction)), 1)
        return [c, level - 1]

    def legacy_agent(self):
        from pymdp.legacy import utils
        from pymdp.legacy.agent import Agent

        from agent.generative_model import GenerativeModel

        a = self.settings.agent
        model = GenerativeModel.from_settings(a, (len(self.case.positions),), self.settings.encoder.signal_levels)
        A = [m[0] for m in model.observation_model([self.seed])]

        def arrays(xs):
            return utils.obj_array_from_list([np.asarray(x, dtype=float) for x in xs])

        return Agent(
            A=arrays(A),
            B=arrays(model.transition_model()),
            C=arrays(model.preferences()),
            D=arrays(model.initial_beliefs()),
            pA=arrays(model.observation_prior(A)),
            A_factor_list=model.A_dependencies,
            gamma=a.gamma,
            alpha=a.action_precision,
            use_utility=True,
            use_states_info_gain=True,
            use_param_info_gain=True,
            action_selection="stochastic",
            lr_pA=a.learning_rate,
            inference_algo="VANILLA",
            inference_params={"num_iter": a.inference_iterations, "dF": 1.0, "dF_tol": 0.0, "compute_vfe": True},
        )

    def act(self) -> None:
        """Active operation: perceive, plan, act, learn, one window after another."""
        agent = self.legacy_agent()
        level = int(self.settings.agent.initial_levels[0])
        for _ in range(self.case.active):
            self.context.advance()
            observation = self.observe(self.window(level))
            agent.infer_states(observation)
            agent.infer_policies()
            level = int(agent.sample_action()[0])
            agent.update_A(observation)


def run_baseline(args) -> None:
    """The child: every seed in turn; prints its phase CPU seconds as JSON."""
    from threadpoolctl import threadpool_limits

    start = time.process_time()
    with threadpool_limits(limits=1):
        import pymdp.legacy.agent  # noqa: F401  (an import is a fixed cost, as for cogmech)
        import sklearn.cluster  # noqa: F401

        from fmu_build.pinball_beam import BeamFOM

        case = BeamCase(Path(args.experiment), args.prelearning, args.active)
        fom = BeamFOM()
        fixed = time.process_time() - start
        prelearning = active = 0.0
        for seed in parse_seeds(args.seeds):
            one = PaperStyleSeed(case, fom, seed)
            t0 = time.process_time()
            one.prelearn()
            t1 = time.process_time()
            one.act()
            prelearning, active = prelearning + t1 - t0, active + time.process_time() - t1
    print(json.dumps({"fixed": fixed, "prelearning": prelearning, "active": active}))


# ---- the comparison ----------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi or lo) + 1))
    return seeds


def experiment_copy(directory: Path, prelearning: int, active: int) -> Path:
    """The example with its FMU path made absolute and the schedule set."""
    text = EXAMPLE.read_text().replace('path = "../build/fmus/', f'path = "{REPO}/build/fmus/')
    text = text.replace("prelearning = 1000", f"prelearning = {prelearning}").replace(
        "active = 1000", f"active = {active}"
    )
    path = directory / f"pinball_beam_{prelearning}_{active}.toml"
    path.write_text(text)
    return path


def cogmech_cpu(experiment: Path, seeds: str, out: Path, env: dict[str, str]) -> tuple[float, float]:
    """CPU seconds of a ``cogmech run`` process, and of its active phase as the run's summary gives it."""
    command = [sys.executable, "-m", "cosim.cli", "run", str(experiment), "--seeds", seeds]
    cpu, _ = child_cpu([*command, "--out", str(out), "--no-progress"], env)
    summary = json.loads((out / "summary.json").read_text())
    return cpu, summary["phase_cpu_seconds"]["active"]


def compare(args) -> None:
    seeds = parse_seeds(args.seeds)
    interactions = args.prelearning + args.active
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    rows = []
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        if args.cold_cache:
            env["COGMECH_CACHE_DIR"] = str(scratch / "cache")
        full = experiment_copy(scratch, args.prelearning, args.active)
        baseline_command = [sys.executable, "-m", "benchmarks.paper_style_baseline", "baseline", "--seeds", args.seeds]
        baseline_command += ["--experiment", str(EXAMPLE), "--prelearning", str(args.prelearning)]
        baseline_command += ["--active", str(args.active)]
        for r in range(args.rounds):
            load = os.getloadavg()[0]
            # cogmech's run is seconds, the baseline minutes: one run on each side of it, so that
            # both sides sample the host over the same stretch (its speed drifts 20-30 % an hour)
            before = cogmech_cpu(full, args.seeds, scratch / f"run{r}a", env)
            theirs, printed = child_cpu(baseline_command, env)
            after = cogmech_cpu(full, args.seeds, scratch / f"run{r}b", env)
            ours, ours_active = ((a + b) / 2 for a, b in zip(before, after))
            phases = json.loads(printed.strip().splitlines()[-1])
            rows.append((load, ours, ours_active, theirs, phases["active"]))
            print(f"round {r}: load {load:.2f}; cogmech {before[0]:.1f} and {after[0]:.1f} s (active {before[1]:.1f} "
                  f"and {after[1]:.1f} s), paper-style {theirs:.1f} s (fixed {phases['fixed']:.1f}, pre-learning "
                  f"{phases['prelearning']:.1f}, active {phases['active']:.1f}): whole run {theirs / ours:.1f}x, "
                  f"active {phases['active'] / ours_active:.1f}x", flush=True)  # fmt: skip
    load, ours, ours_active, theirs, theirs_active = (float(np.median(column)) for column in zip(*rows))
    whole_ratios = [row[3] / row[1] for row in rows]
    active_ratios = [row[4] / row[2] for row in rows]
    per = 1e3 / (len(seeds) * interactions)
    per_active = 1e3 / (len(seeds) * args.active)
    print(f"{len(seeds)} seeds x ({args.prelearning} + {args.active}) interactions, CPU ms per seed-interaction "
          f"(medians of {args.rounds} rounds, load {load:.2f}):")  # fmt: skip
    print(
        f"  whole run:    cogmech {ours * per:.3f}, paper-style {theirs * per:.3f}, ratio {theirs / ours:.1f}x "
        f"(median of the rounds' ratios {np.median(whole_ratios):.1f}x)"
    )
    print(
        f"  active phase: cogmech {ours_active * per_active:.3f}, paper-style {theirs_active * per_active:.3f}, "
        f"ratio {theirs_active / ours_active:.1f}x (median of the rounds' ratios {np.median(active_ratios):.1f}x)"
    )


def batch_sizes(args) -> None:
    """``cogmech run``'s CPU per seed-interaction at each batch size: what a sweep task costs per seed."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    sizes = [int(b) for b in args.batch_sizes.split(",")]
    startup, _ = child_cpu([sys.executable, "-c", "import agent.policy, cosim.master.run"], env)
    cpu: dict[int, list[float]] = {b: [] for b in sizes}
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        experiment = experiment_copy(scratch, args.prelearning, args.active)
        for r in range(args.rounds):
            for b in sizes:
                cpu[b].append(cogmech_cpu(experiment, f"0-{b - 1}", scratch / f"b{b}-{r}", env)[0])
    interactions = args.prelearning + args.active
    print(f"load {os.getloadavg()[0]:.2f}; imports alone {startup:.1f} s CPU (paid once per sweep worker)")
    print("batch  CPU s  ms per seed-interaction  (without the imports)")
    for b in sizes:
        total = float(np.median(cpu[b]))
        per = 1e3 / (b * interactions)
        print(f"{b:5d} {total:6.1f}  {total * per:.3f}  ({(total - startup) * per:.3f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", nargs="?", default="compare", choices=("compare", "baseline", "batch-sizes"))
    parser.add_argument("--batch-sizes", default="8,16,25,32,50,64", help="for batch-sizes: the batches to run")
    parser.add_argument("--seeds", default="0-31")
    parser.add_argument("--prelearning", type=int, default=1000)
    parser.add_argument("--active", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--cold-cache", action="store_true", help="cogmech run with an empty JAX compilation cache")
    parser.add_argument("--experiment", default=str(EXAMPLE), help=argparse.SUPPRESS)
    args = parser.parse_args()
    {"compare": compare, "baseline": run_baseline, "batch-sizes": batch_sizes}[args.mode](args)


if __name__ == "__main__":
    main()
