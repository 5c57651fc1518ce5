"""Record what the agent does on the synthetic world, to hold a later implementation to it.

    PYTHONPATH=<a checkout> python tests/agent_reference/record.py OUT.npz

Three runs through the policy seam alone (so any version of the agent runs it): the beam's
shape with 400 neurons (3 seeds), the beam with 5 slots and model reduction (2 seeds),
and the frame's shape (2 seeds, 100 samples per window). ``main_0fdb84f.npz`` was recorded
with the agent of commit 0fdb84f, before the window pipeline; tests/agent/test_window_pipeline.py
compares the current agent with it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from agent_synthetic_environment import SyntheticContexts

from agent import ActiveInferencePolicy

BEAM = {"controlled_factors": ["mass_position"], "preferences": {"signal_norm": {"scale": 1.0, "exponent": 1.0}}}
FRAME = {
    "controlled_factors": ["k_c", "k_b"],
    "initial_levels": [2, 2],
    "identity_observations": ["k_c", "k_b"],
    "preferences": {
        "signal_norm": {"scale": -1.0, "exponent": 1.3},
        "k_c": {"scale": -1.0, "exponent": 0.6},
        "k_b": {"scale": -1.0, "exponent": 0.6},
    },
}
RUNS = {
    "beam": ({"agent": BEAM}, (10,), [0, 1, 2], 10),
    "beam_reduction": (
        {
            "agent": {**BEAM, "context_slots": 5},
            "schedule": {"model_reduction": {"step": 25, "factor": "mass_position", "remove": 4}},
        },
        (10,),
        [7, 8],
        10,
    ),
    "frame": ({"agent": FRAME}, (5, 5), [0, 1], 100),
}
PRELEARNING, ACTIVE = 80, 40


def record(settings: dict, levels: tuple[int, ...], seeds: list[int], samples: int) -> dict[str, np.ndarray]:
    """Actions applied ``(B, T, F)`` and every report column ``(B, T, ...)`` over ACTIVE windows."""
    world = SyntheticContexts(seeds, samples_per_window=samples)
    windows, world_actions, _ = world.prelearning(PRELEARNING)
    rng = np.random.default_rng(4)
    prelearning_actions = np.stack([rng.integers(0, n, world_actions.shape[:2]) for n in levels], axis=-1)
    policy = ActiveInferencePolicy(levels, 3, samples, settings, "aif", seeds)
    policy.prelearn(windows, prelearning_actions)
    action, applied, reports = policy.initial_actions(), [], []
    for _ in range(ACTIVE):
        window = world.step(action.sum(axis=1) % world.n_actions)  # the world's 4 responses, any action grid
        applied.append(action.copy())
        action, report = policy.act(window, action)
        reports.append(report)
    columns = {key: np.stack([r[key] for r in reports], axis=1) for key in reports[0]}
    return {"actions": np.stack(applied, axis=1), **columns}


def main(out: str) -> None:
    arrays = {f"{run}/{key}": value for run, args in RUNS.items() for key, value in record(*args).items()}
    np.savez_compressed(out, **arrays)


if __name__ == "__main__":
    main(sys.argv[1])
