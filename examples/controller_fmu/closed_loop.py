"""Beam FMU + controller FMU in a plain C host (tests/c/closed_loop_host.c), connected by equal names.

    PYTHONPATH=. .venv/bin/python examples/controller_fmu/closed_loop.py \\
        build/fmus/pinball_beam.fmu build/controller_fmu/controller.fmu --support 0 --windows 400

Python only prepares the run: it compiles the host with gcc, unpacks the two binaries and
looks up the value references (every controller input takes the structure output of the
same name, every controller output that names a structure input drives it). The host
then dlopens both FMUs and steps them, one sample per communication step, with 5 % sensor
noise by default, the support fixed. Printed: how often each mass position was chosen,
per 100 windows.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from fmu_build.package import fmi2_headers_dir

HOST = Path(__file__).resolve().parents[2] / "tests" / "c" / "closed_loop_host.c"


def unpacked(fmu: Path, folder: Path):
    description = read_model_description(str(fmu))
    identifier = description.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as archive:
        archive.extract(f"binaries/linux64/{identifier}.so", folder)
    return folder / "binaries" / "linux64" / f"{identifier}.so", description


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("structure", type=Path, help="the beam FMU (cogmech build beam)")
    parser.add_argument("controller", type=Path, help="the controller FMU (cogmech export-controller)")
    parser.add_argument("--support", type=int, default=0, help="0 left_clamped, 1 doubly_clamped, 2 right_clamped")
    parser.add_argument("--windows", type=int, default=400)
    parser.add_argument("--noise", type=float, default=0.05, help="sensor noise std relative to |value|")
    parser.add_argument("--seed", type=int, default=0, help="the controller's rng_seed and the noise's seed")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="closed-loop-") as work:
        folder = Path(work)
        host = folder / "closed_loop_host"
        command = ["gcc", "-std=c99", "-O2", "-I", str(fmi2_headers_dir()), str(HOST), "-o", str(host), "-ldl", "-lm"]
        subprocess.run(command, check=True)
        structure, structure_md = unpacked(args.structure, folder / "structure")
        controller, controller_md = unpacked(args.controller, folder / "controller")
        s_vr = {v.name: v.valueReference for v in structure_md.modelVariables}
        c_vr = {v.name: v.valueReference for v in controller_md.modelVariables}
        n_l = next(int(v.start) for v in controller_md.modelVariables if v.name == "window_length")
        step = controller_md.defaultExperiment.stepSize
        run = [str(host), str(structure), structure_md.guid, str(controller), controller_md.guid, str(step)]
        run += [str(n_l * args.windows), str(args.noise), str(args.seed)]
        run += ["si", str(s_vr["support"]), str(args.support), "ci", str(c_vr["rng_seed"]), str(args.seed), "--"]
        outputs = []
        for v in controller_md.modelVariables:
            if v.causality == "input":
                run += ["y", str(s_vr[v.name]), str(v.valueReference)]
            elif v.causality == "output" and v.name in s_vr:
                run += ["u", str(v.valueReference), str(s_vr[v.name])]
                outputs.append(v.name)
        run += ["--", str(c_vr[outputs[0]])]
        table = np.loadtxt(subprocess.run(run, check=True, capture_output=True, text=True).stdout.splitlines())
    positions = table[n_l - 1 :: n_l, 1]
    levels = np.unique(positions)
    print(f"{outputs[0]} chosen per 100 windows (support {args.support})")
    print("windows    " + " ".join(f"{x:5g}" for x in levels))
    for first in range(0, len(positions), 100):
        block = positions[first : first + 100]
        counts = " ".join(f"{(block == x).sum():5d}" for x in levels)
        print(f"{first:4d}-{first + len(block) - 1:4d}  {counts}")


if __name__ == "__main__":
    main()
