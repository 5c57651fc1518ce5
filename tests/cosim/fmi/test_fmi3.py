"""FMI 3.0 Co-Simulation: the hand-written pump_station FMU, alone and connected to an FMI 2.0 one.

Every number is checked against the exact solution (tests/foreign/pump_reference.py and
tank_reference.py), written from the models' equations, not from their C.
"""

from __future__ import annotations

import numpy as np
import pytest
from foreign.pump_reference import BOOST, ECO, flows_after
from foreign.tank_reference import level_after

from cosim.experiment.bindings import bind
from cosim.experiment.loader import load_experiment
from cosim.experiment.schema import ExperimentError
from cosim.fmi.fmi3 import FMU3Instance
from cosim.fmi.fmu_instance import FMUCallError
from cosim.fmi.model_description import read_model_description
from cosim.fmi.slave import new_instance
from cosim.master.run import run_experiment
from cosim.study.results import read_step_log, read_summary, windows

VR = {
    "pumps_running": 1,
    "mode": 2,
    "emergency_stop": 3,
    "suction_level": 4,
    "fail_time": 5,
    "nominal_flow": 6,
    "time_constant": 7,
    "flow": 10,
    "total_flow": 11,
    "pumps_on": 12,
    "steps_taken": 13,
}


def started(path, name="station", time_constant=None):
    description = read_model_description(path)
    station = new_instance(path, name, description)
    assert isinstance(station, FMU3Instance)
    station.instantiate()
    if time_constant is not None:
        station.setValues("Float32", [VR["time_constant"]], [time_constant])
    station.enterInitializationMode(start_time=0.0)
    station.exitInitializationMode()
    return station


def test_steps_follow_the_exact_solution_with_every_type_the_fmu_has(pump_station_fmu):
    station = started(pump_station_fmu, time_constant=0.3)
    tau = float(np.float32(0.3))  # the FMU holds a Float32: the reference uses that value
    flows, h = np.zeros(3), 0.1
    plan = [(2, BOOST, False)] * 5 + [(3, ECO, False)] * 5 + [(3, ECO, True)] * 5
    for k, (running, mode, stop) in enumerate(plan):
        station.setValues("Int32", [VR["pumps_running"]], [running])
        station.setValues("Int64", [VR["mode"]], [mode])  # an Enumeration is set as Int64
        station.setValues("Boolean", [VR["emergency_stop"]], [stop])
        station.doStep(k * h, h)
        flows = flows_after(flows, running, h, mode, stop, time_constant=tau)
        got = station.getValues("Float64", [VR["flow"], VR["total_flow"]], 4)  # the array and a scalar
        np.testing.assert_allclose(got, [*flows, flows.sum()], rtol=1e-13, atol=1e-17)
    assert station.getValues("UInt8", [VR["pumps_on"]]) == [0]  # the emergency stop
    assert station.getValues("UInt64", [VR["steps_taken"]]) == [15]
    assert station.getValues("Float32", [VR["time_constant"]]) == [np.float32(0.3)]
    station.terminate()
    station.freeInstance()


def test_the_slot_reader_picks_array_elements_and_writes_keep_the_other_elements(pump_station_fmu):
    from cosim.fmi.value_slots import ValueSlot

    station = new_instance(pump_station_fmu, "slots", read_model_description(pump_station_fmu))
    nominal_3 = ValueSlot("Float64", VR["nominal_flow"], 3, 2)
    running = ValueSlot("Int32", VR["pumps_running"])
    station.start(0.0, [nominal_3, running], [0.08, 3])  # the third pump's nominal flow doubled
    read = station.slot_reader(
        [
            ValueSlot("Float64", VR["flow"], 3, 2),
            ValueSlot("UInt8", VR["pumps_on"]),
            ValueSlot("Float64", VR["flow"], 3, 0),
        ]
    )
    station.doStep(0.0, 0.2)
    expected = flows_after(np.zeros(3), 3, 0.2, nominal_flow=np.array([0.01, 0.02, 0.08]))
    np.testing.assert_allclose(read(), [expected[2], 3, expected[0]], rtol=1e-13)
    station.freeInstance()


