"""Packaging the cognitive controller as an FMU: generated data + the shared runtime + its kernel -> gcc -> zip.

The same runtime as the structure FMUs (``fmu_build/package.py``: the FMI API, state
machine, variable access, FMU state), with the controller kernel
(``runtime/cognitive_controller.c``) and its agent (``runtime/active_inference.c``) in
place of a ROM kernel. ``sources/`` holds everything and ``<SourceFiles>`` lists it, so
``fmpy compile`` rebuilds the binary; nothing at run time needs Python.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from fmu_build.atomic_file import atomic_path
from fmu_build.codegen import MODEL_DATA_FILE
from fmu_build.controller_codegen import ControllerSpec, generate_controller_data
from fmu_build.model_description import model_description
from fmu_build.package import FMI2_HEADERS, GCC_FLAGS, PLATFORM, RUNTIME_DIR, _zip_tree, fmi2_headers_dir

CONTROLLER_SOURCES = (
    "fmi2_api.c",
    "state_machine.c",
    "logging.c",
    "variable_access.c",
    "fmu_state.c",
    "active_inference.c",
    "cognitive_controller.c",
)
CONTROLLER_HEADERS = ("cogmech_model.h", "active_inference.h", "cognitive_controller.h")


def build_controller_fmu(spec: ControllerSpec, target: str | Path, communication_step: float, compiler: str = "gcc"):
    """Write the controller FMU to ``target`` (write-then-rename) and return its path.

    ``communication_step`` (s) is the DefaultExperiment's step: one sensor sample.
    """
    if not communication_step > 0:
        raise ValueError(f"communication_step {communication_step} s must be positive")
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    data = generate_controller_data(spec)
    n_l = int(spec.state["samples_per_window"])
    experiment = {"startTime": 0.0, "stopTime": n_l * communication_step, "stepSize": communication_step}
    sources = (*CONTROLLER_SOURCES, MODEL_DATA_FILE)
    with tempfile.TemporaryDirectory(prefix=f"{spec.model_identifier}-") as work:
        tree = Path(work) / "fmu"
        folder = tree / "sources"
        folder.mkdir(parents=True)
        for name in (*CONTROLLER_SOURCES, *CONTROLLER_HEADERS):
            shutil.copyfile(RUNTIME_DIR / name, folder / name)
        for name in FMI2_HEADERS:
            shutil.copyfile(fmi2_headers_dir() / name, folder / name)
        (folder / MODEL_DATA_FILE).write_text(data.source)
        xml = model_description(data, spec.description, sources, experiment)
        (tree / "modelDescription.xml").write_text(xml, encoding="utf-8")
        _compile(folder, sources, tree / "binaries" / PLATFORM / f"{spec.model_identifier}.so", compiler)
        with atomic_path(target) as partial:
            _zip_tree(tree, partial)
    return target


def _compile(folder: Path, sources: tuple[str, ...], library: Path, compiler: str) -> None:
    library.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, *GCC_FLAGS, "-I", str(folder), *(str(folder / f) for f in sources), "-o", str(library), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compiling {library.name} failed ({' '.join(command)}):\n{result.stderr.strip()}")
    if result.stderr.strip():
        raise RuntimeError(f"compiling {library.name} gave warnings, which the runtime must not:\n{result.stderr}")
