"""How fast the FMUs step through fmpy's FMU2Slave: one window per interaction.

Run by hand after `cogmech build`: .venv/bin/python -m benchmarks.fmu_stepping [--windows 50]
Frame: 100 doSteps of 0.01 s (10 Newmark sub-steps each) plus getReal per window;
beam: 10 doSteps plus getReal. Prints the median wall time per window.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

FMU_DIR = Path(__file__).resolve().parents[1] / "build" / "fmus"
CASES = {"pinball_beam": (10, 0.1, {"mass_position": 0.45}), "portal_frame": (100, 0.01, {"q_L": 981.0})}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=50)
    args = parser.parse_args()
    for identifier, (samples, step, inputs) in CASES.items():
        path = FMU_DIR / f"{identifier}.fmu"
        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        with tempfile.TemporaryDirectory() as unzipped:
            slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=unzipped), modelIdentifier=identifier)
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.setReal([vr[n] for n in inputs], list(inputs.values()))
            slave.exitInitializationMode()
            t, times = 0.0, []
            for _ in range(args.windows):
                started = time.perf_counter()
                for _ in range(samples):
                    slave.doStep(t, step)
                    t += step
                    slave.getReal(outputs)
                times.append(time.perf_counter() - started)
            slave.terminate()
            slave.freeInstance()
        print(
            f"{identifier}: {statistics.median(times) * 1e3:.2f} ms per window of {samples} samples "
            f"(median of {args.windows})"
        )


if __name__ == "__main__":
    main()
