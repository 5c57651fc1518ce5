"""JAX's CPU thread pool, sized when the backend starts: one thread unless the user says otherwise.

XLA's CPU client sizes its pool of compute threads by the CPUs the starting thread may run
on, once, when JAX's backend starts; JAX has no setting for it. The agent's programs are
small (a few hundred operations on arrays of kilobytes, and one call of the native
reservoir kernel): on this project's 2-core machines a whole run confined to one CPU cost
about 17 % less CPU than on two, and no more wall time, and one pool thread cut the
act() and feature parts of a run's CPU (docs/performance.md, "One compute thread").
So ``start_cpu_backend`` starts the backend while the calling thread may run on ``N`` CPUs
only, then gives the calling thread, and every thread the start created, back the CPUs
it had: the pool has ``N`` threads, none of them pinned.

``COGMECH_JAX_THREADS=N`` sets ``N`` (default 1); ``0`` (or off) leaves JAX's default, one
thread per CPU. Nothing changes where the backend has already started (JAX was used before
the agent), off Linux, or where the process may run on ``N`` CPUs or fewer anyway.
"""

from __future__ import annotations

import contextlib
import os

from agent.compilation_cache import switched_off

VARIABLE = "COGMECH_JAX_THREADS"
_started: list[bool] = []  # [True] once this process has started the backend through here


def requested_threads() -> int | None:
    """The pool size ``COGMECH_JAX_THREADS`` asks for (default 1); None for JAX's default."""
    value = os.environ.get(VARIABLE, "").strip()
    if not value:
        return 1
    if switched_off(VARIABLE):
        return None
    threads = int(value) if value.isdigit() else -1
    if threads < 0:
        raise ValueError(f"{VARIABLE}={value!r}: expected a number of threads (1, 2, ...) or 0 for JAX's default")
    return threads or None


def start_cpu_backend() -> None:
    """Start JAX's backend with a pool of ``requested_threads()`` CPU threads (see the module's doc)."""
    import jax

    if _started:  # every policy calls this; the backend starts once per process
        return
    threads = requested_threads()  # a wrong value is refused by every policy, not only the first
    _started.append(True)
    allowed = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else set()
    before = set(_thread_ids())
    restricted = threads is not None and len(allowed) > threads
    if restricted:
        try:
            os.sched_setaffinity(0, set(sorted(allowed)[:threads]))
        except OSError:  # a container that refuses it: JAX's default pool, the run goes on
            restricted = False
    try:
        jax.devices()  # a no-op if the backend has started already
    finally:
        if restricted:
            os.sched_setaffinity(0, allowed)
            for thread in set(_thread_ids()) - before:
                with contextlib.suppress(OSError):  # a thread that has ended since
                    os.sched_setaffinity(thread, allowed)


def _thread_ids() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []
