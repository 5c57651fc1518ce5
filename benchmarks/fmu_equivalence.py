"""Two builds of the project's FMUs compute the same thing: outputs compared bit for bit.

Run by hand after a change to fmu_build that must not change behaviour, with the FMUs of
the old code in one directory and those of the new code in another:

    .venv/bin/python -m benchmarks.fmu_equivalence OLD_DIR NEW_DIR [--new-start NAME=VALUE ...]

Both FMUs of each structure are driven through fmpy's FMU2Slave (FMU3Slave for an FMI 3.0
FMU: an FMI 3.0 build is compared with an FMI 2.0 one so) with the same input sequences and
every output read is compared as raw bits:

- beam: every support x (the agent's 10 positions, 30 random ones, both range ends) x
  mass {1, 2.5} kg x Young's modulus {E0, E0 / 2}, with communication steps of 1 ms to
  0.3 s; outputs read after each set and after each step;
- frame: 400 steps of 1 to 10 ms with (k_c, k_b) and the three load amplitudes changed
  every 25 steps (the agent's levels, random continuous values, the paper's amplitudes),
  then 200 steps with other fixed parameters (load frequency, Rayleigh coefficients);
- both: the serialized FMU state at a few points (header, values, kernel state).

``--new-start`` sets start values in the new FMU only (e.g. ``gravity=0`` to compare a
beam with self-weight switched off against one without it). Exit status 1 on any difference.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class Driven:
    """One FMU instance (FMI 2.0 or 3.0), addressed by variable names."""

    def __init__(self, path: Path, unzip_dir: str, start: dict[str, float]) -> None:
        md = read_model_description(path)
        self.fmi3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        unzipped = extract(path, unzipdir=unzip_dir)
        identifier = md.coSimulation.modelIdentifier
        if self.fmi3:
            self.slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=identifier)
            self.slave.instantiate()
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=identifier)
            self.slave.instantiate()
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        self.set(**start)
        self.slave.exitInitializationMode()
        self.t = 0.0

    def set(self, **values: float) -> None:
        for name, value in values.items():
            if self.types[name] in ("Integer", "Int32"):
                setter = self.slave.setInt32 if self.fmi3 else self.slave.setInteger
                setter([self.vr[name]], [int(value)])
            else:
                (self.slave.setFloat64 if self.fmi3 else self.slave.setReal)([self.vr[name]], [float(value)])

    def get(self, names: list[str]) -> list[float]:
        return (self.slave.getFloat64 if self.fmi3 else self.slave.getReal)([self.vr[n] for n in names])

    def read(self) -> list[float]:
        return self.get(self.outputs)

    def step(self, h: float) -> None:
        self.slave.doStep(self.t, h)
        self.t += h

    def serialized_state(self) -> bytes:
        if self.fmi3:
            state = self.slave.getFMUState()
            data = bytes(self.slave.serializeFMUState(state))
            self.slave.freeFMUState(state)
            return data
        state = self.slave.getFMUstate()
        data = bytes(self.slave.serializeFMUstate(state))
        self.slave.freeFMUstate(state)
        return data


def beam_sequence(fmu: Driven) -> tuple[list[list[float]], list[bytes]]:
    rng = np.random.default_rng(11)
    positions = np.concatenate([np.round(np.arange(0.05, 0.951, 0.1), 12), rng.uniform(0.05, 0.95, 30), [0.05, 0.95]])
    E0 = fmu.get(["young_modulus"])[0]
    rows, states, k = [], [], 0
    for support in (0, 1, 2):
        for mass in (1.0, 2.5):
            for young_modulus in (E0, E0 / 2):
                for x in positions:
                    fmu.set(support=support, mass_position=x, mass=mass, young_modulus=young_modulus)
                    rows.append(fmu.read())
                    fmu.step((0.1, 0.05, 0.3, 1e-3)[k % 4])
                    rows.append(fmu.read())
                    k += 1
        states.append(fmu.serialized_state())
    return rows, states


def frame_sequence(fmu: Driven, parameters: dict[str, float]) -> tuple[list[list[float]], list[bytes]]:
    rng = np.random.default_rng(12)
    levels = (0.8, 0.9, 1.0, 1.1, 1.2)
    paper = {"q_L": 981.0, "q_D": 981.0, "q_R": 2943.0}
    rows, states = [fmu.read()], []
    for k in range(400):
        if k % 25 == 0:
            block = k // 25
            if block % 2:
                k_c, k_b = rng.uniform(0.7, 1.3, 2)
                loads = {name: rng.uniform(0, 3000) * (rng.random() < 0.6) for name in paper}
            else:
                k_c, k_b = levels[block % 5], levels[(3 * block + 1) % 5]
                active = list(paper)[block % 3]
                loads = {name: (paper[name] if name == active else 0.0) for name in paper}
            fmu.set(k_c=k_c, k_b=k_b, **loads)
            rows.append(fmu.read())
        fmu.step((1, 2, 5, 10)[k % 4] * parameters.get("integration_step", 1e-3))
        rows.append(fmu.read())
        if k % 100 == 99:
            states.append(fmu.serialized_state())
    return rows, states


def compare(label: str, old: tuple[list, list[bytes]], new: tuple[list, list[bytes]], same_guid: bool) -> bool:
    old_rows, new_rows = np.array(old[0]), np.array(new[0])
    same_shape = old_rows.shape == new_rows.shape
    same_outputs = same_shape and np.array_equal(old_rows.view(np.uint64), new_rows.view(np.uint64))
    worst = float(np.abs(old_rows - new_rows).max()) if same_shape else float("nan")
    if same_guid:  # the serialized state holds the GUID: comparable only between FMUs of the same model data
        states = f"{len(old[1])} serialized states {'identical' if old[1] == new[1] else 'DIFFER'}"
    else:
        states = "serialized states not compared (the GUIDs differ)"
    print(
        f"{label}: {old_rows.size} output values ({old_rows.shape[0]} reads) "
        f"{'bit-identical' if same_outputs else f'DIFFER (max abs difference {worst:.3g})'}; {states}"
    )
    return same_outputs and (not same_guid or old[1] == new[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="directory with the FMUs of the old code")
    parser.add_argument("new", type=Path, help="directory with the FMUs of the new code")
    parser.add_argument("--new-start", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    new_start = {k: float(v) for k, v in (item.split("=", 1) for item in args.new_start)}
    frame_parameters = {"load_frequency": 7.5, "rayleigh_alpha": 5.0, "rayleigh_beta": 1e-4, "integration_step": 5e-4}
    cases = (
        ("beam", "pinball_beam", {}, beam_sequence),
        ("frame", "portal_frame", {}, lambda f: frame_sequence(f, {})),
        (
            "frame, other fixed parameters",
            "portal_frame",
            frame_parameters,
            lambda f: frame_sequence(f, frame_parameters),
        ),
    )
    same = True
    with tempfile.TemporaryDirectory() as work:
        for label, identifier, start, sequence in cases:
            old_path, new_path = args.old / f"{identifier}.fmu", args.new / f"{identifier}.fmu"
            old_md, new_md = read_model_description(old_path), read_model_description(new_path)
            extra = {k: v for k, v in new_start.items() if k in {v.name for v in new_md.modelVariables}}
            old = sequence(Driven(old_path, f"{work}/old-{label}", start))
            new = sequence(Driven(new_path, f"{work}/new-{label}", {**start, **extra}))
            same &= compare(label, old, new, old_md.guid == new_md.guid)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
