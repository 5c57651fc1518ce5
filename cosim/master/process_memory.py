"""How a run's process asks for memory: small pages, and the collector paused while it sets up.

Both are for the processes the CLI starts: ``cogmech run`` and ``cogmech demo`` run inside
:func:`run_process`; ``cogmech sweep`` asks for small pages only (:func:`use_small_pages`),
which its local workers inherit, and leaves their collectors alone. A script that calls
``run_experiment`` keeps its process as it was. Neither changes a result, only CPU time
(docs/performance.md, "The run's process and its memory"):

- Transparent huge pages (Linux): on the virtual machines we measured, the kernel zeroing
  fresh 2 MB pages took 1-2 s of system time in a 32-seed beam run; with ordinary 4 kB
  pages the run's system time is 0.5-0.8 s. ``COGMECH_HUGE_PAGES=1`` keeps the kernel's
  default. The setting is inherited by the processes this one starts.
- Python's cyclic garbage collector: importing JAX, pymdp and scikit-learn and building the
  agent allocate hundreds of thousands of objects that live as long as the process, and
  the collector's full passes over them free almost nothing. It is paused from the
  process's start until the run's policy is built (:func:`run_is_set_up`); then every
  object alive moves to the permanent generation (``gc.freeze``) and the collector runs
  again, over what the run allocates from then on. When the run is over they are the
  collector's again, and at the process's exit everything is frozen: the interpreter's
  last full passes over the heap free nothing the process's end does not (after a
  32-seed beam run they cost 0.96-1.00 s of CPU, 0.18-0.20 s frozen).
"""

from __future__ import annotations

import atexit
import ctypes
import gc
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_PR_SET_THP_DISABLE = 41  # <linux/prctl.h>
HUGE_PAGES_VARIABLE = "COGMECH_HUGE_PAGES"

_collector_paused = False  # by run_process, not by someone else
_freeze_at_exit = False  # registered


@contextmanager
def run_process() -> Iterator[None]:
    """Ordinary pages for this process (and its children); the collector paused until the run is set up.

    When the block ends the collector runs again, whether the run got as far as
    :func:`run_is_set_up` or not (a wrong experiment file), and what was frozen goes back to
    the collector's care, so that a process with more to do after the run (a test's, a
    script's that uses the CLI) can free it.
    """
    global _collector_paused, _freeze_at_exit
    use_small_pages()
    if not _freeze_at_exit:
        atexit.register(gc.freeze)  # runs before the interpreter's last collection
        _freeze_at_exit = True
    paused = gc.isenabled()
    if paused:
        gc.disable()
        _collector_paused = True
    try:
        yield
    finally:
        if paused:
            if not _collector_paused:  # run_is_set_up froze the heap: give it back
                gc.unfreeze()
            _collector_paused = False
            gc.enable()


def use_small_pages() -> bool:
    """No transparent huge pages in this process and the ones it starts, unless ``COGMECH_HUGE_PAGES=1``.

    False where nothing changed: asked to keep them, not Linux, or the kernel refused.
    """
    if os.environ.get(HUGE_PAGES_VARIABLE, "").strip().lower() in ("1", "on", "true", "yes"):
        return False
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_THP_DISABLE, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def run_is_set_up() -> None:
    """The policy is built: freeze what is alive and resume the collector, if :func:`run_process` paused it."""
    global _collector_paused
    if _collector_paused:
        gc.freeze()
        gc.enable()
        _collector_paused = False