def test_a_failing_step_names_the_fmu_the_call_the_time_and_its_log(pump_station_fmu):
    station = started(pump_station_fmu, "seized")
    station.setValues("Float64", [VR["fail_time"]], [0.25])
    station.doStep(0.0, 0.1)
    station.doStep(0.1, 0.1)
    with pytest.raises(FMUCallError) as caught:
        station.doStep(0.2, 0.1)
    error = caught.value
    assert (error.call, error.status, error.instance) == ("fmi3DoStep", "Error", "seized")
    assert error.time == pytest.approx(0.2) and str(pump_station_fmu) in str(error)
    assert any(m.startswith("[Error]") and "bearing seized" in m for m in error.log_messages)


def test_a_refused_input_carries_the_fmus_own_message(pump_station_fmu):
    station = started(pump_station_fmu)
    with pytest.raises(FMUCallError, match=r"fmi3SetInt32 returned Error.*pumps_running must be 0, 1, 2 or 3"):
        station.setValues("Int32", [VR["pumps_running"]], [7])


def test_fmu_state_restores_the_trajectory(pump_station_fmu):
    station = started(pump_station_fmu)
    station.setValues("Int32", [VR["pumps_running"]], [2])
    for k in range(3):
        station.doStep(k * 0.1, 0.1)
    state = station.getFMUState()
    serialized = station.serializeFMUState(state)
    first = [station.doStep(k * 0.1, 0.1) or station.getValues("Float64", [VR["flow"]], 3) for k in range(3, 6)]
    for restore in (state, station.deserializeFMUState(serialized)):
        station.setFMUState(restore)
        again = [station.doStep(k * 0.1, 0.1) or station.getValues("Float64", [VR["flow"]], 3) for k in range(3, 6)]
        assert again == first
    station.freeFMUState(state)
    station.freeInstance()


STATION = """[[fmu]]
path = "{fmu}"
instance = "station"
parameters = {{ time_constant = 0.3, "nominal_flow[3]" = 0.05 }}

[context]
switching_probability = 0.3
[context.values]
normal = {{ emergency_stop = false }}
stopped = {{ emergency_stop = true }}

[[action]]
name = "pumps"
input = "pumps_running"   # Int32
levels = [0, 1, 2, 3]

[[action]]
name = "mode"
input = "mode"            # Enumeration, by item name
levels = ["eco", "boost"]

[[sensor]]
output = "flow"           # the whole array: one sensor per element
noise = 0.0

[[sensor]]
output = "pumps_on"       # UInt8
noise = 0.0

[window]
samples = 4

[schedule]
prelearning = 8
active = 12
"""


