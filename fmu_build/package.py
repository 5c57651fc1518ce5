"""Packaging a ROM as an FMU: generated data + shared runtime -> gcc -> zip, FMI 2.0 or 3.0.

The archive holds ``modelDescription.xml``, ``sources/`` (the runtime, the model's data
and the FMI headers, with the ``.c`` files listed in ``<SourceFiles>`` (FMI 2.0) or
``sources/buildDescription.xml`` (FMI 3.0) so that any importer can rebuild the binary,
e.g. ``fmpy compile``) and ``binaries/linux64/<modelIdentifier>.so`` (FMI 3.0:
``binaries/x86_64-linux/``).

The FMI headers (``fmi2Functions.h``, ... and ``fmi3Functions.h``, ...) are the standard's,
as the installed fmpy ships them in its ``c-code`` folder; the runtime is compiled against
them, so its types and signatures are the standard's own. An FMI 3.0 FMU is the FMI 2.0
one's model data and runtime with ``runtime/fmi3_api.c`` over it (and the table of FMI 3.0
types, ``fmi3_interface.py``); its binary exports the ``fmi3*`` functions only.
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
from fmu_build.fmi3_interface import (
    BUILD_DESCRIPTION,
    FMI3_TYPES_FILE,
    build_description,
    fmi3_types_source,
    model_description_3,
)
from fmu_build.model_data import MODEL_DATA_FILE, ModelData
from fmu_build.model_description import model_description
from fmu_build.rom import NewmarkModalROM, StaticModalROM
from fmu_build.variables import default_experiment

RUNTIME_DIR = Path(__file__).parent / "runtime"
# the FMI API, its state machine, logging, variable access and FMU state: every FMU's
SHARED_SOURCES = ("fmi2_api.c", "state_machine.c", "logging.c", "variable_access.c", "fmu_state.c")
SHARED_HEADERS = ("cogmech_model.h",)
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
FMI3_SOURCES = ("fmi3_api.c",)
FMI3_RUNTIME_HEADERS = ("fmi3_types.h",)
FMI_VERSIONS = (2, 3)
# ISO C99 (no GNU extensions: no floating-point contraction), symbols hidden but the FMI API.
GCC_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
PLATFORM = "linux64"
PLATFORM_3 = "x86_64-linux"  # FMI 3.0's platform tuple
# the FMI 3.0 binary exports the FMI 3.0 API only, not the FMI 2.0 functions it calls
FMI3_EXPORTS = "{ global: fmi3*; local: *; };\n"


@dataclass(frozen=True)
class KernelFiles:
    """The runtime files of a kind of model besides the shared ones (runtime/cogmech_model.h's kernels)."""

    sources: tuple[str, ...]
    headers: tuple[str, ...]


ROM_KERNELS = KernelFiles(
    ("static_modal.c", "newmark_modal.c", "sensor_noise.c"), ("static_modal.h", "newmark_modal.h", "sensor_noise.h")
)


def source_files(kernel: KernelFiles = ROM_KERNELS, fmi_version: int = 2) -> tuple[str, ...]:
    """The C files compiled into an FMU of ``kernel``, in <SourceFiles> order."""
    if fmi_version == 3:
        return (*FMI3_SOURCES, *SHARED_SOURCES, *kernel.sources, MODEL_DATA_FILE, FMI3_TYPES_FILE)
    return (*SHARED_SOURCES, *kernel.sources, MODEL_DATA_FILE)


def fmi_headers_dir(headers: tuple[str, ...] = FMI2_HEADERS) -> Path:
    """The folder of the FMI headers in the installed fmpy package (it ships those of 2.0 and 3.0)."""
    folder = Path(str(resources.files("fmpy").joinpath("c-code")))
    missing = [name for name in headers if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(
            f"the FMI headers {missing} are not in {folder}; the FMUs are compiled against the headers "
            "that fmpy ships in its c-code folder: install fmpy (pyproject.toml pins the version)"
        )
    return folder


def fmi2_headers_dir() -> Path:
    """The folder of the FMI 2.0 headers in the installed fmpy package."""
    return fmi_headers_dir(FMI2_HEADERS)


def check_fmi_version(fmi_version: int) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version} is not one cogmech writes; expected 2 or 3")


def build_fmu(
    rom: StaticModalROM | NewmarkModalROM,
    model_identifier: str,
    out_dir: str | Path,
    description: str = "",
    compiler: str = "gcc",
    fmi_version: int = 2,
) -> Path:
    """Write ``out_dir/<model_identifier>.fmu`` for ``rom`` and return its path (write-then-rename)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = generate_model_data(rom, model_identifier)
    target = out_dir / f"{model_identifier}.fmu"
    return package_fmu(data, ROM_KERNELS, target, description, default_experiment(rom), compiler, fmi_version)


def package_fmu(
    data: ModelData,
    kernel: KernelFiles,
    target: str | Path,
    description: str,
    experiment: Mapping[str, float],
    compiler: str = "gcc",
    fmi_version: int = 2,
) -> Path:
    """The FMU of ``data`` computed by ``kernel``: the tree, the binary, the zip at ``target`` (write-then-rename)."""
    check_fmi_version(fmi_version)
    target = Path(target)
    with tempfile.TemporaryDirectory(prefix=f"{data.model_identifier}-") as work:
        tree = Path(work) / "fmu"
        if fmi_version == 3:
            write_tree_3(tree, data, kernel, description, experiment)
            library = tree / "binaries" / PLATFORM_3 / f"{data.model_identifier}.so"
            exports = Path(work) / "exports.map"
            exports.write_text(FMI3_EXPORTS)
            link = (f"-Wl,--version-script={exports}",)
        else:
            write_tree(tree, data, kernel, description, experiment)
            library = tree / "binaries" / PLATFORM / f"{data.model_identifier}.so"
            link = ()
        compile_binary(tree / "sources", source_files(kernel, fmi_version), library, compiler, link)
        with atomic_path(target) as partial:
            zip_tree(tree, partial)
    return target


def write_tree(
    tree: Path, data: ModelData, kernel: KernelFiles, description: str, experiment: Mapping[str, float]
) -> None:
    """The unzipped FMU without its binary: modelDescription.xml and sources/ (runtime, headers, model data)."""
    sources = tree / "sources"
    copy_sources(sources, (*SHARED_SOURCES, *kernel.sources, *SHARED_HEADERS, *kernel.headers), FMI2_HEADERS)
    (sources / MODEL_DATA_FILE).write_text(data.source)
    xml = model_description(data, description, source_files(kernel), experiment)
    (tree / "modelDescription.xml").write_text(xml, encoding="utf-8")


def write_tree_3(
    tree: Path, data: ModelData, kernel: KernelFiles, description: str, experiment: Mapping[str, float]
) -> None:
    """The FMI 3.0 FMU without its binary: the FMI 2.0 one's sources and data, fmi3_api.c, the FMI 3.0
    types table, both versions' headers (the runtime is written on FMI 2.0's types) and buildDescription.xml."""
    sources = tree / "sources"
    runtime = (*FMI3_SOURCES, *SHARED_SOURCES, *kernel.sources, *SHARED_HEADERS, *FMI3_RUNTIME_HEADERS, *kernel.headers)
    copy_sources(sources, runtime, (*FMI2_HEADERS, *FMI3_HEADERS))
    (sources / MODEL_DATA_FILE).write_text(data.source)
    (sources / FMI3_TYPES_FILE).write_text(fmi3_types_source(data))
    files = source_files(kernel, 3)
    (sources / BUILD_DESCRIPTION).write_text(build_description(data.model_identifier, files), encoding="utf-8")
    (tree / "modelDescription.xml").write_text(model_description_3(data, description, experiment), encoding="utf-8")


def copy_sources(sources: Path, runtime: tuple[str, ...], headers: tuple[str, ...]) -> None:
    """The ``runtime`` files (fmu_build/runtime) and the FMI ``headers`` (fmpy's) into ``sources``."""
    sources.mkdir(parents=True)
    for name in runtime:
        shutil.copyfile(RUNTIME_DIR / name, sources / name)
    folder = fmi_headers_dir(headers)
    for name in headers:
        shutil.copyfile(folder / name, sources / name)


def compile_binary(
    sources: Path, files: tuple[str, ...], library: Path, compiler: str = "gcc", link: tuple[str, ...] = ()
) -> None:
    """gcc the C ``files`` in the folder ``sources`` into the shared ``library``; warnings are errors."""
    library.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, *GCC_FLAGS, "-I", str(sources), *(str(sources / f) for f in files), "-o", str(library)]
    command += [*link, "-lm"]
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
