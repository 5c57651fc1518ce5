"""One FMI 3.0 Co-Simulation instance, on fmpy's low-level ``FMU3Slave``.

The methods keep the standard's names; what both versions share (timing, errors, the
construction, the FMU-state calls) is ``FMUInstance`` (fmu_instance.py). What is FMI 3.0's own:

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

import numpy as np

from cosim.fmi import fmpy_bridge, fmu_instance, fmu_log
from cosim.fmi.fmu_instance import FMUInstance
from cosim.fmi.value_slots import ValueSlot

_CONVERT = {"Float64": float, "Float32": float, "Boolean": bool, "String": str}  # the integer types take int


class FMU3Instance(FMUInstance):
    """An instantiated FMI 3.0 FMU: ``instantiate`` ... ``doStep`` ... ``terminate``, ``freeInstance``."""

    fmi_version = "3.0"
    call_prefix = "fmi3"

    _open_slave = staticmethod(fmpy_bridge.new_slave3)

    # what the master calls (cosim/fmi/slave.py), over the typed calls below

    def _set(self, kind: str, vr: list[int], values: list) -> None:
        self.setValues(kind, vr, values)

    def _reader(self, kind: str, vrs: list[int], n_values: int) -> Callable[[], np.ndarray]:
        read = fmpy_bridge.value_reader3(self._slave, kind, vrs, n_values)
        return lambda: self._call(f"fmi3Get{kind}", read)

    # creation, initialization, destruction (fmi3ExitInitializationMode, fmi3Terminate, fmi3FreeInstance: FMUInstance)

    def start(self, start_time: float, slots: list[ValueSlot], values: list) -> None:
        """Instantiate and initialize, with ``values`` set before initialization."""
        self.instantiate()
        self.time = start_time
        self.set_slots(slots, values)
        self.enterInitializationMode(start_time=start_time)
        self.exitInitializationMode()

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

    getFMUState = fmu_instance.get_fmu_state("fmi3GetFMUState")
    setFMUState = fmu_instance.set_fmu_state("fmi3SetFMUState")
    freeFMUState = fmu_instance.free_fmu_state("fmi3FreeFMUState")
    serializeFMUState = fmu_instance.serialize_fmu_state("fmi3SerializeFMUState")
    deserializeFMUState = fmu_instance.deserialize_fmu_state("fmi3DeserializeFMUState")
