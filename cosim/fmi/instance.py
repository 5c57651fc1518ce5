"""One FMI 2.0 Co-Simulation instance, on fmpy's low-level ``FMU2Slave``.

The methods map one to one onto the FMI calls and keep their names, so a reader who
knows the standard knows the code. Every call is timed (``fmu_seconds``: the time spent
inside the FMU) and a failing call raises ``FMUCallError``, which names the FMU file,
the instance, the call, the FMI status, the simulation time and the FMU's own last log
messages (captured through the logger callback).
"""

from __future__ import annotations

import atexit
import shutil
import time as clock
from collections import deque
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy.model_description import ModelDescription

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
LOG_LENGTH = 20  # messages kept per instance for error reports

_extracted: dict[tuple[str, float], str] = {}  # (FMU path, mtime) -> unzip directory, per process


# One logger callback per process, dispatching on the instance name: fmpy's native proxy
# (which expands the printf-style arguments of FMU messages) keeps a single Python target.
_logs: dict[str, list[deque[str]]] = {}  # live instance name -> their logs
_callback_struct = None


def _callbacks():
    global _callback_struct
    if _callback_struct is None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_dispatch_log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(callbacks))
        except Exception:  # without the proxy, messages arrive unexpanded, which is still useful
            pass
        _callback_struct = callbacks
    return _callback_struct


def _dispatch_log(environment, instance_name, status, category, message) -> None:
    name = instance_name.decode("utf-8", "replace") if instance_name else ""
    label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
    text = message.decode("utf-8", "replace") if message else ""
    entry = f"[{label}] {text}"
    if name in _logs:
        targets = _logs[name]
    else:  # an FMU that logs under another name: every live instance may need to know
        targets = [log for logs in _logs.values() for log in logs]
        entry = f"[{label}] ({name}) {text}"
    for log in targets:
        log.append(entry)


class FMUCallError(RuntimeError):
    """An FMI call failed (Discard, Error, Fatal), or an output was not finite."""

    def __init__(
        self,
        fmu_path: str | Path,
        instance: str,
        call: str,
        time: float,
        status: str,
        log_messages: list[str],
        detail: str = "",
    ):
        self.fmu_path = str(fmu_path)
        self.instance = instance
        self.call = call
        self.time = time
        self.status = status
        self.log_messages = list(log_messages)
        log = "; ".join(self.log_messages) if self.log_messages else "no log messages"
        extra = f": {detail}" if detail else ""
        super().__init__(
            f"{call} returned {status} for instance {instance!r} of {self.fmu_path} at t = {time:.6g} s{extra} "
            f"[FMU log: {log}]"
        )

    def __reduce__(self):  # crosses process boundaries intact
        return (
            type(self),
            (self.fmu_path, self.instance, self.call, self.time, self.status, self.log_messages, ""),
        )


class FMUCapabilityError(RuntimeError):
    """A call the FMU does not declare it supports."""


def unzip_directory(path: Path) -> str:
    """Extract the FMU once per process and reuse the directory for all its instances."""
    from fmpy import extract

    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _extracted:
        directory = extract(str(path))
        _extracted[key] = directory
        atexit.register(shutil.rmtree, directory, True)
    return _extracted[key]


