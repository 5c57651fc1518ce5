"""One FMI 2.0 Co-Simulation instance, on fmpy's low-level ``FMU2Slave``.

The methods map one to one onto the FMI calls and keep their names, so a reader who
knows the standard knows the code. Every call is timed (``fmu_seconds``: the time spent
inside the FMU) and a failing call raises ``FMUCallError``, which names the FMU file,
the instance, the call, the FMI status, the simulation time and the FMU's own last log
messages (captured through the logger callback). ``FMU3Instance`` (instance3.py) is the
same for FMI 3.0; both offer the master ``start``, ``set_slots`` and ``slot_reader``
(cosim/fmi/slave.py).
"""

from __future__ import annotations

import time as clock
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cosim.fmi import fmpy_bridge, fmu_log
from cosim.fmi.archive import DEFAULT_LIMIT, unzip_directory
from cosim.fmi.value_slots import ValueSlot, slot_reader, write_groups

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription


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
        self.detail = detail
        log = "; ".join(self.log_messages) if self.log_messages else "no log messages"
        extra = f": {detail}" if detail else ""
        super().__init__(
            f"{call} returned {status} for instance {instance!r} of {self.fmu_path} at t = {time:.6g} s{extra} "
            f"[FMU log: {log}]"
        )

    def __reduce__(self):  # crosses process boundaries intact
        return (
            type(self),
            (self.fmu_path, self.instance, self.call, self.time, self.status, self.log_messages, self.detail),
        )


class FMUCapabilityError(RuntimeError):
    """A call the FMU does not declare it supports."""


class CallWatch(Protocol):
    """Told when each FMI call starts and ends: a worker process reports it to the master,
    which can then say in which call, at which time, an FMU hung or crashed."""

    def started(self, call: str, time: float) -> None: ...

    def finished(self) -> None: ...


class TimedCalls:
    """What instances of both FMI versions share: timed and watched calls, errors, capability checks."""

    def __init__(
        self, path: str | Path, instance_name: str, description: ModelDescription, watch: CallWatch | None = None
    ):
        self.path = Path(path)
        self.watch = watch
        self.instance_name = instance_name
        self.description = description
        self.time = 0.0  # s, the current communication point
        self.fmu_seconds = 0.0  # s, wall time spent inside FMI calls
        self.log = fmu_log.new_log()
        self.instantiated = False

    def _call(self, call: str, function, *args):
        if self.watch is not None:
            self.watch.started(call, self.time)
        start = clock.perf_counter()
        try:
            return function(*args)
        except fmpy_bridge.call_exception() as error:
            raise self.error(call, fmu_log.status_name(error.status)) from None  # type: ignore[attr-defined]
        except Exception as error:  # fmpy raises a plain Exception when fmi2Instantiate returns NULL
            raise self.error(call, "failure", str(error)) from None
        finally:
            self.fmu_seconds += clock.perf_counter() - start
            if self.watch is not None:
                self.watch.finished()

    def error(self, call: str, status: str, detail: str = "") -> FMUCallError:
        return FMUCallError(self.path, self.instance_name, call, self.time, status, list(self.log), detail)

    def _require(self, flag: str) -> None:
        if not getattr(self.description.coSimulation, flag):
            raise FMUCapabilityError(f"{self.path} (instance {self.instance_name!r}) does not declare {flag}")


