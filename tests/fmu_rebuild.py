"""An FMU stripped of its binaries and rebuilt from its shipped sources by `fmpy compile`, for the FMU tests."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path


def rebuilt_from_sources(original: Path, rebuilt: Path) -> Path:
    """``rebuilt``: ``original`` without ``binaries/``, then compiled by fmpy (cmake); fails with its output."""
    with zipfile.ZipFile(original) as source, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as target:
        for item in source.infolist():
            if not item.filename.startswith("binaries/"):  # sources only
                target.writestr(item, source.read(item))
    result = subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "compile", str(rebuilt)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return rebuilt