class FMUInstance:
    """An instantiated FMU: ``instantiate`` ... ``doStep`` ... ``terminate``, ``freeInstance``."""

    def __init__(self, path: str | Path, instance_name: str, description: ModelDescription):
        from fmpy.fmi2 import FMU2Slave

        self.path = Path(path)
        self.instance_name = instance_name
        self.description = description
        self.time = 0.0  # s, the current communication point
        self.fmu_seconds = 0.0  # s, wall time spent inside FMI calls
        self.log: deque[str] = deque(maxlen=LOG_LENGTH)
        self._slave = FMU2Slave(
            guid=description.guid,
            unzipDirectory=unzip_directory(self.path),
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.instantiated = False

    def _call(self, call: str, function, *args):
        from fmpy.fmi1 import FMICallException

        start = clock.perf_counter()
        try:
            return function(*args)
        except FMICallException as error:
            raise self.error(call, STATUS_NAMES[error.status] if 0 <= error.status < 6 else str(error.status)) from None
        except Exception as error:  # fmpy raises a plain Exception when fmi2Instantiate returns NULL
            raise self.error(call, "failure", str(error)) from None
        finally:
            self.fmu_seconds += clock.perf_counter() - start

    def error(self, call: str, status: str, detail: str = "") -> FMUCallError:
        return FMUCallError(self.path, self.instance_name, call, self.time, status, list(self.log), detail)

    # creation, initialization, destruction

    def instantiate(self, logging_on: bool = False) -> None:
        self._register()
        try:
            self._call("fmi2Instantiate", self._slave.instantiate, False, _callbacks(), logging_on)
        except FMUCallError:
            self._unregister()
            raise
        self.instantiated = True

    def _register(self) -> None:
        _logs.setdefault(self.instance_name, []).append(self.log)

    def _unregister(self) -> None:
        logs = _logs.get(self.instance_name, [])
        if any(log is self.log for log in logs):
            logs[:] = [log for log in logs if log is not self.log]
        if not logs:
            _logs.pop(self.instance_name, None)

    def setupExperiment(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        self.time = start_time
        self._call("fmi2SetupExperiment", self._slave.setupExperiment, None, start_time, stop_time)

    def enterInitializationMode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)

    def exitInitializationMode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)

    def terminate(self) -> None:
        self._call("fmi2Terminate", self._slave.terminate)

    def freeInstance(self) -> None:
        if self.instantiated:
            self.instantiated = False
            self._unregister()
            self._call("fmi2FreeInstance", self._slave.freeInstance)

    # stepping

    def doStep(self, current_communication_point: float, communication_step_size: float) -> None:
        self.time = current_communication_point
        self._call(
            "fmi2DoStep",
            self._slave.fmi2DoStep,
            self._slave.component,
            current_communication_point,
            communication_step_size,
            1,
        )  # noSetFMUStatePriorToCurrentPoint: the master never rolls back
        self.time = current_communication_point + communication_step_size

    # variables, by value reference

    def getReal(self, vr: list[int]) -> list[float]:
        return self._call("fmi2GetReal", self._slave.getReal, vr)

    def real_reader(self, vr: list[int]):
        """fmi2GetReal of the same variables again and again, with its buffers built once.

        Returns a function that reads them into a numpy view (valid until the next read).
        """
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        refs = (fmi2ValueReference * len(vr))(*vr)
        values = (fmi2Real * len(vr))()
        view = np.ctypeslib.as_array(values)

        def read() -> np.ndarray:
            self._call("fmi2GetReal", self._slave.fmi2GetReal, self._slave.component, refs, len(vr), values)
            return view

        return read

    def getInteger(self, vr: list[int]) -> list[int]:
        return self._call("fmi2GetInteger", self._slave.getInteger, vr)

    def getBoolean(self, vr: list[int]) -> list[bool]:
        return [bool(v) for v in self._call("fmi2GetBoolean", self._slave.getBoolean, vr)]

    def setReal(self, vr: list[int], values: list[float]) -> None:
        self._call("fmi2SetReal", self._slave.setReal, vr, [float(v) for v in values])

    def setInteger(self, vr: list[int], values: list[int]) -> None:
        self._call("fmi2SetInteger", self._slave.setInteger, vr, [int(v) for v in values])

    def setBoolean(self, vr: list[int], values: list[bool]) -> None:
        self._call("fmi2SetBoolean", self._slave.setBoolean, vr, [bool(v) for v in values])

    # FMU state, where the FMU declares it

    def _require(self, flag: str) -> None:
        if not getattr(self.description.coSimulation, flag):
            raise FMUCapabilityError(f"{self.path} (instance {self.instance_name!r}) does not declare {flag}")

    def getFMUstate(self):
        self._require("canGetAndSetFMUstate")
        return self._call("fmi2GetFMUstate", self._slave.getFMUstate)

    def setFMUstate(self, state) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi2SetFMUstate", self._slave.setFMUstate, state)

    def freeFMUstate(self, state) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi2FreeFMUstate", self._slave.freeFMUstate, state)

    def serializeFMUstate(self, state) -> bytes:
        self._require("canSerializeFMUstate")
        return bytes(self._call("fmi2SerializeFMUstate", self._slave.serializeFMUstate, state))

    def deSerializeFMUstate(self, serialized: bytes):
        self._require("canSerializeFMUstate")
        return self._call("fmi2DeSerializeFMUstate", self._slave.deSerializeFMUstate, serialized)
