"""The spectral radius of a reservoir's W_r, computed once per matrix and kept on disk.

The radius is numpy's dense eigenvalues' largest magnitude (LAPACK's dgeev), as it always
was. A Krylov method is no substitute here: W_r's eigenvalues fill a disc (the circular
law), so the largest is not separated from the next ones and ARPACK's largest-magnitude
iteration either fails to converge or returns a smaller eigenvalue (20 Lanczos vectors:
2 % off on one of 40 seeds; 40: no convergence in 4000 iterations). What is cut is the
repetition: a sweep draws every seed's reservoir once per agent variant, and a repeated
run draws it again. The radius is stored under ``<cache>/spectral_radius/`` (the cache
root of ``agent.compilation_cache``), named by a hash of the matrix's bytes, as the exact
float numpy gave; the same matrix drawn again reads it back bit for bit.
``COGMECH_RADIUS_CACHE=0`` turns it off; a cache that cannot be written is only not used.
"""

from __future__ import annotations

import hashlib

import numpy as np

from agent.compilation_cache import cache_directory, switched_off, write_entry


def spectral_radius(matrix: np.ndarray) -> float:
    """The largest eigenvalue magnitude of the square ``matrix``, from the cache if it was computed before."""
    matrix = np.ascontiguousarray(matrix)
    if switched_off("COGMECH_RADIUS_CACHE"):
        return _computed(matrix)
    path = cache_directory() / "spectral_radius" / f"{_key(matrix)}.txt"
    try:
        return float.fromhex(path.read_text().strip())
    except (OSError, ValueError):  # not computed yet, or a damaged entry: computed again
        pass
    radius = _computed(matrix)
    write_entry(path, radius.hex().encode())
    return radius


def _computed(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def _key(matrix: np.ndarray) -> str:
    digest = hashlib.blake2b(f"{matrix.dtype.str}{matrix.shape}".encode(), digest_size=20)
    digest.update(memoryview(matrix).cast("B"))
    return digest.hexdigest()
