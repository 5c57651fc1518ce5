"""FMU archives, extracted once per process and removed when it exits."""

from __future__ import annotations

import atexit
import shutil
from pathlib import Path

_extracted: dict[tuple[str, float], str] = {}  # (FMU path, mtime) -> unzip directory


def unzip_directory(path: Path) -> str:
    """The FMU's extracted directory, shared by all its instances in this process."""
    from fmpy import extract

    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _extracted:
        directory = extract(str(path))
        _extracted[key] = directory
        atexit.register(shutil.rmtree, directory, True)
    return _extracted[key]
