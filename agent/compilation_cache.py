"""Where the agent keeps what it compiles, so that a second process does not compile it again.

Under the user's cache directory (``$COGMECH_CACHE_DIR``, else ``$XDG_CACHE_HOME/cogmech``,
else ``~/.cache/cogmech``):

- ``jax/``: JAX's persistent compilation cache. The window pipeline of every batch shape,
  variant and settings is compiled once per machine instead of once per process (a sweep
  starts one process per worker, and every run of ``cogmech run`` is a new process).
  ``COGMECH_JAX_CACHE=0`` turns it off; a cache directory the user gave JAX
  (``JAX_COMPILATION_CACHE_DIR``) is left as it is.
- ``kernels/``: native code compiled on first use (``compiled_library``): the reservoir
  kernel (``agent/esn_kernel.py``), once per source, CPU and jaxlib version, and the
  master's loop of FMI calls over a batch of seeds (``cosim/fmi/batch_stepping.py``).
- ``spectral_radius/``: W_r's spectral radius per matrix (``agent/spectral_radius.py``).
- ``pipelines/``: the traced window pipeline as an exported module (``agent/exported_step.py``).

All are caches: deleting the directory costs one compilation, nothing else. JAX's is not
bounded (its size limit needs the ``filelock`` package, which cogmech does not install): a
compiled window pipeline is about 0.2 MB, one per batch size, variant and settings.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

_OFF = {"0", "off", "false", "no"}


def switched_off(variable: str) -> bool:
    """Whether the environment variable ``variable`` says 0, off, false or no."""
    return os.environ.get(variable, "").strip().lower() in _OFF


def cache_directory() -> Path:
    """The root of cogmech's caches (not created here)."""
    if os.environ.get("COGMECH_CACHE_DIR"):
        return Path(os.environ["COGMECH_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "cogmech"


def write_entry(path: Path, data: bytes) -> None:
    """Write a cache entry whole or not at all: to ``.<name>.<process id>.partial`` beside it (the
    temporary-file rule of cosim's and fmu_build's atomic_file), then renamed, so that processes
    reading or writing it at the same time never see half of it. A directory that cannot be
    written leaves the entry out (the next process computes it again)."""
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial.write_bytes(data)
        os.replace(partial, path)
    except OSError:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)


def compiled_library(name: str, command: Callable[[Path], Sequence[str]], key: Sequence[bytes]) -> Path:
    """The shared library ``<cache>/kernels/<name>-<hash of key>.so``, compiled by ``command(output)``
    unless it exists. ``key`` holds whatever the build depends on (source, flags, versions).
    Raises ``CalledProcessError`` with the compiler's message."""
    digest = hashlib.sha256()
    for part in key:
        digest.update(part)
    path = cache_directory() / "kernels" / f"{name}-{digest.hexdigest()[:16]}.so"
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    # compiled beside its final name and renamed: processes building at once never see half a file
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        partial = Path(scratch) / path.name
        arguments = list(command(partial))
        done = subprocess.run(arguments, capture_output=True, text=True)
        if done.returncode != 0:
            raise subprocess.CalledProcessError(done.returncode, arguments, done.stdout, done.stderr)
        os.replace(partial, path)
    return path


def enable_compilation_cache() -> Path | None:
    """Point JAX's persistent compilation cache at ``<cache>/jax``; the directory in use, or None if off.

    Call before the process's first JAX compilation: JAX decides once whether it caches.
    """
    import jax

    if switched_off("COGMECH_JAX_CACHE"):
        return None
    chosen = jax.config.jax_compilation_cache_dir
    if chosen:
        return Path(chosen)
    directory = cache_directory() / "jax"
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: compile in every process, as without the cache
    jax.config.update("jax_compilation_cache_dir", str(directory))
    # the pipeline's pieces compile in well under JAX's default threshold of 1 s each
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return directory
