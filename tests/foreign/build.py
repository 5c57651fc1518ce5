"""Build the foreign test FMUs: the hand-written C drain_tank (gcc) and the pythonfmu ThermalMass.

Neither goes through fmu_build, so the master is tested against FMUs it did not make.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy

from fmu_build.atomic_file import atomic_path

HERE = Path(__file__).parent
FMI2_HEADERS = Path(fmpy.__file__).parent / "c-code"  # the standard's headers, shipped by fmpy


def build_drain_tank(out_dir: Path, only_once_per_process: bool = False) -> Path:
    """Compile drain_tank.c into a Co-Simulation FMU in ``out_dir``; return its path."""
    name = "drain_tank_once" if only_once_per_process else "drain_tank"
    fmu = Path(out_dir) / f"{name}.fmu"
    if fmu.exists():
        return fmu
    work = Path(out_dir) / f"{name}_build"
    binaries = work / "binaries" / "linux64"
    binaries.mkdir(parents=True, exist_ok=True)
    flags = ["-DONLY_ONCE_PER_PROCESS"] if only_once_per_process else []
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-fPIC",
            "-shared",
            *flags,
            f"-I{FMI2_HEADERS}",
            str(HERE / "drain_tank.c"),
            "-lm",
            "-o",
            str(binaries / "drain_tank.so"),
        ],
        check=True,
    )
    xml = (HERE / "drain_tank.xml").read_text().replace("@ONLY_ONCE@", str(only_once_per_process).lower())
    (work / "modelDescription.xml").write_text(xml)
    sources = work / "sources"
    sources.mkdir(exist_ok=True)
    shutil.copy(HERE / "drain_tank.c", sources)
    with atomic_path(fmu) as partial, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(work.rglob("*")):  # a concurrent reader never sees half an FMU
            if path.is_file():
                archive.write(path, path.relative_to(work).as_posix())
    return fmu


def build_thermal_mass(out_dir: Path) -> Path:
    """Export thermal_mass.py with ``pythonfmu build``; return the FMU's path."""
    fmu = Path(out_dir) / "ThermalMass.fmu"
    if fmu.exists():
        return fmu
    pythonfmu = Path(sys.executable).parent / "pythonfmu"
    command = [str(pythonfmu)] if pythonfmu.exists() else [sys.executable, "-m", "pythonfmu"]
    subprocess.run([*command, "build", "-f", str(HERE / "thermal_mass.py"), "-d", str(out_dir)], check=True)
    return fmu


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        description="build the foreign test FMUs (drain_tank with gcc, ThermalMass with pythonfmu)"
    )
    parser.add_argument("--out", default=".", help="directory for the .fmu files")
    parser.add_argument("--only", choices=("drain_tank", "thermal_mass"), default=None)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.only in (None, "drain_tank"):
        print(build_drain_tank(out))
    if args.only in (None, "thermal_mass"):
        print(build_thermal_mass(out))
