"""``[window] constant_outputs``: a static FMU stepped once and read once per window.

The beam's windows read once must be those read sample by sample (and the ROM's static
response, fmu_build/rom.py); the FMI calls are counted through the call watch; an FMU
whose outputs move within a window, and connected FMUs, are refused with what to change.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pandas as pd
import pytest
from experiment_files import CASCADE, beam_response, constant_outputs, shortened

from cosim.experiment.schema import ExperimentError
from cosim.master.connected_system import ConnectedSystem
from cosim.master.prepare import prepare
from cosim.master.run import run_experiment
from cosim.study.results import read_step_log


class CountingWatch:
    def __init__(self):
        self.calls = Counter()

    def started(self, call: str, time: float) -> None:
        self.calls[call] += 1

    def finished(self) -> None:
        pass


def test_the_beam_read_once_per_window_logs_what_reading_every_sample_logs(tmp_path, beam_fmu):
    path = shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=15, active=15)
    every_sample = read_step_log(run_experiment(path, [0, 3], out=tmp_path / "every"))
    read_once = read_step_log(run_experiment(constant_outputs(path), [0, 3], out=tmp_path / "once"))
    assert len(read_once) == 2 * 30
    pd.testing.assert_frame_equal(read_once, every_sample)  # noise included: drawn per sample as before


def test_a_static_window_is_one_step_and_one_read_after_the_first(tmp_path, beam_fmu, beam_rom):
    path = constant_outputs(shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=1, active=1))
    _, bindings = prepare(path)
    watch = CountingWatch()
    system = ConnectedSystem(bindings, "seed0", [watch])
    reference = ConnectedSystem(dataclasses.replace(bindings, constant_outputs=False), "seed1")
    mass, support = bindings.actions[0], bindings.contexts
    inputs = [(3, 0), (7, 0), (7, 2), (0, 1)]  # (mass level, support) per window
    first = [(mass.input, mass.levels[inputs[0][0]]), *support[inputs[0][1]].assignments]
    system.start(first)
    reference.start(first)
    before = Counter(watch.calls)
    for level, context in inputs:
        assignments = [(mass.input, mass.levels[level]), *support[context].assignments]
        window = system.record_window(assignments)
        np.testing.assert_array_equal(window, reference.record_window(assignments))
        expected = beam_response(beam_rom, context, mass.levels[level])
        np.testing.assert_allclose(window, np.broadcast_to(expected, (10, 3)), rtol=1e-9, atol=1e-15)
    calls = watch.calls - before
    # the first window sample by sample (10 steps, 10 reads), then one of each per window
    assert calls["fmi2DoStep"] == 10 + 3 and calls["fmi2GetReal"] == 10 + 3
    assert system.state.steps == reference.state.steps == 40
    system.close()
    reference.close()


TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"
parameters = {{ initial_level = 0.2 }}

[[action]]
name = "valve"
input = "valve_setting"
levels = [1, 2, 3]   # open: the tank drains within every window

[[sensor]]
output = "level"
noise = 0.0

[window]
samples = 5

[schedule]
prelearning = 3
active = 3
"""


def test_outputs_that_move_within_the_first_window_are_refused_naming_the_output(tmp_path, drain_tank_fmu):
    path = tmp_path / "tank.toml"
    path.write_text(TANK.format(fmu=drain_tank_fmu))
    with pytest.raises(ExperimentError, match=r"constant_outputs is true, but tank\.level \(seed0\) changed") as error:
        run_experiment(constant_outputs(path), [0], policy="random", out=tmp_path / "run")
    assert "set constant_outputs = false" in str(error.value)


def test_constant_outputs_of_connected_fmus_are_refused_when_the_file_is_read(tmp_path, drain_tank_fmu):
    path = tmp_path / "cascade.toml"
    path.write_text(CASCADE.format(fmu=drain_tank_fmu))
    with pytest.raises(ExperimentError, match=r"window\.constant_outputs: the experiment connects FMUs"):
        prepare(constant_outputs(path))
