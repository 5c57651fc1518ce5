"""Mesh convergence of the two full-order models: how far the paper's default meshes are from converged.

Run by hand (about five minutes on two cores, 2 GB):

    .venv/bin/python -m benchmarks.mesh_convergence [--out results.json] [--quick]

Beam: against Euler-Bernoulli (E I, L = 1 m, clamped at x = 0 unless stated): cantilever
deflection at the tip and bottom-fibre strain at x = 0.5 m under the 1 kg patch at 0.95 m,
first bending frequency; doubly clamped midspan deflection under the patch at 0.5 m.
Frame: there is no closed form, so each quantity is compared with the finest model: the
first two frequencies, the first two in-plane frequencies, and the steady-state 10 Hz
acceleration amplitude at the three accelerometers for each load alone (complex harmonic
solve of (K - w^2 M + i w C) X = b, the same Rayleigh damping).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

E, RHO, L, W, H, FORCE = 70e9, 2700.0, 1.0, 0.04, 0.01, 9.81
INERTIA = W * H**3 / 12


def eb_cantilever_deflection(x, patch=(0.9, 1.0)):
    a = np.linspace(*patch, 4001)
    influence = np.where(x <= a, x**2 * (3 * a - x) / 6, a**2 * (3 * x - a) / 6) / (E * INERTIA)
    return -np.trapezoid(influence, a) * FORCE / (patch[1] - patch[0])


def eb_cantilever_strain(x, patch=(0.9, 1.0)):
    a = np.linspace(*patch, 4001)
    moment = np.trapezoid(np.where(a > x, a - x, 0.0), a) * FORCE / (patch[1] - patch[0])
    return -moment * (H / 2) / (E * INERTIA)


def eb_clamped_midspan(patch=(0.45, 0.55)):
    a = np.linspace(*patch, 4001)
    b, x = L - a, 0.5
    influence = np.where(
        x <= a,
        b**2 * x**2 * (3 * a * L - (3 * a + b) * x),
        a**2 * (L - x) ** 2 * (3 * b * L - (3 * b + a) * (L - x)),
    ) / (6 * E * INERTIA * L**3)
    return -np.trapezoid(influence, a) * FORCE / (patch[1] - patch[0])


def beam_row(cells, degree):
    from fmu_build.fem import point_rows
    from fmu_build.pinball_beam import BeamFOM, BeamOptions

    started = time.perf_counter()
    fom = BeamFOM(BeamOptions(cells=cells, degree=degree))
    u = fom.displacements("left_clamped", [0.95], gravity=0.0)  # the patch load alone
    tip = float((point_rows(fom.V, [[L, W / 2, H / 2]], [2]) @ u)[0, 0])
    strain = float((fom.sensor_rows @ u)[4, 0])
    midspan = float(fom.sensor_response("doubly_clamped", [0.5], gravity=0.0)[0, 1])
    omega2, _ = fom.modes("left_clamped", 1)
    f1 = np.sqrt(omega2[0]) / (2 * np.pi)
    f1_eb = 1.875104**2 / (2 * np.pi) * np.sqrt(E * INERTIA / (RHO * W * H * L**4))
    return {
        "cells": list(cells),
        "degree": degree,
        "dofs": fom.n_dofs,
        "tip_deflection_over_eb": tip / eb_cantilever_deflection(L),
        "strain_x050_over_eb": strain / eb_cantilever_strain(0.5),
        "clamped_midspan_over_eb": midspan / eb_clamped_midspan(),
        "first_frequency_hz": f1,
        "first_frequency_over_eb": f1 / f1_eb,
        "seconds": time.perf_counter() - started,
    }


def frame_row(mesh_size, degree):
    import scipy.sparse.linalg as spla

    from fmu_build.modal import lowest_modes
    from fmu_build.portal_frame import FrameFOM, FrameOptions

    started = time.perf_counter()
    fom = FrameFOM(FrameOptions(mesh_size=mesh_size, degree=degree))
    omega2, modes = lowest_modes(fom.stiffness(1.0, 1.0), fom.mass, 6)
    full = np.zeros((fom.n_dofs_total, modes.shape[1]))
    full[fom.free] = modes
    out_of_plane = (full.reshape(-1, 3, modes.shape[1])[:, 2] ** 2).sum(axis=0)  # modes are M-normalised, share ~ z
    total = (full**2).sum(axis=0)
    in_plane = np.flatnonzero(out_of_plane / total < 0.5)
    frequencies = np.sqrt(omega2) / (2 * np.pi)
    w = 2 * np.pi * fom.options.load_frequency
    dynamic = (fom.stiffness(1.0, 1.0) - w**2 * fom.mass + 1j * w * fom.damping(1.0, 1.0)).tocsc()
    response = spla.spsolve(dynamic, (fom.load_vectors * fom.amplitudes()).astype(complex))
    amplitude = np.abs(-(w**2) * (fom.sensor_rows @ response))  # (sensors, loads), m/s^2
    return {
        "mesh_size_m": mesh_size,
        "degree": degree,
        "dofs": fom.n_dofs_total,
        "frequencies_hz": frequencies[:2].tolist(),
        "in_plane_frequencies_hz": frequencies[in_plane[:2]].tolist(),
        "acceleration_amplitude_10hz": amplitude.tolist(),
        "rayleigh_alpha": fom.rayleigh_alpha,
        "rayleigh_beta": fom.rayleigh_beta,
        "seconds": time.perf_counter() - started,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the tables as JSON here")
    parser.add_argument("--quick", action="store_true", help="skip the largest models")
    args = parser.parse_args()

    # locking follows the cells' length-to-thickness ratio, so refinement goes along x first
    beam_cases = [((20, 4, 3), 1), ((40, 8, 6), 1), ((80, 8, 6), 1), ((160, 8, 6), 1)]
    beam_cases += [((20, 4, 3), 2), ((40, 4, 3), 2), ((80, 4, 3), 2)]
    frame_cases = [(0.055, 1), (0.04, 1), (0.03, 1), (0.02, 1), (0.012, 1), (0.055, 2), (0.04, 2), (0.03, 2), (0.02, 2)]
    if args.quick:
        beam_cases = [c for c in beam_cases if np.prod(c[0]) * c[1] ** 3 <= 4000]
        frame_cases = [c for c in frame_cases if c[0] >= 0.03]

    beam = []
    print("beam (Euler-Bernoulli ratios)")
    print("| cells | degree | DOFs | tip deflection | strain x=0.5 | clamped midspan | f1 (Hz) | f1 ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for cells, degree in beam_cases:
        row = beam_row(cells, degree)
        beam.append(row)
        print(
            f"| {'x'.join(map(str, cells))} | {degree} | {row['dofs']} | {row['tip_deflection_over_eb']:.4f} | "
            f"{row['strain_x050_over_eb']:.4f} | {row['clamped_midspan_over_eb']:.4f} | "
            f"{row['first_frequency_hz']:.3f} | {row['first_frequency_over_eb']:.4f} |",
            flush=True,
        )

    frame = [frame_row(h, degree) for h, degree in frame_cases]
    finest = frame[-1]
    print(
        "\nframe (relative to the finest model, "
        f"h = {finest['mesh_size_m']} m, degree {finest['degree']}, {finest['dofs']} DOFs)"
    )
    print("| h (m) | degree | DOFs | f1, f2 (Hz) | in-plane f1, f2 (Hz) | 10 Hz amplitude / finest (q_L, q_D, q_R) |")
    print("|---|---|---|---|---|---|")
    main_sensor = [(0, 0), (1, 1), (2, 2)]  # (sensor, load): left column for q_L, beam for q_D, right column for q_R
    for row in frame:
        amplitude, reference = row["acceleration_amplitude_10hz"], finest["acceleration_amplitude_10hz"]
        ratios = [amplitude[s][j] / reference[s][j] for s, j in main_sensor]
        row["amplitude_over_finest"] = ratios
        print(
            f"| {row['mesh_size_m']} | {row['degree']} | {row['dofs']} | "
            f"{row['frequencies_hz'][0]:.2f}, {row['frequencies_hz'][1]:.2f} | "
            f"{row['in_plane_frequencies_hz'][0]:.2f}, {row['in_plane_frequencies_hz'][1]:.2f} | "
            + ", ".join(f"{r:.3f}" for r in ratios)
            + " |",
            flush=True,
        )
    if args.out:
        with open(args.out, "w") as stream:
            json.dump({"beam": beam, "frame": frame}, stream, indent=2)


if __name__ == "__main__":
    main()
