"""The fmpy internals cosim relies on (cosim/fmi/fmpy_bridge.py), against the installed fmpy.

If an fmpy release moves one of them, the test named after it fails here first.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description
from foreign.tank_reference import level_after

from cosim.fmi import fmpy_bridge, fmu_log

VR_INFLOW, VR_LEVEL, VR_OUTFLOW, VR_FAIL_TIME = 0, 1, 2, 7


@pytest.fixture
def tank(drain_tank_fmu, tmp_path):
    """An initialized drain tank on the bridge's callbacks; yields (slave, the instance's log).

    fmpy's logger proxy has one process-wide target, so the test uses the process's own
    callback struct (``fmu_log``): a struct freed while the proxy points at it crashes the
    next FMU that logs.
    """
    description = read_model_description(str(drain_tank_fmu))
    log = fmu_log.new_log()
    fmu_log.register("bridged", log)
    slave = fmpy_bridge.new_slave(
        extract(str(drain_tank_fmu), unzipdir=str(tmp_path)),
        description.guid,
        description.coSimulation.modelIdentifier,
        "bridged",
    )
    slave.instantiate(callbacks=fmu_log.callbacks(), loggingOn=True)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    yield slave, log
    slave.freeInstance()
    fmu_log.unregister("bridged", log)


def test_raw_do_step_advances_the_fmu_like_its_exact_solution(tank):
    slave, _ = tank
    slave.setReal([VR_INFLOW], [0.3])
    expected = 0.0
    for k in range(10):
        fmpy_bridge.do_step(slave, k * 0.05, 0.05)
        expected = level_after(expected, 0.3, True, 1, 0.05)
    assert slave.getReal([VR_LEVEL])[0] == pytest.approx(expected, rel=1e-12)


def test_real_reader_reads_what_get_real_reads_into_one_reused_view(tank):
    slave, _ = tank
    read = fmpy_bridge.real_reader(slave, [VR_LEVEL, VR_OUTFLOW])
    slave.setReal([VR_INFLOW], [0.2])
    fmpy_bridge.do_step(slave, 0.0, 0.05)
    first = read()
    assert np.array_equal(first, slave.getReal([VR_LEVEL, VR_OUTFLOW]))
    fmpy_bridge.do_step(slave, 0.05, 0.05)
    again = read()
    assert again is first and np.array_equal(again, slave.getReal([VR_LEVEL, VR_OUTFLOW]))


def test_real_writer_sets_what_set_real_sets_from_its_kept_buffer(tank):
    slave, _ = tank
    write = fmpy_bridge.real_writer(slave, [VR_INFLOW])
    expected = 0.0
    for k, inflow in enumerate([0.3, 0.3, 0.1, 0.25]):  # the same buffer, new values each time
        write([inflow])
        assert slave.getReal([VR_INFLOW]) == [inflow]
        fmpy_bridge.do_step(slave, k * 0.05, 0.05)
        expected = level_after(expected, inflow, True, 1, 0.05)
    assert slave.getReal([VR_LEVEL])[0] == pytest.approx(expected, rel=1e-12)


def test_a_failed_call_raises_fmpys_call_exception_with_the_status(tank):
    slave, log = tank
    slave.setReal([VR_FAIL_TIME], [0.0])
    with pytest.raises(fmpy_bridge.call_exception()) as raised:
        fmpy_bridge.do_step(slave, 0.0, 0.05)
    assert raised.value.status == 3  # fmi2Error
    # the FMU's message reached the instance's log through the proxy, with its status
    assert any(entry.startswith("[Error]") and "valve jammed" in entry for entry in log)


def test_the_logger_proxy_is_where_the_bridge_expects_it():
    import fmpy.logging

    assert callable(fmpy.logging.addLoggerProxy)


def test_fmi3_raw_reader_reads_arrays_and_other_types_into_reused_views(pump_station_fmu, tmp_path):
    description = read_model_description(str(pump_station_fmu))
    slave = fmpy_bridge.new_slave3(
        extract(str(pump_station_fmu), unzipdir=str(tmp_path)),
        description.guid,
        description.coSimulation.modelIdentifier,
        "bridged3",
    )
    slave.instantiate(logMessage=fmu_log.message_callback(fmu_log.new_log()))
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    slave.setInt32([1], [3])
    read_flows = fmpy_bridge.value_reader3(slave, "Float64", [10, 11], 4)  # flow (3 values) and total_flow
    read_on = fmpy_bridge.value_reader3(slave, "UInt8", [12], 1)
    slave.doStep(0.0, 0.1)
    first = read_flows()
    assert np.array_equal(first, slave.getFloat64([10, 11], 4)) and read_on().tolist() == [3]
    slave.doStep(0.1, 0.1)
    again = read_flows()
    assert again is first and np.array_equal(again, slave.getFloat64([10, 11], 4))
    slave.terminate()
    slave.freeInstance()


def test_a_library_that_fails_to_load_leaves_the_working_directory_as_it_was(tmp_path, drain_tank_fmu):
    import os

    directory = tmp_path / "unpacked"
    extract(str(drain_tank_fmu), unzipdir=str(directory))
    (directory / "binaries" / "linux64" / "drain_tank.so").write_text("not a shared library")
    before = os.getcwd()
    with pytest.raises(Exception, match="Failed to load shared library"):
        fmpy_bridge.new_slave(str(directory), "{guid}", "drain_tank", "broken")
    assert os.getcwd() == before


def test_the_component_and_function_addresses_call_the_fmu_as_fmpy_does(tank):
    import ctypes

    slave, _ = tank
    component = fmpy_bridge.component_address(slave)
    set_real, get_real = fmpy_bridge.function_addresses(slave, ("fmi2SetReal", "fmi2GetReal"))
    double_array = ctypes.POINTER(ctypes.c_double)
    refs = ctypes.POINTER(ctypes.c_uint)
    setter = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, refs, ctypes.c_size_t, double_array)(set_real)
    getter = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, refs, ctypes.c_size_t, double_array)(get_real)
    assert setter(component, (ctypes.c_uint * 1)(VR_INFLOW), 1, (ctypes.c_double * 1)(0.25)) == 0
    assert slave.getReal([VR_INFLOW]) == [0.25]  # written through the raw address, read back through fmpy
    value = (ctypes.c_double * 1)()
    assert getter(component, (ctypes.c_uint * 1)(VR_INFLOW), 1, value) == 0 and value[0] == 0.25