class FMUInstance(TimedCalls):
    """An instantiated FMI 2.0 FMU: ``instantiate`` ... ``doStep`` ... ``terminate``, ``freeInstance``."""

    fmi_version = "2.0"

    def __init__(
        self,
        path: str | Path,
        instance_name: str,
        description: ModelDescription,
        watch: CallWatch | None = None,
        unpack_limit: int = DEFAULT_LIMIT,
    ):
        super().__init__(path, instance_name, description, watch)
        self._slave = fmpy_bridge.new_slave(
            unzip_directory(self.path, unpack_limit),
            description.guid,
            description.coSimulation.modelIdentifier,
            instance_name,
        )
        self._real_writers: dict[tuple[int, ...], Callable[[list[float]], None] | None] = {}

    # what the master calls (cosim/fmi/slave.py)

    def start(self, start_time: float, slots: list[ValueSlot], values: list) -> None:
        """Instantiate, set up and initialize, with ``values`` set before initialization."""
        self.instantiate()
        self.setupExperiment(start_time=start_time)
        self.set_slots(slots, values)
        self.enterInitializationMode()
        self.exitInitializationMode()

    def set_slots(self, slots: list[ValueSlot], values: list) -> None:
        if all(slot.type == "Real" and slot.element is None for slot in slots):
            write = self._real_writer(tuple(slot.value_reference for slot in slots))
            if write is not None:
                write([float(v) for v in values])
                return
        for kind, (vrs, flat) in write_groups(slots, values, _no_arrays).items():
            getattr(self, _SETTERS[kind])(vrs, flat)

    def _real_writer(self, vrs: tuple[int, ...]) -> Callable[[list[float]], None] | None:
        """One fmi2SetReal of ``vrs`` with its buffers kept: the master writes the same inputs
        every window. None for a variable named twice (``write_groups`` keeps its last value)."""
        if vrs not in self._real_writers:
            writer = None
            if len(set(vrs)) == len(vrs):
                writer = partial(self._call, "fmi2SetReal", fmpy_bridge.real_writer(self._slave, list(vrs)))
            self._real_writers[vrs] = writer
        return self._real_writers[vrs]

    def slot_reader(self, slots: list[ValueSlot]) -> Callable[[], np.ndarray]:
        """The values of ``slots`` as floats, read with one call per type (the array is reused)."""
        return slot_reader(slots, self._reader)

    def _reader(self, kind: str, vrs: list[int], n_values: int) -> Callable[[], np.ndarray]:
        if kind == "Real":
            return self.real_reader(vrs)
        get = self.getInteger if kind == "Integer" else self.getBoolean
        return lambda: np.asarray(get(vrs), dtype=float)

    @staticmethod
    def get_call(kind: str) -> str:
        return f"fmi2Get{kind}"

    def native_handles(self, functions: tuple[str, ...]) -> tuple[int, list[int]]:
        """The instance's ``fmi2Component`` and the addresses of its library's ``functions``, for
        native code that calls them itself (``batch_stepping``): valid while the instance lives."""
        return fmpy_bridge.component_address(self._slave), fmpy_bridge.function_addresses(self._slave, functions)

    # creation, initialization, destruction

    def instantiate(self, logging_on: bool = False) -> None:
        fmu_log.register(self.instance_name, self.log)
        try:
            self._call("fmi2Instantiate", self._slave.instantiate, False, fmu_log.callbacks(), logging_on)
        except FMUCallError:
            fmu_log.unregister(self.instance_name, self.log)
            raise
        self.instantiated = True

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
            fmu_log.unregister(self.instance_name, self.log)
            self._call("fmi2FreeInstance", self._slave.freeInstance)

    # stepping

    def doStep(self, current_communication_point: float, communication_step_size: float) -> None:
        self.time = current_communication_point
        self._call("fmi2DoStep", fmpy_bridge.do_step, self._slave, current_communication_point, communication_step_size)
        self.time = current_communication_point + communication_step_size

    # variables, by value reference

    def getReal(self, vr: list[int]) -> list[float]:
        return self._call("fmi2GetReal", self._slave.getReal, vr)

    def real_reader(self, vr: list[int]) -> Callable[[], np.ndarray]:
        """fmi2GetReal of the same variables again and again, with its buffers built once.

        Returns a function that reads them into a numpy view (valid until the next read).
        """
        read = fmpy_bridge.real_reader(self._slave, vr)
        return lambda: self._call("fmi2GetReal", read)

    def getInteger(self, vr: list[int]) -> list[int]:
        return self._call("fmi2GetInteger", self._slave.getInteger, vr)

    def getBoolean(self, vr: list[int]) -> list[bool]:
        return [bool(v) for v in self._call("fmi2GetBoolean", self._slave.getBoolean, vr)]

    def setReal(self, vr: list[int], values: list[float]) -> None:
        self._call("fmi2SetReal", self._slave.setReal, vr, [float(v) for v in values])

    def setInteger(self, vr: list[int], values: list[int]) -> None:
        self._call("fmi2SetInteger", self._slave.setInteger, vr, [int(v) for v in values])

    def setString(self, vr: list[int], values: list[str]) -> None:
        self._call("fmi2SetString", self._slave.setString, vr, [str(v) for v in values])

    def setBoolean(self, vr: list[int], values: list[bool]) -> None:
        self._call("fmi2SetBoolean", self._slave.setBoolean, vr, [bool(v) for v in values])

    # FMU state, where the FMU declares it

    def getFMUstate(self) -> object:
        self._require("canGetAndSetFMUstate")
        return self._call("fmi2GetFMUstate", self._slave.getFMUstate)

    def setFMUstate(self, state: object) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi2SetFMUstate", self._slave.setFMUstate, state)

    def freeFMUstate(self, state: object) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi2FreeFMUstate", self._slave.freeFMUstate, state)

    def serializeFMUstate(self, state: object) -> bytes:
        self._require("canSerializeFMUstate")
        return bytes(self._call("fmi2SerializeFMUstate", self._slave.serializeFMUstate, state))

    def deSerializeFMUstate(self, serialized: bytes) -> object:
        self._require("canSerializeFMUstate")
        return self._call("fmi2DeSerializeFMUstate", self._slave.deSerializeFMUstate, serialized)


_SETTERS = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean", "String": "setString"}


def _no_arrays(slot: ValueSlot) -> list:
    raise ValueError(f"FMI 2.0 has no array variables (value reference {slot.value_reference}, element {slot.element})")
