"""Packaging a ROM as an FMU: generated data + shared runtime -> gcc -> zip.

The archive holds ``modelDescription.xml``, ``sources/`` (the runtime, the model's data
and the FMI 2.0 headers, with the ``.c`` files listed in ``<SourceFiles>`` so that any
importer can rebuild the binary, e.g. ``fmpy compile``) and
``binaries/linux64/<modelIdentifier>.so``.

The FMI 2.0 headers (``fmi2Functions.h``, ``fmi2FunctionTypes.h``, ``fmi2TypesPlatform.h``)
are the standard's, as the installed fmpy ships them in its ``c-code`` folder; the runtime
is compiled against them, so its types and signatures are the standard's own.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from fmu_build.atomic_file import atomic_path
from fmu_build.codegen import generate_model_data
from fmu_build.model_data import MODEL_DATA_FILE, ModelData
from fmu_build.model_description import model_description
from fmu_build.rom import NewmarkModalROM, StaticModalROM
from fmu_build.variables import default_experiment

RUNTIME_DIR = Path(__file__).parent / "runtime"
# the FMI API, its state machine, logging, variable access and FMU state: every FMU's
SHARED_SOURCES = ("fmi2_api.c", "state_machine.c", "logging.c", "variable_access.c", "fmu_state.c")
SHARED_HEADERS = ("cogmech_model.h",)
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
# ISO C99 (no GNU extensions: no floating-point contraction), symbols hidden but the FMI API.
GCC_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
PLATFORM = "linux64"


@dataclass(frozen=True)
class KernelFiles:
    """The runtime files of a kind of model besides the shared ones (runtime/cogmech_model.h's kernels)."""

    sources: tuple[str, ...]
    headers: tuple[str, ...]


ROM_KERNELS = KernelFiles(("static_modal.c", "newmark_modal.c"), ("static_modal.h", "newmark_modal.h"))


def source_files(kernel: KernelFiles = ROM_KERNELS) -> tuple[str, ...]:
    """The C files compiled into an FMU of ``kernel``, in <SourceFiles> order."""
    return (*SHARED_SOURCES, *kernel.sources, MODEL_DATA_FILE)


def fmi2_headers_dir() -> Path:
    """The folder of the FMI 2.0 headers in the installed fmpy package."""
    folder = Path(str(resources.files("fmpy").joinpath("c-code")))
    missing = [name for name in FMI2_HEADERS if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(
            f"the FMI 2.0 headers {missing} are not in {folder}; the FMUs are compiled against the headers "
            "that fmpy ships in its c-code folder: install fmpy (pyproject.toml pins the version)"
        )
    return folder


def build_fmu(
    rom: StaticModalROM | NewmarkModalROM,
    model_identifier: str,
    out_dir: str | Path,
    description: str = "",
    compiler: str = "gcc",
) -> Path:
    """Write ``out_dir/<model_identifier>.fmu`` for ``rom`` and return its path (write-then-rename)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = generate_model_data(rom, model_identifier)
    target = out_dir / f"{model_identifier}.fmu"
    return package_fmu(data, ROM_KERNELS, target, description, default_experiment(rom), compiler)


def package_fmu(
    data: ModelData,
    kernel: KernelFiles,
    target: str | Path,
    description: str,
    experiment: Mapping[str, float],
    compiler: str = "gcc",
) -> Path:
    """The FMU of ``data`` computed by ``kernel``: the tree, the binary, the zip at ``target`` (write-then-rename)."""
    target = Path(target)
    with tempfile.TemporaryDirectory(prefix=f"{data.model_identifier}-") as work:
        tree = Path(work) / "fmu"
        write_tree(tree, data, kernel, description, experiment)
        library = tree / "binaries" / PLATFORM / f"{data.model_identifier}.so"
        compile_binary(tree / "sources", source_files(kernel), library, compiler)
        with atomic_path(target) as partial:
            zip_tree(tree, partial)
    return target


def write_tree(
    tree: Path, data: ModelData, kernel: KernelFiles, description: str, experiment: Mapping[str, float]
) -> None:
    """The unzipped FMU without its binary: modelDescription.xml and sources/ (runtime, headers, model data)."""
    sources = tree / "sources"
    sources.mkdir(parents=True)
    for name in (*SHARED_SOURCES, *kernel.sources, *SHARED_HEADERS, *kernel.headers):
        shutil.copyfile(RUNTIME_DIR / name, sources / name)
    headers = fmi2_headers_dir()
    for name in FMI2_HEADERS:
        shutil.copyfile(headers / name, sources / name)
    (sources / MODEL_DATA_FILE).write_text(data.source)
    xml = model_description(data, description, source_files(kernel), experiment)
    (tree / "modelDescription.xml").write_text(xml, encoding="utf-8")


def compile_binary(sources: Path, files: tuple[str, ...], library: Path, compiler: str = "gcc") -> None:
    """gcc the C ``files`` in the folder ``sources`` into the shared ``library``; warnings are errors."""
    library.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, *GCC_FLAGS, "-I", str(sources), *(str(sources / f) for f in files), "-o", str(library), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compiling {library.name} failed ({' '.join(command)}):\n{result.stderr.strip()}")
    if result.stderr.strip():
        raise RuntimeError(f"compiling {library.name} gave warnings, which the runtime must not:\n{result.stderr}")


def zip_tree(tree: Path, archive: Path) -> None:
    """The files under ``tree`` into the zip ``archive``, by their paths relative to it, sorted."""
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(tree.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(tree).as_posix())
