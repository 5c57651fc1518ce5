"""ROM-vs-FOM validation of the portal frame: acceleration windows at every stiffness case.

Cases: the 25 (k_c, k_b) pairs of the agent's levels and ``random_points`` continuous
pairs drawn in the admissible square, times the three loads acting alone at their paper
amplitudes, times two consecutive 1 s windows at 100 Hz: the first from rest, the second
continuing from the state the first left. FOM and ROM are integrated with the same
Newmark rule (``newmark.NewmarkIntegrator``, identical to ``rom.newmark_step``), so the
difference is the reduction's alone. Measure per window: ||Y_rom - Y_fom||_F / ||Y_fom||_F
over its 100 samples x 3 accelerometers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmu_build.newmark import NewmarkIntegrator, NewmarkStates

WINDOWS = ("from_rest", "continued")


def validation_points(options) -> tuple[np.ndarray, np.ndarray]:
    """(k_c, k_b) pairs: the agent's 25 level pairs and ``random_points`` uniform draws in the range."""
    levels = np.asarray(options.stiffness_levels, dtype=float)
    grid = np.array([(k_c, k_b) for k_c in levels for k_b in levels])
    lo, hi = options.stiffness_range
    random = np.random.default_rng(options.seed).uniform(lo, hi, size=(options.random_points, 2))
    return grid, random


def simulate_windows(mass, damping, stiffness, loads, output_rows, options) -> np.ndarray:
    """Acceleration windows (windows, cases, samples, outputs) of every load column, from rest."""
    integrator = NewmarkIntegrator(mass, damping, stiffness, loads, options.load_frequency, options.integration_step)
    state = NewmarkStates.at_rest(loads.shape[0], loads.shape[1])
    windows = []
    for _ in WINDOWS:
        samples, state = integrator.window(state, options.sample_step, options.window_samples, output_rows)
        windows.append(samples)
    return np.stack(windows)


@dataclass
class FrameReference:
    """FOM acceleration windows at the validation points."""

    grid: np.ndarray  # (25, 2)
    random: np.ndarray  # (R, 2)
    amplitudes: np.ndarray  # (3,), N
    windows: np.ndarray  # (points, windows, loads, samples, outputs), m/s^2
    options: object

    @property
    def points(self) -> np.ndarray:
        return np.vstack([self.grid, self.random])

    @classmethod
    def compute(cls, fom) -> FrameReference:
        o = fom.options
        grid, random = validation_points(o)
        amplitudes = fom.amplitudes()
        loads = fom.load_vectors * amplitudes[None, :]  # each load alone: one column per case
        windows = [
            simulate_windows(fom.mass, fom.damping(k_c, k_b), fom.stiffness(k_c, k_b), loads, fom.sensor_rows, o)
            for k_c, k_b in np.vstack([grid, random])
        ]
        return cls(grid, random, amplitudes, np.stack(windows), o)


def rom_windows(rom, reference: FrameReference) -> np.ndarray:
    """The ROM's windows at the reference's points, shaped like ``reference.windows``."""
    identity = np.eye(rom.n_modes)
    loads = rom.load_shapes.T * reference.amplitudes[None, :]
    return np.stack(
        [
            simulate_windows(identity, rom.damping(k_c, k_b), rom.stiffness(k_c, k_b), loads, rom.output_matrix, reference.options)
            for k_c, k_b in reference.points
        ]
    )


def frame_report(rom, reference: FrameReference) -> dict:
    """Per case relative L2 error of the acceleration windows, and pass/fail against the tolerance."""
    o = reference.options
    predicted = rom_windows(rom, reference)
    difference = np.linalg.norm(predicted - reference.windows, axis=(-2, -1))
    scale = np.linalg.norm(reference.windows, axis=(-2, -1))
    errors = difference / scale  # (points, windows, loads)
    max_abs = np.abs(predicted - reference.windows).max(axis=(-2, -1))
    cases = []
    n_grid = len(reference.grid)
    loads = tuple(rom.loads)
    for p, (k_c, k_b) in enumerate(reference.points):
        for w, window in enumerate(WINDOWS):
            for j, load in enumerate(loads):
                cases.append(
                    {
                        "k_c": float(k_c),
                        "k_b": float(k_b),
                        "on_grid": bool(p < n_grid),
                        "load": load,
                        "amplitude_N": float(reference.amplitudes[j]),
                        "window": window,
                        "relative_l2_error": float(errors[p, w, j]),
                        "max_abs_error_m_s2": float(max_abs[p, w, j]),
                        "fom_rms_m_s2": float(scale[p, w, j] / np.sqrt(o.window_samples * len(rom.outputs))),
                        "passed": bool(errors[p, w, j] <= o.tolerance),
                    }
                )
    return {
        "structure": "portal_frame",
        **{k: v for k, v in rom.metadata.items() if k != "structure"},
        "modes": rom.n_modes,
        "loads": list(loads),
        "error_measure": "per window: ||Y_rom - Y_fom||_F / ||Y_fom||_F over 100 samples x 3 accelerometers",
        "tolerance": o.tolerance,
        "max_relative_error": float(errors.max()),
        "max_relative_error_per_load": {load: float(errors[:, :, j].max()) for j, load in enumerate(loads)},
        "max_relative_error_per_window": {window: float(errors[:, w].max()) for w, window in enumerate(WINDOWS)},
        "rayleigh_alpha_per_s": rom.rayleigh_alpha,
        "rayleigh_beta_s": rom.rayleigh_beta,
        "passed": bool(np.all(errors <= o.tolerance)),
        "cases": cases,
    }
