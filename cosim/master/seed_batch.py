"""B seeds stepping in lockstep: one FMU system per seed, in this process or one process each.

FMUs that declare ``canBeInstantiatedOnlyOncePerProcess`` get a worker process per seed
(the batch's instances then also step in parallel). A seed whose FMU fails is marked
dead; its error is kept, the other seeds go on.
"""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass

import numpy as np

from cosim.experiment.bindings import Assignment, Bindings
from cosim.fmi.instance import FMUCallError
from cosim.master.connected_system import ConnectedSystem


@dataclass
class SeedFailure:
    seed: int
    error: Exception
    step: int | None = None  # the interaction in which it failed
    phase: str | None = None

    def describe(self) -> str:
        return f"{type(self.error).__name__}: {self.error}"


class _LocalSystem:
    """An FMU system in this process, with the same request/result protocol as a worker."""

    def __init__(self, bindings: Bindings, label: str):
        self.system = ConnectedSystem(bindings, label)
        self._outcome: tuple = ("ok", None)

    def request(self, method: str, *args) -> None:
        try:
            self._outcome = ("ok", getattr(self.system, method)(*args))
        except FMUCallError as error:
            self._outcome = ("error", error)

    def result(self):
        status, value = self._outcome
        if status == "error":
            raise value
        return value

    @property
    def fmu_seconds(self) -> float:
        return self.system.fmu_seconds

    def close(self) -> None:
        self.system.close()


class _WorkerSystem:
    """An FMU system in a worker process of its own."""

    def __init__(self, bindings: Bindings, label: str):
        context = multiprocessing.get_context("spawn")  # fork is unsafe once JAX threads exist
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, bindings, label), daemon=True, name=label)
        self._process.start()
        child.close()
        self.label = label
        self.fmu_seconds = 0.0
        self._pending = False

    def request(self, method: str, *args) -> None:
        self._connection.send((method, args))
        self._pending = True

    def result(self):
        self._pending = False
        try:
            status, value, fmu_seconds = self._connection.recv()
        except (EOFError, ConnectionError):
            self._process.join(1.0)
            raise RuntimeError(
                f"the worker process of {self.label} ended (exit code {self._process.exitcode}) while running its FMU"
            ) from None
        self.fmu_seconds = fmu_seconds
        if status == "error":
            raise value
        return value

    def close(self) -> None:
        try:
            if self._pending:
                self.result()
            self._connection.send(("close", ()))
            self._connection.recv()
        except Exception:  # the worker may be gone already; nothing left to release then
            pass
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.kill()
        self._connection.close()


def _serve(connection, bindings: Bindings, label: str) -> None:
    system = ConnectedSystem(bindings, label)
    while True:
        try:
            method, args = connection.recv()
        except (EOFError, ConnectionError):  # the master is gone (killed): release the FMUs and leave
            system.close()
            return
        try:
            value = getattr(system, method)(*args)
            connection.send(("ok", value, system.fmu_seconds))
        except Exception as error:  # sent back whole; the master decides what it means
            connection.send(("error", _portable(error), system.fmu_seconds))
        if method == "close":
            return


def _portable(error: Exception) -> Exception:
    import pickle

    try:
        pickle.dumps(error)
        return error
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")


class SeedBatch:
    def __init__(self, bindings: Bindings, seeds: list[int], separate_processes: bool | None = None):
        self.bindings = bindings
        self.seeds = list(seeds)
        self.separate_processes = bindings.only_once_per_process if separate_processes is None else separate_processes
        kind = _WorkerSystem if self.separate_processes else _LocalSystem
        self.systems = [kind(bindings, f"seed{seed}") for seed in self.seeds]
        self.alive = np.ones(len(self.seeds), dtype=bool)
        self.failures: list[SeedFailure] = []

    @property
    def fmu_seconds(self) -> float:
        return sum(system.fmu_seconds for system in self.systems)

    def start(self, assignments: list[list[Assignment]]) -> list[SeedFailure]:
        return self._all("start", assignments)[1]

    def record_windows(self, assignments: list[list[Assignment]]) -> tuple[np.ndarray, list[SeedFailure]]:
        """Clean windows ``(B, N_l, N_s)``, NaN for dead seeds, and the failures of this window."""
        values, failed = self._all("record_window", assignments)
        windows = np.full((len(self.seeds), self.bindings.samples, len(self.bindings.sensors)), np.nan)
        for b, value in enumerate(values):
            if value is not None:
                windows[b] = value
        return windows, failed

    def _all(self, method: str, assignments: list[list[Assignment]]):
        live = np.flatnonzero(self.alive)
        for b in live:  # send everything first: worker processes then run in parallel
            self.systems[b].request(method, assignments[b])
        values: list = [None] * len(self.seeds)
        failed = []
        for b in live:
            try:
                values[b] = self.systems[b].result()
            except (FMUCallError, RuntimeError) as error:
                self.alive[b] = False
                failure = SeedFailure(self.seeds[b], error)
                self.failures.append(failure)
                failed.append(failure)
        return values, failed

    def close(self) -> None:
        for system in self.systems:
            system.close()
