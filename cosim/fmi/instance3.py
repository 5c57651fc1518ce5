"""One FMI 3.0 Co-Simulation instance, on fmpy's low-level ``FMU3Slave``.

Like ``FMUInstance`` (FMI 2.0): the methods keep the standard's names, every call is
timed and a failing call raises ``FMUCallError`` with the FMU, instance, call, status,
time and the FMU's log. What differs in FMI 3.0:

- no fmi3SetupExperiment: the start time goes to ``fmi3EnterInitializationMode``;
- one get/set call per type (Float64, Float32, Int8 ... UInt64, Boolean; Enumerations
  as Int64), each moving every value of an array variable;
- the log callback carries no instance name, so each instance has a callback of its own;
- event mode: the master never asks for it (``eventModeUsed = false``), so after
  ``fmi3ExitInitializationMode`` the FMU is in Step Mode and handles its events inside
  ``fmi3DoStep``. Clock variables, which need event mode, cannot be bound;
- ``fmi3DoStep`` may ask to end the simulation (``terminateSimulation``), which the
  master treats as a failed call.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.fmi import fmpy_bridge, fmu_log
from cosim.fmi.archive import DEFAULT_LIMIT, unzip_directory
from cosim.fmi.instance import CallWatch, TimedCalls
from cosim.fmi.model_description import start_values
from cosim.fmi.value_slots import ValueSlot, slot_reader, write_groups

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

_CONVERT = {"Float64": float, "Float32": float, "Boolean": bool, "String": str}  # the integer types take int


class FMU3Instance(TimedCalls):
    """An instantiated FMI 3.0 FMU: ``instantiate`` ... ``doStep`` ... ``terminate``, ``freeInstance``."""

    fmi_version = "3.0"

    def __init__(
        self,
        path: str | Path,
        instance_name: str,
        description: ModelDescription,
        watch: CallWatch | None = None,
        unpack_limit: int = DEFAULT_LIMIT,
    ):
        super().__init__(path, instance_name, description, watch)
        self._slave = fmpy_bridge.new_slave3(
            unzip_directory(self.path, unpack_limit),
            description.guid,
            description.coSimulation.modelIdentifier,
            instance_name,
        )
        self._arrays: dict[int, list] = {}  # value reference -> the array's values as last written
        self._variables = {v.valueReference: v for v in description.modelVariables if v.alias is None}

    # what the master calls (cosim/fmi/slave.py)

    def start(self, start_time: float, slots: list[ValueSlot], values: list) -> None:
        """Instantiate and initialize, with ``values`` set before initialization."""
        self.instantiate()
        self.time = start_time
        self.set_slots(slots, values)
        self.enterInitializationMode(start_time=start_time)
        self.exitInitializationMode()

    def set_slots(self, slots: list[ValueSlot], values: list) -> None:
        for kind, (vrs, flat) in write_groups(slots, values, self._kept_array).items():
            self.setValues(kind, vrs, flat)

    def slot_reader(self, slots: list[ValueSlot]) -> Callable[[], np.ndarray]:
        """The values of ``slots`` as floats, read with one call per type (the array is reused)."""
        return slot_reader(slots, self._reader)

    def _reader(self, kind: str, vrs: list[int], n_values: int) -> Callable[[], np.ndarray]:
        read = fmpy_bridge.value_reader3(self._slave, kind, vrs, n_values)
        return lambda: self._call(f"fmi3Get{kind}", read)

    def _kept_array(self, slot: ValueSlot) -> list:
        if slot.value_reference not in self._arrays:
            self._arrays[slot.value_reference] = start_values(self._variables[slot.value_reference])
        return self._arrays[slot.value_reference]

    @staticmethod
    def get_call(kind: str) -> str:
        return f"fmi3Get{kind}"

    # creation, initialization, destruction

    def instantiate(self, logging_on: bool = False) -> None:
        self._call(
            "fmi3InstantiateCoSimulation",
            self._slave.instantiate,
            False,  # visible
            logging_on,
            False,  # eventModeUsed
            False,  # earlyReturnAllowed
            fmu_log.message_callback(self.log),
        )
        self.instantiated = True

    def enterInitializationMode(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        self.time = start_time
        self._call("fmi3EnterInitializationMode", self._slave.enterInitializationMode, None, start_time, stop_time)

    def exitInitializationMode(self) -> None:
        self._call("fmi3ExitInitializationMode", self._slave.exitInitializationMode)

    def terminate(self) -> None:
        self._call("fmi3Terminate", self._slave.terminate)

    def freeInstance(self) -> None:
        if self.instantiated:
            self.instantiated = False
            self._call("fmi3FreeInstance", self._slave.freeInstance)

    # stepping

    def doStep(self, current_communication_point: float, communication_step_size: float) -> None:
        """``fmi3DoStep`` with noSetFMUStatePriorToCurrentPoint = true: the master never rolls back."""
        self.time = current_communication_point
        _, terminate, _, last_successful_time = self._call(
            "fmi3DoStep", self._slave.doStep, current_communication_point, communication_step_size, True
        )
        if terminate:
            raise self.error(
                "fmi3DoStep", "terminateSimulation", f"the FMU ended the simulation at t = {last_successful_time:.6g} s"
            )
        self.time = current_communication_point + communication_step_size

    # variables, by value reference: fmi3Get<Type> / fmi3Set<Type>

    def getValues(self, kind: str, vr: list[int], n_values: int | None = None) -> list:
        """``fmi3Get<kind>`` (``kind`` as in the standard: Float64, Int32, Boolean, ...)."""
        return self._call(f"fmi3Get{kind}", getattr(self._slave, f"get{kind}"), vr, n_values)

    def setValues(self, kind: str, vr: list[int], values: list) -> None:
        """``fmi3Set<kind>``, with every value of each array variable, in row-major order."""
        convert = _CONVERT.get(kind, int)
        self._call(f"fmi3Set{kind}", getattr(self._slave, f"set{kind}"), vr, [convert(v) for v in values])

    # FMU state, where the FMU declares it

    def getFMUState(self) -> object:
        self._require("canGetAndSetFMUstate")
        return self._call("fmi3GetFMUState", self._slave.getFMUState)

    def setFMUState(self, state: object) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi3SetFMUState", self._slave.setFMUState, state)

    def freeFMUState(self, state: object) -> None:
        self._require("canGetAndSetFMUstate")
        self._call("fmi3FreeFMUState", self._slave.freeFMUState, state)

    def serializeFMUState(self, state: object) -> bytes:
        self._require("canSerializeFMUstate")
        return bytes(self._call("fmi3SerializeFMUState", self._slave.serializeFMUState, state))

    def deserializeFMUState(self, serialized: bytes) -> object:
        self._require("canSerializeFMUstate")
        return self._call("fmi3DeserializeFMUState", self._slave.deserializeFMUState, serialized)
