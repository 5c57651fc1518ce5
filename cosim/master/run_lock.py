"""A run directory, claimed by one run at a time.

The claim is an exclusive ``flock`` on ``<run_dir>/.lock``, held for the run's life. The
kernel releases it when the process ends, however it ends (kill -9 included), so a run
that died never blocks the next one. The file names the holder (pid, host, start time)
for the message that refuses a second run.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import TextIO

LOCK_NAME = ".lock"


class RunDirectoryBusy(RuntimeError):
    """Another live run holds the run directory."""


class RunLock:
    def __init__(self, run_dir: Path):
        self.path = Path(run_dir) / LOCK_NAME
        self._file: TextIO | None = None

    def acquire(self) -> None:
        """Claim the directory now, or raise ``RunDirectoryBusy`` naming the run that holds it."""
        handle = open(self.path, "a+")  # noqa: SIM115 - held open for the run's life
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = _holder(handle.read())
            handle.close()
            raise RunDirectoryBusy(
                f"{self.path.parent} is in use by another run ({holder}); wait for it to end or choose another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}))
        handle.flush()
        self._file = handle

    def release(self) -> None:
        if self._file is not None:
            self._file.close()  # closing the descriptor releases the flock
            self._file = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _holder(text: str) -> str:
    try:
        record = json.loads(text)
        started = time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(record["started"]))
        return f"pid {record['pid']} on {record['host']}, started {started}"
    except (ValueError, KeyError, TypeError):
        return "holder unknown"
