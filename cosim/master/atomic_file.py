"""Files written whole or not at all: a temporary file beside the target, then a rename.

A reader (a report, a resumed sweep, a process that outlives a killed one) sees the old
file or the new one, never half of one.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def write_atomically(path: Path, content: str | bytes | Callable[[Path], None]) -> Path:
    """Write ``content`` (text, bytes, or a function that writes the given path) to ``path``."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    if callable(content):
        content(partial)
    elif isinstance(content, bytes):
        partial.write_bytes(content)
    else:
        partial.write_text(content)
    os.replace(partial, path)
    return path
