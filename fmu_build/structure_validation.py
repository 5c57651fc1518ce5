"""The structure ROM against its full-order model: sensor outputs for every support x case x stiffness point.

Cases: each ``[[load]]`` alone at its amplitude, the point mass's weight at each position,
the self-weight at its gravity. Stiffness points: k = 1, and the ends of every
multiplier's range (all corners for up to three multipliers; else each multiplier at its
ends with the others at 1, plus all low and all high). The FOM is a sparse direct solve
(SuperLU) of the full model on the support's free DOFs.

Measure per case and quantity (displacement, strain): ||y_rom - y_fom||_2 over the outputs
of that quantity, divided by max(||y_fom||_2, signal_floor x the largest ||y_fom||_2 of
that quantity and support) -- the floor keeps a case whose response is physically nil at
the sensors from turning round-off into a relative error (as the beam's report).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

CORNERS_UP_TO = 3  # multipliers for which every corner of the box is a validation point


def stiffness_points(ranges: np.ndarray) -> np.ndarray:
    """(Q, G) multiplier values: k = 1 first, then the range ends."""
    G = len(ranges)
    points = [np.ones(G)]
    if G and G <= CORNERS_UP_TO:
        points += [np.array(corner) for corner in itertools.product(*ranges)]
    elif G:
        for i in range(G):
            for end in ranges[i]:
                point = np.ones(G)
                point[i] = end
                points.append(point)
        points += [ranges[:, 0].copy(), ranges[:, 1].copy()]
    return np.array(points).reshape(len(points), G)


def case_names(inputs) -> list[str]:
    return [*(f"load {n}" for n in inputs.loads), *(f"mass at {p}" for p in inputs.positions), "self-weight"]


@dataclass
class FullOrderReference:
    points: np.ndarray  # (Q, G)
    outputs: np.ndarray  # (S, Q, m, C)

    @classmethod
    def compute(cls, model, inputs, groups: tuple[str, ...], points: np.ndarray, weight: float, gravity: float):
        forces = np.concatenate(
            [
                inputs.load_vectors * inputs.load_amplitudes[None, :],
                inputs.position_vectors * weight,
                gravity * inputs.self_weight[:, None],
            ],
            axis=1,
        )
        outputs = []
        for s in range(len(inputs.supports)):
            free = inputs.free(s, model.n_dofs)
            per_point = []
            for point in points:
                K = model.stiffness(dict(zip(groups, point)))
                u = np.zeros_like(forces)
                u[free] = spla.splu(K[free][:, free].tocsc()).solve(forces[free])
                per_point.append(inputs.output_rows @ u)
            outputs.append(np.stack(per_point))
        return cls(points, np.stack(outputs))


def rom_outputs(rom, inputs, points: np.ndarray, weight: float, gravity: float) -> np.ndarray:
    """The ROM's outputs shaped like ``FullOrderReference.outputs``."""
    return np.stack(
        [
            np.stack(
                [
                    rom.response(s, rom.right_hand_sides(s, inputs.load_amplitudes, weight, gravity), point)
                    for point in points
                ]
            )
            for s in range(len(rom.supports))
        ]
    )


def relative_errors(predicted: np.ndarray, reference: np.ndarray, quantities, signal_floor: float) -> np.ndarray:
    """(S, Q, C, quantities) errors by the measure above; 0 where the FOM and the ROM are both exactly 0."""
    kinds = sorted(set(quantities))
    errors = []
    for kind in kinds:
        rows = np.array([q == kind for q in quantities])
        difference = np.linalg.norm((predicted - reference)[:, :, rows], axis=2)  # (S, Q, C)
        norms = np.linalg.norm(reference[:, :, rows], axis=2)
        floor = signal_floor * norms.max(axis=(1, 2), keepdims=True)
        denominator = np.maximum(norms, floor)
        errors.append(np.divide(difference, denominator, out=np.zeros_like(difference), where=denominator > 0))
    return np.stack(errors, axis=-1)


def validation_report(rom, inputs, reference: FullOrderReference, errors: np.ndarray, options: dict) -> dict:
    kinds = sorted(set(inputs.quantities))
    names = case_names(inputs)
    cases = []
    for s, support in enumerate(rom.supports):
        for q, point in enumerate(reference.points):
            for c, case in enumerate(names):
                for k, kind in enumerate(kinds):
                    cases.append(
                        {
                            "support": support,
                            "multipliers": dict(zip(rom.groups, map(float, point))),
                            "case": case,
                            "quantity": kind,
                            "relative_error": float(errors[s, q, c, k]),
                            "passed": bool(errors[s, q, c, k] <= options["tolerance"]),
                        }
                    )
    return {
        "modes": rom.n_modes,
        "supports": list(rom.supports),
        "frequencies_hz": {
            support: (np.sqrt(np.maximum(rom.omega2[s], 0.0)) / (2 * np.pi)).tolist()
            for s, support in enumerate(rom.supports)
        },
        "error_measure": (
            "per case and quantity: ||y_rom - y_fom||_2 over the outputs of that quantity, divided by "
            "max(||y_fom||_2, signal_floor * the largest ||y_fom||_2 of that quantity and support)"
        ),
        **options,
        "max_relative_error": {kind: float(errors[..., k].max()) for k, kind in enumerate(kinds)},
        "max_relative_error_per_support": {
            support: {kind: float(errors[s, ..., k].max()) for k, kind in enumerate(kinds)}
            for s, support in enumerate(rom.supports)
        },
        "passed": bool(np.all(errors <= options["tolerance"])),
        "cases": cases,
    }
