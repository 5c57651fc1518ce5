"""Time one batched agent step for beam-sized and frame-sized agents, at batch 1 and 64.

Run by hand (not a test):  .venv/bin/python benchmarks/agent_step.py [--repeats 30]

For each case it reports, as medians over ``--repeats`` calls after a warm-up call that
compiles: ``prelearn`` (fitting the encoder on ``--prelearning`` windows, once), ``step`` (the jitted
perception-policy-learning-action step alone),
``encode`` (standardiser + 400-neuron reservoir + clusters + signal norm) and ``act``
(everything the master waits for, report included). Timings on a shared machine are noisy.

Beam: 1 action factor of 10 levels, 3 context slots, 3 sensors, 10 samples per window.
Frame: 2 action factors of 5 levels, 3 slots, 3 sensors, 100 samples, identity observations.
"""

from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

import numpy as np

from agent import ActiveInferencePolicy

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _case(name: str) -> dict:
    """The shapes and the [agent] section of a case study's experiment file."""
    document = tomllib.loads((EXAMPLES / name).read_text())
    return {
        "action_levels": tuple(len(a["levels"]) for a in document["action"]),
        "samples": document["window"]["samples"],
        "settings": {"agent": document["agent"]},
    }


CASES = {"beam": _case("pinball_beam.toml"), "frame": _case("portal_frame.toml")}


def _median_seconds(call, repeats: int) -> float:
    call()  # compile
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench(case: str, batch: int, repeats: int, prelearning: int) -> dict[str, float]:
    spec = CASES[case]
    rng = np.random.default_rng(0)
    levels = spec["action_levels"]
    policy = ActiveInferencePolicy(levels, 3, spec["samples"], spec["settings"], "aif", list(range(batch)))
    actions = np.stack([rng.integers(0, n, (prelearning, batch)) for n in levels], axis=-1)
    gain = 1.0 + actions.sum(-1)[..., None, None]
    start = time.perf_counter()
    policy.prelearn(gain * rng.standard_normal((prelearning, batch, spec["samples"], 3)), actions)
    prelearn_seconds = time.perf_counter() - start
    window = rng.standard_normal((batch, spec["samples"], 3))
    state = {"action": policy.initial_actions()}

    def act():
        state["action"], _ = policy.act(window, state["action"])

    import jax.numpy as jnp

    from agent.aif_step import step

    cluster, level, _ = policy.encode(window)
    observations = [jnp.asarray(cluster), jnp.asarray(level - 1)] + [
        jnp.asarray(state["action"][:, policy.model.factor_index(m.name)]) for m in policy.model.modalities[2:]
    ]
    qs = [jnp.asarray(q, jnp.float32) for q in policy._qs]
    pD = [jnp.asarray(p, jnp.float32) for p in policy._pD]
    full_actions = jnp.zeros((batch, len(levels) + 1), int)

    def jitted_step():
        result = step(
            policy._agent,
            qs,
            full_actions,
            jnp.asarray(False),
            observations,
            pD,
            policy._next_keys(),
            jnp.asarray(0.6),
            jnp.asarray(1.0),
            **policy._static_step_arguments(),
        )
        result.action.block_until_ready()

    return {
        "prelearn": prelearn_seconds,
        "step": _median_seconds(jitted_step, repeats),
        "encode": _median_seconds(lambda: policy.encode(window), repeats),
        "act": _median_seconds(act, repeats),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--prelearning", type=int, default=100, help="pre-learning windows to fit the encoder")
    parser.add_argument("--batches", default="1,64")
    parser.add_argument("--cases", default="beam,frame")
    args = parser.parse_args()
    print(
        f"{'case':6} {'batch':>5} {'step ms':>9} {'encode ms':>10} {'act ms':>8} {'prelearn s':>11}"
        f"  (T = {args.prelearning})"
    )
    for case in args.cases.split(","):
        for batch in (int(b) for b in args.batches.split(",")):
            t = bench(case, batch, args.repeats, args.prelearning)
            print(
                f"{case:6} {batch:5d} {1e3 * t['step']:9.2f} {1e3 * t['encode']:10.2f} {1e3 * t['act']:8.2f} "
                f"{t['prelearn']:11.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
