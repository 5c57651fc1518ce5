"""One window of many FMI 2.0 instances of one FMU in one native call, instead of one Python call each.

The master steps a batch of seeds in lockstep; for a static model a window is one input
write, one ``fmi2DoStep`` and one read per seed, and with fmpy's and the master's Python
around each FMI call those cost several times what the FMU does. ``batch_stepping.c``
makes the same calls, with the same arguments and in the same order, for every instance
of the batch in one loop: it is compiled with the machine's C compiler on first use
(``$CC``, else ``gcc``) into ``<cache>/kernels``, by the compile-and-cache helper the
reservoir kernel uses too (``agent/compilation_cache.py``: cogmech's one cache of compiled
native code, imported here across packages on purpose). Without a compiler, or with
``COGMECH_NATIVE_FMI=0``, ``available()`` is False and the master keeps its Python path
(cosim/master/window_path.py decides).

The loop calls each ``FMU2Instance``'s own ``fmi2*`` functions on its component
(``FMU2Instance.native_handles``); a failing call becomes the same ``FMUCallError`` the
Python path raises, with the FMU's log.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agent.compilation_cache import compiled_library, switched_off
from cosim.fmi import fmu_log
from cosim.fmi.fmi2 import FMU2Instance
from cosim.fmi.fmu_instance import FMUCallError
from cosim.fmi.value_slots import ValueSlot

SOURCE = Path(__file__).with_name("batch_stepping.c")
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra")
# the calls in the order of the C loop's stages (its `stage` output)
STAGES = ("fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2DoStep", "fmi2GetReal")
SETTERS = {"Real": 0, "Integer": 1, "Boolean": 2}  # an input's FMI type -> its set call's stage

_state: dict[str, Any] = {}  # "library", or "reason" it is not available


def available() -> bool:
    """Whether the native loop is built and loaded in this process (decided once)."""
    if "library" not in _state and "reason" not in _state:
        if switched_off("COGMECH_NATIVE_FMI"):
            _state["reason"] = "COGMECH_NATIVE_FMI is off"
        elif _compiler() is None:
            _state["reason"] = "no C compiler: set CC or install gcc"
        else:
            try:
                _state["library"] = _load(build())
            except (OSError, subprocess.SubprocessError) as error:
                _state["reason"] = f"it did not build or load: {error}"
    return "library" in _state


def build() -> Path:
    """The loop's build for this source and compiler flags, compiled unless it exists."""
    compiler = _compiler() or "gcc"

    def command(output: Path) -> list[str]:
        return [compiler, *FLAGS, str(SOURCE), "-o", str(output)]

    return compiled_library("batch_stepping", command, (SOURCE.read_bytes(), " ".join(FLAGS).encode()))


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def _load(path: Path) -> ctypes.CDLL:
    library = ctypes.CDLL(str(path))
    pointer = ctypes.c_void_p
    library.cogmech_step_instances.restype = ctypes.c_int
    argtypes: list[Any] = (
        [ctypes.c_int, pointer, pointer, pointer]  # n, components, functions, set
        + [ctypes.c_int, pointer, pointer] * 3  # reals, integers, booleans: count, references, values
        + [pointer, ctypes.c_int, ctypes.c_int64, ctypes.c_double, ctypes.c_int]  # first, calls, c, h, read_each
        + [ctypes.c_int, pointer, pointer]  # outputs: count, references, readings
        + [pointer] * 4  # status, stage, done, seconds
    )
    library.cogmech_step_instances.argtypes = argtypes
    return library


@dataclass(frozen=True)
class WindowCalls:
    """The doSteps of one window: ``calls`` steps of ``steps_per_call`` communication steps of ``h``
    each, the outputs read after every step (``read_each``) or after the last."""

    calls: int
    steps_per_call: int
    h: float
    read_each: bool


