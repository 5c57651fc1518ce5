"""Build the foreign test FMUs: the hand-written C drain_tank (FMI 2.0) and pump_station (FMI 3.0)
with gcc, and the pythonfmu ThermalMass.

Neither goes through fmu_build, so the master is tested against FMUs it did not make.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy

from fmu_build.atomic_file import atomic_path

HERE = Path(__file__).parent
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"  # the standard's FMI 2.0 and 3.0 headers, shipped by fmpy
GCC = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-fPIC", "-shared", f"-I{FMI_HEADERS}"]


def build_drain_tank(out_dir: Path, only_once_per_process: bool = False, leave_out_do_step: bool = False) -> Path:
    """Compile drain_tank.c into a Co-Simulation FMU in ``out_dir``; return its path.

    ``leave_out_do_step`` makes a library without fmi2DoStep (an FMU that fails to load).
    """
    name = "drain_tank_once" if only_once_per_process else "drain_tank_no_step" if leave_out_do_step else "drain_tank"
    fmu = Path(out_dir) / f"{name}.fmu"
    if fmu.exists():
        return fmu
    work = Path(tempfile.mkdtemp(prefix=f"{name}_build_"))
    binaries = work / "binaries" / "linux64"
    binaries.mkdir(parents=True, exist_ok=True)
    flags = ["-DONLY_ONCE_PER_PROCESS"] if only_once_per_process else []
    flags += ["-DLEAVE_OUT_DO_STEP"] if leave_out_do_step else []
    subprocess.run([*GCC, *flags, str(HERE / "drain_tank.c"), "-lm", "-o", str(binaries / "drain_tank.so")], check=True)
    xml = (HERE / "drain_tank.xml").read_text().replace("@ONLY_ONCE@", str(only_once_per_process).lower())
    return _package(work, xml, HERE / "drain_tank.c", fmu)


def build_pump_station(out_dir: Path) -> Path:
    """Compile pump_station.c into an FMI 3.0 Co-Simulation FMU in ``out_dir``; return its path."""
    fmu = Path(out_dir) / "pump_station.fmu"
    if fmu.exists():
        return fmu
    work = Path(tempfile.mkdtemp(prefix="pump_station_build_"))
    binaries = work / "binaries" / "x86_64-linux"  # FMI 3.0 names platforms by architecture and system
    binaries.mkdir(parents=True, exist_ok=True)
    subprocess.run([*GCC, str(HERE / "pump_station.c"), "-lm", "-o", str(binaries / "pump_station.so")], check=True)
    return _package(work, (HERE / "pump_station.xml").read_text(), HERE / "pump_station.c", fmu)


def _package(work: Path, model_description: str, source: Path, fmu: Path) -> Path:
    """Zip the build directory, with its model description and C source, into ``fmu``; remove the directory."""
    (work / "modelDescription.xml").write_text(model_description)
    sources = work / "sources"
    sources.mkdir(exist_ok=True)
    shutil.copy(source, sources)
    with atomic_path(fmu) as partial, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(work.rglob("*")):  # a concurrent reader never sees half an FMU
            if path.is_file():
                archive.write(path, path.relative_to(work).as_posix())
    shutil.rmtree(work)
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
        description="build the foreign test FMUs (drain_tank and pump_station with gcc, ThermalMass with pythonfmu)"
    )
    parser.add_argument("--out", default=".", help="directory for the .fmu files")
    parser.add_argument("--only", choices=("drain_tank", "pump_station", "thermal_mass"), default=None)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.only in (None, "drain_tank"):
        print(build_drain_tank(out))
    if args.only in (None, "pump_station"):
        print(build_pump_station(out))
    if args.only in (None, "thermal_mass"):
        print(build_thermal_mass(out))
