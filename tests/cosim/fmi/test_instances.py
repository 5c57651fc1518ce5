"""The FMU layer: model-description checks, FMI calls, state, failures, capability flags."""

from __future__ import annotations

import math
import shutil
import zipfile

import pytest
from foreign.tank_reference import level_after

from cosim.fmi.fmi2 import FMU2Instance
from cosim.fmi.fmu_instance import FMUCallError, FMUCapabilityError
from cosim.fmi.model_description import FMUDescriptionError, FMUValidationWarning, read_model_description
from cosim.fmi.value_slots import ValueSlot

VR_INFLOW, VR_LEVEL, VR_OUTFLOW, VR_FAIL_TIME = 0, 1, 2, 7
VR_VALVE_SETTING, VR_STEPS_TAKEN = 0, 1
VR_PUMP_ON, VR_OVERFLOWING = 0, 1


def started(path, name="tank"):
    instance = FMU2Instance(path, name, read_model_description(path))
    instance.instantiate()
    instance.setupExperiment(0.0)
    instance.enterInitializationMode()
    instance.exitInitializationMode()
    return instance


def test_steps_match_the_exact_solution_with_real_integer_and_boolean_variables(drain_tank_fmu):
    tank = started(drain_tank_fmu)
    tank.setReal([VR_INFLOW], [0.3])
    tank.setInteger([VR_VALVE_SETTING], [2])
    expected, t, h = 0.0, 0.0, 0.05
    for k in range(40):
        if k == 20:
            tank.setBoolean([VR_PUMP_ON], [False])
        tank.doStep(t, h)
        t += h
        expected = level_after(expected, 0.3, k < 20, 2, h)
        assert tank.getReal([VR_LEVEL])[0] == pytest.approx(expected, rel=1e-12)
    assert tank.getInteger([VR_STEPS_TAKEN]) == [40]
    assert tank.getBoolean([VR_PUMP_ON]) == [False]
    assert tank.getReal([VR_OUTFLOW])[0] == pytest.approx(0.1 * 2 * expected, rel=1e-12)
    tank.terminate()
    tank.freeInstance()


def test_fmu_state_restores_the_trajectory(drain_tank_fmu):
    tank = started(drain_tank_fmu)
    tank.setReal([VR_INFLOW], [0.2])
    for k in range(5):
        tank.doStep(k * 0.05, 0.05)
    state = tank.getFMUstate()
    serialized = tank.serializeFMUstate(state)
    first = []
    for k in range(5, 10):
        tank.doStep(k * 0.05, 0.05)
        first.append(tank.getReal([VR_LEVEL])[0])
    for restore in (state, tank.deSerializeFMUstate(serialized)):
        tank.setFMUstate(restore)
        again = []
        for k in range(5, 10):
            tank.doStep(k * 0.05, 0.05)
            again.append(tank.getReal([VR_LEVEL])[0])
        assert again == first
    tank.freeFMUstate(state)
    tank.freeInstance()


def test_state_calls_are_refused_when_the_fmu_does_not_declare_them(thermal_mass_fmu):
    with pytest.warns(FMUValidationWarning):
        description = read_model_description(thermal_mass_fmu)
    instance = FMU2Instance(thermal_mass_fmu, "thermal", description)
    with pytest.raises(FMUCapabilityError, match="canGetAndSetFMUstate"):
        instance.getFMUstate()


def test_set_slots_writes_reals_as_set_real_does_the_last_value_of_a_variable_named_twice(drain_tank_fmu):
    """The master's per-window writes keep their buffers; what reaches the FMU is setReal's."""
    tank = started(drain_tank_fmu)
    inflow, fail_time = ValueSlot("Real", VR_INFLOW), ValueSlot("Real", VR_FAIL_TIME)
    expected, h = 0.0, 0.05
    for k, value in enumerate([0.3, 0.1, 0.1, 0.25]):
        tank.set_slots([inflow, fail_time], [value, 100.0])
        tank.doStep(k * h, h)
        expected = level_after(expected, value, True, 1, h)
    assert tank.getReal([VR_LEVEL])[0] == pytest.approx(expected, rel=1e-12)
    tank.set_slots([inflow, inflow], [0.5, 0.05])  # as write_groups: the later value
    assert tank.getReal([VR_INFLOW, VR_FAIL_TIME]) == [0.05, 100.0]
    tank.set_slots([inflow, ValueSlot("Integer", VR_VALVE_SETTING)], [0.2, 3])  # mixed types: one call per type
    assert tank.getReal([VR_INFLOW]) == [0.2] and tank.getInteger([VR_VALVE_SETTING]) == [3]
    tank.terminate()
    tank.freeInstance()


