"""The window of every in-process seed in one native call (cosim/fmi/batch_stepping.py).

``ConnectedSystem.record_window`` is the reference: it writes the inputs whose value
changed, steps and reads, one seed at a time. For the common system (one FMI 2.0 FMU, no
connections, scalar Real sensors, scalar inputs) ``NativeWindows`` makes the same FMI
calls for all live seeds in one call: the same values written (all of a type's inputs
where one of them changed), the same doSteps and readings, the same ``FMUCallError`` for
a failing call or a non-finite output. Each seed's first window with
``constant_outputs`` (read sample by sample and checked) and any window it cannot take
(other inputs than the plan's) go through ``ConnectedSystem``, whose record of the
values written is kept up to date before it is used again.
"""

from __future__ import annotations

import numpy as np

from cosim.experiment.bindings import Assignment, Bindings, VariableRef
from cosim.fmi import batch_stepping
from cosim.fmi.fmi2 import FMU2Instance as FMUInstance  # the native loop drives FMI 2.0 only
from cosim.fmi.fmu_instance import FMUCallError
from cosim.master.connected_system import ConnectedSystem

_NOT_WRITTEN = np.nan  # compares unequal to every value: written at the next window


def native_windows(bindings: Bindings, systems: list[ConnectedSystem]) -> NativeWindows | None:
    """The native path for these in-process systems, or None where it does not apply."""
    if len(bindings.fmus) != 1 or bindings.connections or not systems:
        return None
    if not all(s.output.slot.type == "Real" and s.output.element is None for s in bindings.sensors):
        return None
    instances = [i for system in systems for i in system.instances.values() if isinstance(i, FMUInstance)]
    if len(instances) != len(systems):
        return None  # FMI 3.0 keeps the Python path
    if not batch_stepping.available():
        return None
    return NativeWindows(bindings, systems, instances)


class NativeWindows:
    def __init__(self, bindings: Bindings, systems: list[ConnectedSystem], instances: list[FMUInstance]):
        self.bindings = bindings
        self.systems = systems
        self.instances = instances
        (fmu,) = bindings.fmus
        n, h = bindings.samples, bindings.step
        if not bindings.constant_outputs:  # read after every step
            self.window = batch_stepping.WindowCalls(n, 1, h, read_each=True)
        elif fmu.description.coSimulation.canHandleVariableCommunicationStepSize:  # one step of N_l h, one read
            self.window = batch_stepping.WindowCalls(1, n, h, read_each=False)
        else:  # N_l steps of h, one read
            self.window = batch_stepping.WindowCalls(n, 1, h, read_each=False)
        self._inputs: list[VariableRef] | None = None  # the plan's inputs, in the assignments' order
        self._unsupported = False  # the inputs are not all distinct scalars of the 2.0 types
        self._batch: batch_stepping.InstanceBatch | None = None
        self._written: np.ndarray | None = None  # (B, inputs): the values last written, while in use

    def record_windows(
        self, rows: np.ndarray, assignments: list[list[Assignment]]
    ) -> tuple[np.ndarray, list[FMUCallError | None]] | None:
        """The live seeds' (``rows``) clean windows ``(n, N_l, N_s)`` (NaN for a seed that failed)
        and each seed's error or None; None when this window must go through ``ConnectedSystem``
        (which then knows what was written)."""
        if not self._takes(rows, assignments):
            self._hand_back()
            return None
        assert self._inputs is not None and self._batch is not None  # planned by _takes
        if self._written is None:  # (again) in use: start from what ConnectedSystem wrote
            self._written = np.asarray(
                [[s.written.get((r.instance, r.name), _NOT_WRITTEN) for r in self._inputs] for s in self.systems],
                dtype=np.float64,
            ).reshape(len(self.systems), len(self._inputs))
        values = np.asarray([[value for _, value in assignments[b]] for b in rows], dtype=np.float64).reshape(
            len(rows), len(self._inputs)
        )
        changed = values != self._written[rows]
        first = np.array([self.systems[b].steps for b in rows], np.int64)
        window = self.window
        readings, errors, done = self._batch.step(rows, values, changed, first, window)
        self._written[rows] = np.where(changed, values, self._written[rows])
        for b, steps in zip(rows.tolist(), done.tolist()):
            self.systems[b].steps += steps
        windows = readings if window.read_each else np.repeat(readings, self.bindings.samples, axis=1)
        # the errors ConnectedSystem would raise: a non-finite output before (or instead of) a failed call
        suspect = ~np.isfinite(readings).all(axis=(1, 2))
        for i in np.flatnonzero(suspect | np.array([e is not None for e in errors])):
            errors[i] = self._first_problem(self.systems[rows[i]], readings[i], errors[i], int(first[i]), window)
        return windows, errors

    @staticmethod
    def _first_problem(system: ConnectedSystem, reading: np.ndarray, error, first: int, window) -> FMUCallError:
        try:
            if window.read_each:
                read = system.steps - first - (error is not None and error.call == batch_stepping.STAGES[-1])
                system.check_finite(reading[:read], first)
            elif error is None:
                system.check_finite(reading, system.steps - 1)
        except FMUCallError as non_finite:
            return non_finite
        return error

    def _takes(self, rows: np.ndarray, assignments: list[list[Assignment]]) -> bool:
        if self.bindings.constant_outputs and not all(self.systems[b].constant_checked for b in rows):
            return False  # a first window: read sample by sample and checked, by ConnectedSystem
        if self._unsupported:
            return False
        refs = [ref for ref, _ in assignments[rows[0]]]
        if self._inputs is None:
            if len({(r.instance, r.name) for r in refs}) != len(refs) or not all(
                r.element is None and r.slot.type in batch_stepping.SETTERS for r in refs
            ):
                self._unsupported = True  # e.g. an input named twice: ConnectedSystem keeps the last value
                return False
            self._inputs = refs
            self._batch = batch_stepping.InstanceBatch(
                self.instances, [r.slot for r in refs], [s.output.slot for s in self.bindings.sensors]
            )
        return all([ref for ref, _ in assignments[b]] == self._inputs for b in rows)

    def _hand_back(self) -> None:
        """Tell each ConnectedSystem what was written since it last wrote, before it writes again."""
        if self._written is None or self._inputs is None:
            return
        for system, written in zip(self.systems, self._written):
            for ref, value in zip(self._inputs, written):
                if not np.isnan(value):
                    system.written[(ref.instance, ref.name)] = _typed_like(ref, value)
        self._written = None


def _typed_like(ref: VariableRef, value: float):
    """A written value as ConnectedSystem's record keeps it (it compares the experiment's values)."""
    if ref.kind == "integer":
        return int(value)
    if ref.kind == "boolean":
        return bool(value)
    return float(value)
