"""fmpy's validation of an FMU, cached by the FMU's content so that it runs once per FMU.

Validating a large model description costs seconds (fmpy checks the schema, every
variable and the model structure), and an experiment loads the same FMUs run after
run. The problems found are stored as JSON under the user's cache directory,
``$XDG_CACHE_HOME/cogmech/validation`` (default ``~/.cache/cogmech/validation``), named
by the SHA-256 of the FMU file and fmpy's version: a changed FMU, or another fmpy, is
validated again. ``COGMECH_CACHE`` moves the cache; ``COGMECH_CACHE=off`` switches it off.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path


def cache_directory() -> Path | None:
    """Where validation results are kept, or None when the cache is switched off."""
    chosen = os.environ.get("COGMECH_CACHE")
    if chosen is not None:
        return None if chosen.strip().lower() in ("", "off", "0", "no") else Path(chosen) / "validation"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "cogmech" / "validation"


def is_cached(path: str | Path, directory: Path | None = None) -> bool:
    """Whether fmpy's validation of the FMU at ``path`` is in the cache (and so costs nothing)."""
    directory = cache_directory() if directory is None else directory
    return directory is not None and (directory / f"{_content_key(Path(path))}.json").is_file()


def validation_problems(path: str | Path, directory: Path | None = None, use_cache: bool = True) -> list[str]:
    """fmpy's validation problems for the FMU at ``path``, from the cache when it has them."""
    from fmpy.validation import validate_fmu

    path = Path(path)
    directory = cache_directory() if directory is None else directory
    entry = directory / f"{_content_key(path)}.json" if use_cache and directory is not None else None
    if entry is not None and entry.is_file():
        try:
            return list(json.loads(entry.read_text())["problems"])
        except (OSError, ValueError, KeyError):  # a damaged entry is validated again
            pass
    problems = list(validate_fmu(str(path)))
    if entry is not None:
        with contextlib.suppress(OSError):  # a read-only or full cache only costs the time
            _write(entry, json.dumps({"fmu": str(path), "problems": problems}, indent=1))
    return problems


def _write(entry: Path, text: str) -> None:
    """Write then rename: a concurrent reader sees the whole entry or none."""
    import tempfile

    entry.parent.mkdir(parents=True, exist_ok=True)
    handle, partial = tempfile.mkstemp(dir=entry.parent, prefix=f".{entry.name}.")
    with os.fdopen(handle, "w") as stream:
        stream.write(text)
    os.replace(partial, entry)


_keys: dict[tuple[str, int, int], str] = {}  # (path, size, mtime) -> content key: a large FMU is hashed once


def _content_key(path: Path) -> str:
    status = path.stat()
    known = (str(path.resolve()), status.st_size, status.st_mtime_ns)
    if known not in _keys or path.is_dir():  # a directory's files may change under the same mtime
        _keys[known] = _hashed(path)
    return _keys[known]


def _hashed(path: Path) -> str:
    import fmpy

    digest = hashlib.sha256(f"fmpy {fmpy.__version__}\n".encode())
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        with open(file, "rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
