"""Write-then-rename: a file appears under its final name whole, or not at all.

Readers that look while a build runs (a test session waiting for the FMUs, a second
build of the same structure) never see half a file: the content is written under a
temporary name next to the target, then renamed onto it.

The temporary file is ``.<target name>.<process id>.partial`` beside the target (the rule
of ``cosim/master/atomic_file.py`` too): hidden, on the target's file system (``os.replace``
is atomic there), and its own per process, so concurrent writers of one target do not
write into each other's file; the last rename wins. A failed write leaves the target as
it was and removes the temporary file; one a killed process left matches ``.*.partial``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A path to write ``target``'s content to; renamed onto ``target`` when the block succeeds."""
    target = Path(target)
    partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
    try:
        yield partial
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
