"""One FMI 2.0 Co-Simulation instance, on fmpy's low-level ``FMU2Slave``.

The methods map one to one onto the FMI 2.0 calls and keep their names; what both versions
share (timing, errors, the construction, the FMU-state calls) is ``FMUInstance``
(fmu_instance.py). What is FMI 2.0's own:

- ``fmi2SetupExperiment`` takes the start time, before the initialization mode;
- one get/set call per type of the four (Real, Integer, Boolean, String), scalars only;
- the log callback carries the instance name, so there is one callback per process
  (``fmu_log.callbacks``), and an instance registers its log under its name;
- the master's inputs of Real scalars go in one ``fmi2SetReal`` whose buffers are kept
  (``set_slots``), and the native loop over a batch of instances calls the FMU's
  ``fmi2*`` functions itself (``native_handles``, ``batch_stepping``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property, partial

import numpy as np

from cosim.fmi import fmpy_bridge, fmu_instance, fmu_log
from cosim.fmi.fmu_instance import FMUCallError, FMUInstance
from cosim.fmi.value_slots import ValueSlot


class FMU2Instance(FMUInstance):
    """An instantiated FMI 2.0 FMU: ``instantiate`` ... ``doStep`` ... ``terminate``, ``freeInstance``."""

    fmi_version = "2.0"
    call_prefix = "fmi2"

    _open_slave = staticmethod(fmpy_bridge.new_slave)

    # what the master calls (cosim/fmi/slave.py), over the typed calls below

    def set_slots(self, slots: list[ValueSlot], values: list) -> None:
        if all(slot.type == "Real" and slot.element is None for slot in slots):
            write = self._real_writer(tuple(slot.value_reference for slot in slots))
            if write is not None:
                write([float(v) for v in values])
                return
        super().set_slots(slots, values)

    @cached_property
    def _real_writers(self) -> dict[tuple[int, ...], Callable[[list[float]], None] | None]:
        """The writers ``_real_writer`` made, by the value references they write (a dict made on first use)."""
        return {}

    def _real_writer(self, vrs: tuple[int, ...]) -> Callable[[list[float]], None] | None:
        """One fmi2SetReal of ``vrs`` with its buffers kept: the master writes the same inputs
        every window. None for a variable named twice (``write_groups`` keeps its last value)."""
        if vrs not in self._real_writers:
            writer = None
            if len(set(vrs)) == len(vrs):
                writer = partial(self._call, "fmi2SetReal", fmpy_bridge.real_writer(self._slave, list(vrs)))
            self._real_writers[vrs] = writer
        return self._real_writers[vrs]

    def _set(self, kind: str, vr: list[int], values: list) -> None:
        setters: dict[str, Callable[[list[int], list], None]] = {
            "Real": self.setReal,
            "Integer": self.setInteger,
            "Boolean": self.setBoolean,
            "String": self.setString,
        }
        setters[kind](vr, values)

    def _kept_array(self, slot: ValueSlot) -> list:
        raise ValueError(
            f"FMI 2.0 has no array variables (value reference {slot.value_reference}, element {slot.element})"
        )

    def _reader(self, kind: str, vrs: list[int], n_values: int) -> Callable[[], np.ndarray]:
        if kind == "Real":
            return self.real_reader(vrs)
        get = self.getInteger if kind == "Integer" else self.getBoolean
        return lambda: np.asarray(get(vrs), dtype=float)

    def native_handles(self, functions: tuple[str, ...]) -> tuple[int, list[int]]:
        """The instance's ``fmi2Component`` and the addresses of its library's ``functions``, for
        native code that calls them itself (``batch_stepping``): valid while the instance lives."""
        return fmpy_bridge.component_address(self._slave), fmpy_bridge.function_addresses(self._slave, functions)

    # creation, initialization, destruction (fmi2ExitInitializationMode, fmi2Terminate, fmi2FreeInstance: FMUInstance)

    def start(self, start_time: float, slots: list[ValueSlot], values: list) -> None:
        """Instantiate, set up and initialize, with ``values`` set before initialization."""
        self.instantiate()
        self.setupExperiment(start_time=start_time)
        self.set_slots(slots, values)
        self.enterInitializationMode()
        self.exitInitializationMode()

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

    def freeInstance(self) -> None:
        if self.instantiated:
            fmu_log.unregister(self.instance_name, self.log)
        super().freeInstance()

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

    getFMUstate = fmu_instance.get_fmu_state("fmi2GetFMUstate")
    setFMUstate = fmu_instance.set_fmu_state("fmi2SetFMUstate")
    freeFMUstate = fmu_instance.free_fmu_state("fmi2FreeFMUstate")
    serializeFMUstate = fmu_instance.serialize_fmu_state("fmi2SerializeFMUstate")
    deSerializeFMUstate = fmu_instance.deserialize_fmu_state("fmi2DeSerializeFMUstate")
