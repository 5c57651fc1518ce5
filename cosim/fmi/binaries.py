"""The platforms an FMU ships binaries for, and whether this machine's is among them.

FMI 2.0 names platforms ``linux64``, ``win64``, ``darwin64`` ...; FMI 3.0 names them by
architecture and system, ``x86_64-linux``, ``aarch64-darwin`` ... (fmpy's ``platform`` and
``platform_tuple`` are this machine's). An FMU without this machine's binary cannot be
instantiated here, though its sources may be built.
"""

from __future__ import annotations

import zipfile
from pathlib import Path


def platforms(path: str | Path) -> list[str]:
    """The ``binaries/<platform>/`` folders of the FMU at ``path`` (a zip or an extracted directory)."""
    path = Path(path)
    if path.is_dir():
        binaries = path / "binaries"
        return sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    return sorted({name.split("/")[1] for name in names if name.startswith("binaries/") and name.count("/") >= 2})


def has_sources(path: str | Path) -> bool:
    path = Path(path)
    if path.is_dir():
        return (path / "sources").is_dir()
    with zipfile.ZipFile(path) as archive:
        return any(name.startswith("sources/") and not name.endswith("/") for name in archive.namelist())


def this_platform(fmi_major: int) -> str:
    """This machine's platform name in the FMI version's convention."""
    import fmpy

    return fmpy.platform_tuple if fmi_major >= 3 else fmpy.platform
