"""SIGTERM and SIGINT as a request to stop the run at the next interaction boundary.

The first signal sets a flag that the run loop reads between interactions, so that the
step log ends with whole interactions and the summary says where it stopped. A second
signal stops at once (an FMU call that hangs, a long pre-learning fit). Signals can only
be caught in the main thread: in a Dask worker's task thread the handlers stay as they are.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(Exception):
    """The run was asked to stop by a signal; ``exit_status`` is the shell's 128 + signal number."""

    def __init__(self, signum: int):
        self.signum = signum
        self.run_dir: Path | None = None  # set by the run that stopped
        self.signal_name = signal.Signals(signum).name
        super().__init__(f"interrupted by {self.signal_name}")

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


class StopSignals:
    """While active, the stop signals are recorded instead of killing the process."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, signal._HANDLER] = {}

    def check(self) -> None:
        """Raise ``RunInterrupted`` if a stop signal has arrived."""
        if self.received is not None:
            raise RunInterrupted(self.received)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.received is not None:  # asked twice: stop now, wherever the run is
            raise RunInterrupted(signum)
        self.received = signum

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()
