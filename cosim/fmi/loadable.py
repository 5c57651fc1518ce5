"""Whether an FMU's shared library loads here and has the FMI functions the master calls.

Loading someone else's library can crash the process that loads it, so the check runs in
a short-lived child process: a library that does not load (a missing dependency, a wrong
architecture) or lacks a function is refused with the loader's own words, before a run
directory exists, and the master process never maps it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

# the Co-Simulation functions cosim/fmi calls, by FMI major version
FUNCTIONS = {
    2: (
        "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
        "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2DoStep", "fmi2GetReal", "fmi2GetInteger",
        "fmi2GetBoolean", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    ),
    3: (
        "fmi3InstantiateCoSimulation", "fmi3FreeInstance", "fmi3EnterInitializationMode",
        "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3DoStep",
    ),
}  # fmt: skip

_PROBE = """
import ctypes, sys
try:
    library = ctypes.CDLL(sys.argv[1])
except OSError as error:
    print(error)
    sys.exit(2)
missing = [name for name in sys.argv[2:] if not hasattr(library, name)]
print(" ".join(missing))
sys.exit(3 if missing else 0)
"""


class FMULoadError(ValueError):
    """The FMU's binary does not load here, or lacks an FMI function."""


def check_loadable(fmu: Path, library: Path, fmi_major: int, timeout: float = 60.0) -> None:
    names = FUNCTIONS.get(fmi_major, FUNCTIONS[2])
    try:
        probe = subprocess.run(
            [sys.executable, "-c", _PROBE, str(library), *names], capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        raise FMULoadError(f"{fmu}: its binary did not finish loading within {timeout:g} s") from None
    output = (probe.stdout.strip() or probe.stderr.strip()).splitlines()
    said = output[-1] if output else ""
    if probe.returncode == 2:
        raise FMULoadError(f"{fmu}: its binary {library.name} does not load here ({said})")
    if probe.returncode == 3:
        raise FMULoadError(f"{fmu}: its binary {library.name} lacks {', '.join(said.split())}; re-export the FMU")
    if probe.returncode != 0:
        raise FMULoadError(f"{fmu}: loading its binary {library.name} ended the probe process ({probe.returncode})")
