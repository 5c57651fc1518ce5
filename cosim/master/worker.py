"""One seed's FMU system in a worker process of its own, so that its FMUs cannot take the run down.

The master sends one request per window (``Start``, ``RecordWindow``, ``Close``, from
``system_requests``) and waits for the answer. The worker writes the FMI call it is in,
and since when, to shared memory; so the master can tell a call that does not return
(the FMU's ``timeout``, s, set per ``[[fmu]]``) or a crash (the process died, of which
signal) apart from an answer, name the call, the instance and the simulation time, kill
the worker if it still runs, and mark that seed alone as failed.

Workers are forked from a fork server that has imported this module once: starting one
costs milliseconds, and none inherits the master's JAX threads. A worker runs this module
only: multiprocessing would import the master's ``__main__`` (a user's script) again in
each child, re-running a script without ``if __name__ == "__main__":``, so a worker is
started with a ``__main__`` that names no file or module (``without_main_module``).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import types
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.connection import Connection
from multiprocessing.sharedctypes import RawArray

from cosim.experiment.bindings import Bindings
from cosim.fmi import archive
from cosim.fmi.fmu_instance import FMUCallError
from cosim.master.connected_system import ConnectedSystem
from cosim.master.system_requests import Close, SystemRequest

FMI_CALLS = (
    "fmi2Instantiate",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2Terminate",
    "fmi2FreeInstance",
)
IDLE = -1.0
POLL_SECONDS = 0.05  # how often the master looks at a busy worker's call


class WorkerDied(FMUCallError):
    """A worker's FMU crashed the process, or an FMI call did not return within its timeout."""

    def __init__(self, fmu_path: str, instance: str, call: str, time: float, how: str):
        super().__init__(fmu_path, instance, call, time, how, [])
        self.args = (f"{call} did not return for instance {instance!r} of {fmu_path} at t = {time:.6g} s: {how}",)

    def __reduce__(self):  # made in the master, but a sweep's batch result may carry it further
        return (_rebuilt_worker_died, (self.args[0], self.fmu_path, self.instance, self.call, self.time, self.status))


def _rebuilt_worker_died(message: str, fmu_path: str, instance: str, call: str, time: float, status: str):
    error = WorkerDied(fmu_path, instance, call, time, status)
    error.args = (message,)
    return error


class _SharedCallWatch:
    """The worker side of the shared call record: [call index, simulation time, wall start], per FMU."""

    def __init__(self, record, fmu_index: int):
        self.record, self.offset = record, 3 * fmu_index

    def started(self, call: str, time_s: float) -> None:
        record, o = self.record, self.offset
        record[o + 1] = time_s
        record[o + 2] = time.monotonic()  # CLOCK_MONOTONIC: the same clock in every process
        record[o] = float(FMI_CALLS.index(call)) if call in FMI_CALLS else len(FMI_CALLS)

    def finished(self) -> None:
        self.record[self.offset] = IDLE


def _context():
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["cosim.master.worker"])
    return context


_main_swap = threading.Lock()  # sys.modules is the process's: one start at a time changes it


@contextmanager
def without_main_module() -> Iterator[None]:
    """While a worker starts, ``__main__`` is an empty module: the child imports nothing of the parent's.

    multiprocessing tells a child to import the parent's main module (by path for a script,
    by name for ``python -m``) so that it can unpickle what the script defines; a worker
    needs only this module (``_serve`` and its arguments are the master's own classes).
    """
    with _main_swap:
        main = sys.modules["__main__"]
        sys.modules["__main__"] = types.ModuleType("__main__")
        try:
            yield
        finally:
            sys.modules["__main__"] = main


class WorkerSystem:
    """The master side: the same request/result protocol as a system in this process."""

    def __init__(self, bindings: Bindings, label: str):
        context = _context()
        self.bindings = bindings
        self.label = label
        self._record = RawArray("d", [IDLE, 0.0, 0.0] * len(bindings.fmus))
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_serve, args=(child, bindings, label, self._record), daemon=True, name=label
        )
        with without_main_module():
            self._process.start()
        child.close()
        self.fmu_seconds = 0.0
        self._pending = False

    def request(self, request: SystemRequest) -> None:
        self._connection.send(request)
        self._pending = True

    def result(self):
        """The answer to the last request, or ``WorkerDied`` if the FMU crashed or hung."""
        while not self._connection.poll(POLL_SECONDS):
            if not self._process.is_alive():
                break
            hung = self._hung_call()
            if hung is not None:
                self._process.kill()
                self._process.join(5.0)
                archive.remove_directory_of(self._process.pid)
                self._pending = False
                raise hung
        self._pending = False
        try:
            status, value, fmu_seconds = self._connection.recv()
        except (EOFError, ConnectionError):
            raise self._death() from None
        self.fmu_seconds = fmu_seconds
        if status == "error":
            raise value
        return value

    def _current(self) -> tuple[int, str, float, float] | None:
        """(FMU index, call, simulation time, wall seconds in it) of the call under way, if any."""
        for i in range(len(self.bindings.fmus)):
            code, time_s, started = self._record[3 * i : 3 * i + 3]
            if code != IDLE:
                call = FMI_CALLS[int(code)] if int(code) < len(FMI_CALLS) else "an FMI call"
                return i, call, time_s, time.monotonic() - started
        return None

    def _hung_call(self) -> WorkerDied | None:
        current = self._current()
        if current is None:
            return None
        i, call, time_s, seconds = current
        fmu = self.bindings.fmus[i]
        if seconds <= fmu.timeout:
            return None
        how = f"no answer within its timeout of {fmu.timeout:g} s (the worker was killed)"
        return WorkerDied(str(fmu.path), f"{fmu.instance}.{self.label}", call, time_s, how)

    def _death(self) -> WorkerDied:
        self._process.join(5.0)
        archive.remove_directory_of(self._process.pid)
        code = self._process.exitcode
        how = (
            f"the worker process died of {signal.Signals(-code).name}"
            if code and code < 0
            else (f"the worker process exited with status {code}")
        )
        current = self._current()
        i, call, time_s = (current[0], current[1], current[2]) if current else (0, "an FMI call", float("nan"))
        fmu = self.bindings.fmus[i]
        return WorkerDied(str(fmu.path), f"{fmu.instance}.{self.label}", call, time_s, how)

    def close(self) -> None:
        if self._pending or not self._process.is_alive():  # busy (hung, or asked to stop) or gone
            self._process.kill()
        else:
            try:
                self._connection.send(Close())
                if self._connection.poll(10.0):
                    self._connection.recv()
            except (OSError, EOFError):  # gone in the meantime: nothing left to release
                pass
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(5.0)
        archive.remove_directory_of(self._process.pid)  # gone however it ended: its FMU copies too
        self._connection.close()


def _serve(connection: Connection, bindings: Bindings, label: str, record) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the master's to handle
    watches = [_SharedCallWatch(record, i) for i in range(len(bindings.fmus))]
    system = ConnectedSystem(bindings, label, watches)
    while True:
        try:
            request: SystemRequest = connection.recv()
        except (EOFError, ConnectionError):  # the master is gone (killed): release the FMUs and leave
            system.close()
            archive.remove_directory_of(os.getpid())
            return
        try:
            value = request.apply(system)
            connection.send(("ok", value, system.fmu_seconds))
        except Exception as error:  # sent back whole; the master decides what it means
            connection.send(("error", _portable(error), system.fmu_seconds))
        if isinstance(request, Close):
            archive.remove_directory_of(os.getpid())  # a forked process runs no atexit handlers
            return


def _portable(error: Exception) -> Exception:
    try:
        pickle.dumps(error)
        return error
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")
