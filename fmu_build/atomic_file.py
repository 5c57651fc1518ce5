"""Write-then-rename: a file appears under its final name whole, or not at all.

Readers that look while a build runs (a test session waiting for the FMUs, a second
build of the same structure) never see half a file: the content is written under a
hidden name next to the target, then renamed onto it (``os.replace`` is atomic on one
file system). A failed write leaves the target as it was.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A path to write ``target``'s content to; renamed onto ``target`` when the block succeeds.

    The temporary name carries the process id, so that concurrent writers of the same
    target do not write into each other's file; the last rename wins.
    """
    target = Path(target)
    partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
    try:
        yield partial
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
