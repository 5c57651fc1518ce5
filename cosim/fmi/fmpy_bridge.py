"""The parts of fmpy below its documented API that cosim relies on, in one place.

fmpy's public functions (``read_model_description``, ``extract``, ``validate_fmu``,
``FMU2Slave``'s and ``FMU3Slave``'s methods) are used as they are. Below them cosim needs:

- the ctypes callback types of ``fmpy.fmi2`` and the logger proxy of ``fmpy.logging``,
  which expands the printf-style arguments of an FMU's log messages in C;
- ``fmpy.fmi1.FMICallException``, the exception that carries a failed call's status
  (FMI 2.0 and 3.0 calls alike);
- the raw ``fmi2DoStep`` and ``fmi2GetReal`` of an ``FMU2Slave`` and the raw
  ``fmi3Get<Type>`` of an ``FMU3Slave``, with fmpy's ctypes types: its methods build
  ctypes arrays on every call, and the master reads the same sensors every sample;
- an ``FMU2Slave``'s component and the addresses of its library's ``fmi2*`` functions, for
  the native loop over a batch of instances (``batch_stepping``);
- from ``fmpy.ssp.ssd``: the SSP 1.0 schema check of a SystemStructure.ssd and the
  parameter-set reader, of an ``.ssv`` file or of an inline ``ssv:ParameterSet``.

tests/cosim/fmi/test_fmpy_bridge.py checks each of them against the installed fmpy, so that an
fmpy release that moves one fails there, with its name (pyproject pins fmpy < 0.4).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from contextlib import contextmanager
from ctypes import byref
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions
    from fmpy.fmi3 import FMU3Slave

# logger(environment, instance_name: bytes, status: int, category: bytes, message: bytes)
Logger = Callable[[object, bytes, int, bytes, bytes], None]


def callback_functions(logger: Logger) -> fmi2CallbackFunctions:
    """An ``fmi2CallbackFunctions`` struct whose logger calls ``logger`` with expanded messages.

    fmpy's proxy keeps one process-wide target, the last struct made here: keep it alive
    for the life of the process (``fmu_log.callbacks`` does), or the next FMU that logs
    calls freed memory.
    """
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(callbacks))
    except Exception:  # without the proxy, messages arrive unexpanded, which is still useful
        pass
    return callbacks


def call_exception() -> type[Exception]:
    """The exception fmpy raises for a call that returns Discard, Error or Fatal (``.status``)."""
    from fmpy.fmi1 import FMICallException

    return FMICallException


def new_slave(unzip_directory: str, guid: str, model_identifier: str, instance_name: str) -> FMU2Slave:
    from fmpy.fmi2 import FMU2Slave

    with _working_directory_kept():
        return FMU2Slave(
            guid=guid, unzipDirectory=unzip_directory, modelIdentifier=model_identifier, instanceName=instance_name
        )


@contextmanager
def _working_directory_kept():
    """fmpy changes into the library's folder to load it, and stays there if loading fails."""
    kept = os.getcwd()
    try:
        yield
    finally:
        os.chdir(kept)


def do_step(slave: FMU2Slave, current_communication_point: float, communication_step_size: float) -> None:
    """``fmi2DoStep`` with noSetFMUStatePriorToCurrentPoint = true: the master never rolls back."""
    slave.fmi2DoStep(slave.component, current_communication_point, communication_step_size, 1)


def component_address(slave: FMU2Slave) -> int:
    """The instance's ``fmi2Component`` as an address (fmpy keeps it as ``slave.component``)."""
    component = slave.component
    return int(component.value if hasattr(component, "value") else component)


def function_addresses(slave: FMU2Slave, names: tuple[str, ...]) -> list[int]:
    """The addresses of the FMU library's functions ``names`` (fmpy's loaded ``slave.dll``)."""
    addresses = [ctypes.cast(getattr(slave.dll, name), ctypes.c_void_p).value for name in names]
    return [int(address or 0) for address in addresses]


def real_reader(slave: FMU2Slave, value_references: list[int]) -> Callable[[], np.ndarray]:
    """``fmi2GetReal`` of the same variables again and again, with its buffers built once.

    The function returned reads them into a numpy view, valid until its next call.
    """
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    refs = (fmi2ValueReference * len(value_references))(*value_references)
    values = (fmi2Real * len(value_references))()
    view = np.ctypeslib.as_array(values)

    def read() -> np.ndarray:
        slave.fmi2GetReal(slave.component, refs, len(value_references), values)
        return view

    return read


def real_writer(slave: FMU2Slave, value_references: list[int]) -> Callable[[list[float]], None]:
    """``fmi2SetReal`` of the same variables again and again, with its buffers built once.

    The function returned writes its argument's values (floats, one per reference).
    """
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    refs = (fmi2ValueReference * len(value_references))(*value_references)
    values = (fmi2Real * len(value_references))()

    def write(new_values: list[float]) -> None:
        values[:] = new_values
        slave.fmi2SetReal(slave.component, refs, len(value_references), values)

    return write


def new_slave3(unzip_directory: str, instantiation_token: str, model_identifier: str, instance_name: str) -> FMU3Slave:
    from fmpy.fmi3 import FMU3Slave

    with _working_directory_kept():
        return FMU3Slave(
            guid=instantiation_token,
            unzipDirectory=unzip_directory,
            modelIdentifier=model_identifier,
            instanceName=instance_name,
        )


def value_reader3(
    slave: FMU3Slave, type_name: str, value_references: list[int], n_values: int
) -> Callable[[], np.ndarray]:
    """``fmi3Get<type_name>`` of the same variables (``n_values`` values in all) again and again.

    Its buffers are built once; the function returned reads into a numpy view, valid until
    its next call.
    """
    from fmpy import fmi3

    refs = (fmi3.fmi3ValueReference * len(value_references))(*value_references)
    values = (getattr(fmi3, f"fmi3{type_name}") * n_values)()
    view = np.ctypeslib.as_array(values)
    get = getattr(slave, f"fmi3Get{type_name}")

    def read() -> np.ndarray:
        get(slave.component, refs, len(value_references), values, n_values)
        return view

    return read


def validate_ssd(root: object) -> None:
    """Check an SSD's root element against the SSP 1.0 schema fmpy ships; raise listing the problems."""
    from fmpy.ssp.ssd import validate_tree

    validate_tree(root, "SystemStructureDescription.xsd")


def read_ssv(path: str | Path) -> Any:
    """The parameter set of the ``.ssv`` file at ``path`` (schema-checked), with ``.parameters``.

    Each parameter has ``name``, ``type`` (Real, Integer, Boolean, String, Enumeration,
    Binary), ``value`` (as written) and ``unit`` (Real only).
    """
    from fmpy.ssp.ssd import read_ssv as fmpy_read_ssv

    return fmpy_read_ssv(str(path))


def parameter_set(element: object) -> Any:
    """The parameter set of an inline ``ssv:ParameterSet`` element, as ``read_ssv`` returns it."""
    from fmpy.ssp.ssd import _get_parameter_set

    return _get_parameter_set(element)
