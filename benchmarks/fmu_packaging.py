"""How long the FMU exporter takes: codegen + gcc + zip per FMU, and a full `cogmech build`.

Run by hand: .venv/bin/python -m benchmarks.fmu_packaging [--repeats 5] [--full]
Packaging uses the ROMs that `cogmech build` left in build/fmus; --full also times
`cogmech build beam` and `cogmech build frame` from scratch (DOLFINx FOM + ROM + FMU)
into a temporary directory. Prints medians (the machine is shared: single runs are noisy).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmu_build.package import build_fmu
from fmu_build.rom import NewmarkModalROM, StaticModalROM

FMU_DIR = Path(__file__).resolve().parents[1] / "build" / "fmus"
MODELS = {"pinball_beam": StaticModalROM, "portal_frame": NewmarkModalROM}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--full", action="store_true", help="also time cogmech build from scratch")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as out:
        for identifier, kind in MODELS.items():
            rom = kind.load(FMU_DIR / f"{identifier}.rom.npz")
            times = []
            for _ in range(args.repeats):
                started = time.perf_counter()
                build_fmu(rom, identifier, out)
                times.append(time.perf_counter() - started)
            print(
                f"{identifier}: {rom.n_modes} modes, packaging median {statistics.median(times):.2f} s "
                f"(min {min(times):.2f}, max {max(times):.2f}, {args.repeats} runs)"
            )
        if args.full:
            cogmech = Path(sys.executable).with_name("cogmech")
            for structure in ("beam", "frame"):
                started = time.perf_counter()
                subprocess.run([str(cogmech), "build", structure, "--out", out], check=True, capture_output=True)
                print(f"cogmech build {structure}: {time.perf_counter() - started:.1f} s from scratch")


if __name__ == "__main__":
    main()