def test_an_fmi3_experiment_follows_the_exact_solution(tmp_path, pump_station_fmu):
    path = tmp_path / "station.toml"
    path.write_text(STATION.format(fmu=pump_station_fmu))
    run_dir = run_experiment(path, [0, 1], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    assert recorded.shape == (2 * 20, 4, 4)  # flow[1], flow[2], flow[3], pumps_on
    tau, nominal = float(np.float32(0.3)), np.array([0.01, 0.02, 0.05])
    for _seed, rows in log.groupby("seed"):
        flows = np.zeros(3)
        for i, row in zip(rows.index, rows.itertuples()):
            running, mode, stop = int(row.action_pumps_value), int(row.action_mode_value), row.context == "stopped"
            for k in range(4):  # the default step, 0.1 s
                flows = flows_after(flows, running, 0.1, mode, stop, time_constant=tau, nominal_flow=nominal)
                np.testing.assert_allclose(recorded[i, k, :3], flows, rtol=1e-12, atol=1e-18)
                assert recorded[i, k, 3] == (0 if stop else running)
    assert set(log["action_mode_value"]) == {ECO, BOOST}
    assert read_summary(run_dir)["failures"] == []
    resolved = (run_dir / "experiment.toml").read_text()
    assert 'output = "flow[3]"' in resolved and 'name = "flow[1]"' in resolved


# an FMI 3.0 station pumping into an FMI 2.0 tank, which reports its level back
MIXED = """[[fmu]]
path = "{station}"
instance = "station"

[[fmu]]
path = "{tank}"
instance = "tank"
parameters = {{ initial_level = 0.3 }}

[[connection]]
from = "station.total_flow"   # Float64 (FMI 3.0) -> Real (FMI 2.0)
to = "tank.inflow"

[[connection]]
from = "tank.level"           # Real (FMI 2.0) -> Float64 (FMI 3.0)
to = "station.suction_level"

[[action]]
name = "pumps"
input = "station.pumps_running"
levels = [0, 2, 3]

[[action]]
name = "valve"
input = "tank.valve_setting"
levels = [1, 3]

[[sensor]]
output = "tank.level"
noise = 0.0

[[sensor]]
output = "station.suction_margin"
noise = 0.0

[[sensor]]
output = "station.flow[2]"
noise = 0.0

[window]
step = 0.05
samples = 5

[schedule]
prelearning = 6
active = 10
"""


def test_an_fmi2_and_an_fmi3_fmu_connected_follow_the_jacobi_coupled_reference(
    tmp_path, pump_station_fmu, drain_tank_fmu
):
    path = tmp_path / "mixed.toml"
    path.write_text(MIXED.format(station=pump_station_fmu, tank=drain_tank_fmu))
    run_dir = run_experiment(path, [3], out=tmp_path / "run")
    log = read_step_log(run_dir)
    recorded = windows(log, run_dir)
    flows, level = np.zeros(3), 0.3
    for i, row in enumerate(log.itertuples()):
        running, valve = int(row.action_pumps_value), int(row.action_valve_value)
        for k in range(5):
            feed, suction = flows.sum(), level  # each FMU sees the other's outputs at t over [t, t + h]
            flows = flows_after(flows, running, 0.05)
            level = level_after(level, feed, True, valve, 0.05)
            np.testing.assert_allclose(recorded[i, k], [level, suction - 0.2, flows[1]], rtol=1e-12, atol=1e-15)
    assert np.diff(recorded[:, :, 0].ravel()).max() > 0  # the draining tank rose: the station fed it


def _bind_station(tmp_path, fmu, edit):
    path = tmp_path / "station.toml"
    path.write_text(edit(STATION.format(fmu=fmu)))
    experiment, _ = load_experiment(path)
    return bind(experiment, path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda t: t.replace('"nominal_flow[3]"', "nominal_flow"),
            r"array of shape \[3\]; name one element.*nominal_flow\[1\]",
        ),
        (
            lambda t: t.replace('"nominal_flow[3]"', '"nominal_flow[4]"'),
            r"not an element of 'nominal_flow'.*shape \[3\]",
        ),
        (
            lambda t: t.replace('levels = ["eco", "boost"]', 'levels = ["eco", "turbo"]'),
            r"items \['eco', 'boost'\]; got the text 'turbo'",
        ),
        (lambda t: t.replace('levels = ["eco", "boost"]', "levels = [1, 3]"), r"Enumeration's items.*; got 3"),
        (
            lambda t: t.replace("levels = [0, 1, 2, 3]", "levels = [0, 1.5]"),
            r"pumps_running: expected a whole number \(Int32\); got 1.5",
        ),
    ],
)
def test_binding_names_the_fmi3_mistake_and_what_would_be_right(tmp_path, pump_station_fmu, edit, message):
    with pytest.raises(ExperimentError, match=message):
        _bind_station(tmp_path, pump_station_fmu, edit)
