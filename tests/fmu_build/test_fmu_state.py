"""fmi2GetFMUstate/SetFMUstate and Serialize/DeSerialize reproduce a trajectory bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from fmu_slave import open_fmu


def _frame_steps(fmu, rom, t0, count, k_c=0.9, q_R=2943.0):
    names = [c.name for c in rom.outputs]
    fmu.set(k_c=k_c, q_R=q_R)
    t, outputs = t0, []
    for k in range(count):
        step = 0.01 if k % 2 else 0.02
        fmu.slave.doStep(t, step)
        t += step
        outputs.append(fmu.get(names))
    return np.array(outputs), t


@pytest.fixture(params=["synthetic", "project"])
def frame(request):
    if request.param == "synthetic":
        return request.getfixturevalue("synthetic_frame")
    return request.getfixturevalue("frame_rom"), request.getfixturevalue("frame_fmu")


def test_set_fmu_state_replays_a_frame_trajectory_bit_for_bit(frame, tmp_path):
    rom, path = frame
    fmu = open_fmu(path, tmp_path, q_L=981.0)
    _frame_steps(fmu, rom, 0.0, 17, k_c=1.2)  # leave the rest state
    state = fmu.slave.getFMUstate()
    first, t_end = _frame_steps(fmu, rom, _time_after(17), 40)
    # a different input history in between, which the restore must undo
    _frame_steps(fmu, rom, t_end, 5, k_c=0.7, q_R=0.0)
    fmu.slave.setFMUstate(state)
    again, _ = _frame_steps(fmu, rom, _time_after(17), 40)
    fmu.slave.freeFMUstate(state)
    assert np.any(first != 0)
    assert np.array_equal(first.view(np.uint64), again.view(np.uint64))


def _time_after(count):
    """Time after ``count`` steps of _frame_steps' pattern (0.02, 0.01, 0.02, ...), summed as the master does."""
    t = 0.0
    for k in range(count):
        t += 0.01 if k % 2 else 0.02
    return t


def test_serialized_state_continues_bit_for_bit_in_another_instance(frame, tmp_path):
    rom, path = frame
    fmu = open_fmu(path, tmp_path / "a", q_D=981.0)
    _frame_steps(fmu, rom, 0.0, 9)
    state = fmu.slave.getFMUstate()
    serialized = fmu.slave.serializeFMUstate(state)
    fmu.slave.freeFMUstate(state)
    first, _ = _frame_steps(fmu, rom, _time_after(9), 30)

    other = open_fmu(path, tmp_path / "b")  # fresh instance, other inputs
    restored = other.slave.deSerializeFMUstate(serialized)
    other.slave.setFMUstate(restored)
    other.slave.freeFMUstate(restored)
    again, _ = _frame_steps(other, rom, _time_after(9), 30)
    assert np.array_equal(first.view(np.uint64), again.view(np.uint64))


def test_beam_state_restores_inputs_and_parameters(synthetic_beam, tmp_path):
    rom, path = synthetic_beam
    names = [c.name for c in rom.outputs]
    fmu = open_fmu(path, tmp_path, support=2, mass_position=0.2, mass=1.5)
    before = fmu.get(names)
    state = fmu.slave.getFMUstate()
    fmu.set(support=0, mass_position=0.9, mass=1.0)
    assert fmu.get(names) != before
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(fmu.slave.serializeFMUstate(state)))
    assert fmu.slave.getInteger([fmu.vr["support"]]) == [2]
    assert fmu.get(["mass_position", "mass"]) == [0.2, 1.5]
    assert fmu.get(names) == before


def test_a_stored_state_recovers_from_the_error_state(synthetic_frame, tmp_path):
    rom, path = synthetic_frame
    fmu = open_fmu(path, tmp_path, q_L=981.0)
    state = fmu.slave.getFMUstate()
    reference, _ = _frame_steps(fmu, rom, 0.0, 10)
    fmu.slave.setFMUstate(state)
    with pytest.raises(Exception):
        fmu.set(k_c=5.0)  # out of range: error state
    with pytest.raises(Exception):
        fmu.slave.doStep(0.0, 0.01)  # nothing steps in the error state
    fmu.slave.setFMUstate(state)  # the FMI 2.0 way out of fmi2Error
    again, _ = _frame_steps(fmu, rom, 0.0, 10)
    assert np.array_equal(reference.view(np.uint64), again.view(np.uint64))


def test_deserialize_rejects_a_state_of_another_fmu(synthetic_beam, synthetic_frame, tmp_path):
    beam = open_fmu(synthetic_beam[1], tmp_path / "beam")
    frame = open_fmu(synthetic_frame[1], tmp_path / "frame")
    serialized = beam.slave.serializeFMUstate(beam.slave.getFMUstate())
    with pytest.raises(Exception):
        frame.slave.deSerializeFMUstate(serialized)
    assert any("GUID" in message for _, message in frame.messages)