def test_a_failing_step_names_the_fmu_the_call_the_time_and_the_fmu_log(drain_tank_fmu):
    tank = started(drain_tank_fmu, "jammed")
    tank.setReal([VR_FAIL_TIME], [0.12])
    tank.doStep(0.0, 0.05)
    tank.doStep(0.05, 0.05)
    with pytest.raises(FMUCallError) as caught:
        tank.doStep(0.10, 0.05)
    error = caught.value
    assert error.call == "fmi2DoStep" and error.status == "Error"
    assert error.time == pytest.approx(0.10)
    assert error.instance == "jammed" and str(drain_tank_fmu) in str(error)
    assert any("valve jammed" in message for message in error.log_messages)
    assert "valve jammed" in str(error)


def test_the_fmu_log_is_captured_for_a_refused_input(drain_tank_fmu):
    tank = started(drain_tank_fmu)
    with pytest.raises(FMUCallError, match="valve_setting must be 0, 1, 2 or 3"):
        tank.setInteger([VR_VALVE_SETTING], [7])


def _rewritten(source, target, edit):
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            data = original.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            copy.writestr(item, data)
    return target


def test_model_exchange_and_other_versions_are_refused_by_name(drain_tank_fmu, tmp_path):
    me_only = _rewritten(
        drain_tank_fmu,
        tmp_path / "me.fmu",
        lambda xml: xml.replace("<CoSimulation", "<ModelExchange"),
    )
    with pytest.raises(
        FMUDescriptionError, match=r"me\.fmu: an FMI 2\.0 FMU with ModelExchange; this master drives CoSimulation only"
    ):
        read_model_description(me_only)
    fmi1 = _rewritten(
        drain_tank_fmu, tmp_path / "v1.fmu", lambda xml: xml.replace('fmiVersion="2.0"', 'fmiVersion="1.0"')
    )
    with pytest.raises(FMUDescriptionError, match=r"v1\.fmu: an FMI 1\.0 FMU.*2\.0 and 3\.0 Co-Simulation"):
        read_model_description(fmi1)
    not_a_zip = tmp_path / "broken.fmu"
    not_a_zip.write_text("not a zip")
    with pytest.raises(FMUDescriptionError, match="broken.fmu"):
        read_model_description(not_a_zip)


def test_validation_problems_are_warnings_and_the_fmu_still_runs(thermal_mass_fmu):
    with pytest.warns(FMUValidationWarning, match="InitialUnknowns"):
        description = read_model_description(thermal_mass_fmu)
    thermal = FMU2Instance(thermal_mass_fmu, "thermal", description)
    thermal.instantiate()
    thermal.setupExperiment(0.0)
    thermal.enterInitializationMode()
    thermal.exitInitializationMode()
    refs = {v.name: v.valueReference for v in description.modelVariables}
    thermal.setReal([refs["heater_power"]], [200.0])
    thermal.doStep(0.0, 10.0)
    # T(10 s) = T_ss + (T0 - T_ss) exp(-10 G / C), T_ss = T_amb + P / G, C = 500 J/K, G = 10 W/K
    expected = 293.15 + 20.0 + (293.15 - 313.15) * math.exp(-10.0 * 10.0 / 500.0)
    assert thermal.getReal([refs["temperature"]])[0] == pytest.approx(expected, rel=1e-12)
    thermal.terminate()
    thermal.freeInstance()


def test_only_once_per_process_fmu_refuses_a_second_instance_here(drain_tank_once_fmu):
    description = read_model_description(drain_tank_once_fmu)
    assert description.coSimulation.canBeInstantiatedOnlyOncePerProcess
    first = started(drain_tank_once_fmu, "first")
    second = FMU2Instance(drain_tank_once_fmu, "second", description)
    with pytest.raises(FMUCallError, match="only one instance per process"):
        second.instantiate()
    first.freeInstance()


def test_the_unzipped_fmu_is_shared_by_instances(drain_tank_fmu, tmp_path):
    copy = shutil.copy(drain_tank_fmu, tmp_path / "copy.fmu")
    a, b = started(copy, "a"), started(copy, "b")
    a.setReal([VR_INFLOW], [0.5])
    a.doStep(0.0, 1.0)
    b.doStep(0.0, 1.0)
    assert a.getReal([VR_LEVEL])[0] > 0 and b.getReal([VR_LEVEL])[0] == 0.0  # separate states
    a.freeInstance()
    b.freeInstance()