class InstanceBatch:
    """FMI 2.0 instances of one FMU with the same inputs and outputs, stepped by the native loop.

    ``inputs`` are scalar Real, Integer or Boolean slots written in that order (each type in
    one call, in the order given); ``outputs`` scalar Real slots read in one call.
    """

    def __init__(self, instances: list[FMU2Instance], inputs: list[ValueSlot], outputs: list[ValueSlot]):
        if not available():
            raise RuntimeError(f"cosim.fmi.batch_stepping is not available: {_state.get('reason')}")
        self.instances = instances
        self.library: ctypes.CDLL = _state["library"]
        n = len(instances)
        self.columns = {kind: [i for i, slot in enumerate(inputs) if slot.type == kind] for kind in SETTERS}
        self._refs = {
            kind: np.array([inputs[i].value_reference for i in columns], np.uint32)
            for kind, columns in self.columns.items()
        }
        self._outputs = np.array([slot.value_reference for slot in outputs], np.uint32)
        handles = [instance.native_handles(STAGES) for instance in instances]
        self._components = np.array([component for component, _ in handles], np.uintp)
        self._functions = np.array([functions for _, functions in handles], np.uintp).reshape(n, len(STAGES))
        self._status = np.zeros(n, np.int32)
        self._stage = np.zeros(n, np.int32)
        self._done = np.zeros(n, np.int32)
        self._seconds = np.zeros(n)
        # the addresses of the arrays every window passes unchanged, taken once (a window
        # passes a prefix of the per-instance results, which starts at the same address)
        self._input_refs = [(len(self._refs[kind]), self._refs[kind].ctypes.data) for kind in SETTERS]
        self._output_refs = (len(self._outputs), self._outputs.ctypes.data)
        self._results = tuple(a.ctypes.data for a in (self._status, self._stage, self._done, self._seconds))

    def step(
        self, rows: np.ndarray, values: np.ndarray, changed: np.ndarray, first: np.ndarray, window: WindowCalls
    ) -> tuple[np.ndarray, list[FMUCallError | None], np.ndarray]:
        """Step the instances at ``rows`` through one window.

        ``values`` (n, inputs) are the inputs' values, ``changed`` (n, inputs) bool those to
        write: each type's inputs go in one call where one of them changed. ``first`` (n,) is
        the communication step each instance's window starts at.
        Returns the readings ``(n, reads, outputs)`` (NaN past a failure), per instance its
        ``FMUCallError`` or None, and the communication steps each completed. The instances'
        ``time`` and ``fmu_seconds`` are brought up to date.
        """
        n = len(rows)
        reads = window.calls if window.read_each else 1
        readings = np.full((n, reads, len(self._outputs)), np.nan)
        typed: dict[str, np.ndarray] = {
            "Real": np.ascontiguousarray(values[:, self.columns["Real"]], np.float64),
            "Integer": np.ascontiguousarray(values[:, self.columns["Integer"]], np.int32),
            "Boolean": np.ascontiguousarray(values[:, self.columns["Boolean"]] != 0, np.int32),
        }
        components = np.ascontiguousarray(self._components[rows])
        functions = np.ascontiguousarray(self._functions[rows])
        flags = np.zeros((n, len(SETTERS)), np.uint8)
        for kind, position in SETTERS.items():
            if self.columns[kind]:
                flags[:, position] = changed[:, self.columns[kind]].any(axis=1)
        first = np.ascontiguousarray(first, np.int64)
        status, stage, done, seconds = self._status[:n], self._stage[:n], self._done[:n], self._seconds[:n]
        self.library.cogmech_step_instances(
            n,
            components.ctypes.data,
            functions.ctypes.data,
            flags.ctypes.data,
            *(
                part
                for kind, (count, references) in zip(SETTERS, self._input_refs)
                for part in (count, references, typed[kind].ctypes.data)
            ),
            first.ctypes.data,
            window.calls,
            window.steps_per_call,
            window.h,
            int(window.read_each),
            *self._output_refs,
            readings.ctypes.data,
            *self._results,
        )
        errors: list[FMUCallError | None] = [None] * n
        ends = ((first + done) * window.h).tolist()
        for row, spent, end in zip(rows.tolist(), seconds.tolist(), ends):
            instance = self.instances[row]
            instance.fmu_seconds += spent
            instance.time = end
        for i in np.flatnonzero(status > 1):  # Discard, Error or Fatal: the call failed
            errors[i] = self.instances[rows[i]].error(STAGES[stage[i]], fmu_log.status_name(int(status[i])))
        return readings, errors, done.copy()
