"""An FMU instance as the master drives it, whatever its FMI version.

``FMU2Instance`` (fmi2.py) and ``FMU3Instance`` (fmi3.py) keep the standard's calls under
their own names; besides them both offer what ``Slave`` lists, which is all the master
needs to start an instance, write and read its values and step it. ``new_instance`` picks
the version's class by the FMU's model description.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cosim.fmi.archive import DEFAULT_LIMIT
from cosim.fmi.fmi2 import FMU2Instance
from cosim.fmi.fmi3 import FMU3Instance
from cosim.fmi.fmu_instance import CallWatch, FMUCallError, FMUInstance
from cosim.fmi.model_description import fmi_major
from cosim.fmi.value_slots import ValueSlot

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription


class Slave(Protocol):
    path: Path
    instance_name: str
    time: float
    fmu_seconds: float
    log: deque[str]
    instantiated: bool
    fmi_version: str

    def start(self, start_time: float, slots: list[ValueSlot], values: list) -> None: ...
    def set_slots(self, slots: list[ValueSlot], values: list) -> None: ...
    def slot_reader(self, slots: list[ValueSlot]) -> Callable[[], np.ndarray]: ...
    def doStep(self, current_communication_point: float, communication_step_size: float) -> None: ...
    def terminate(self) -> None: ...
    def freeInstance(self) -> None: ...
    def get_call(self, kind: str) -> str: ...
    def error(self, call: str, status: str, detail: str = "") -> FMUCallError: ...


def new_instance(
    path: str | Path,
    instance_name: str,
    description: ModelDescription,
    watch: CallWatch | None = None,
    unpack_limit: int = DEFAULT_LIMIT,
) -> Slave:
    """The FMI 2.0 or 3.0 instance for the FMU at ``path`` (its checked ``description``);
    ``watch`` is told of every call it makes; its archive may unpack to ``unpack_limit`` bytes."""
    version = VERSIONS[fmi_major(description)]
    return version(path, instance_name, description, watch, unpack_limit)


# the FMI major version -> its instance (read_model_description refuses the others)
VERSIONS: dict[int, type[FMUInstance]] = {2: FMU2Instance, 3: FMU3Instance}
