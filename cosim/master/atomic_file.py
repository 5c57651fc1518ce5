"""Files written whole or not at all: a temporary file beside the target, then a rename.

A reader (a report, a resumed sweep, a process that outlives a killed one) sees the old
file or the new one, never half of one.

The temporary file is ``.<target name>.<process id>.partial`` beside the target (the rule
of ``fmu_build/atomic_file.py`` too): hidden, on the target's file system (``os.replace``
is atomic there), and its own per process, so concurrent writers of one target do not
write into each other's file; the last rename wins. A failed write leaves the target as
it was and removes the temporary file; one a killed process left matches ``.*.partial``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def write_atomically(path: Path, content: str | bytes | Callable[[Path], None]) -> Path:
    """Write ``content`` (text, bytes, or a function that writes the given path) to ``path``."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        if callable(content):
            content(partial)
        elif isinstance(content, bytes):
            partial.write_bytes(content)
        else:
            partial.write_text(content)
        os.replace(partial, path)
    except OSError as error:
        if error.filename is None and error.errno is not None:  # a writer's (pyarrow's) error names no file
            raise OSError(error.errno, os.strerror(error.errno), str(path)) from error
        raise
    finally:
        partial.unlink(missing_ok=True)
    return path
