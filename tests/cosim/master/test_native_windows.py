"""The master's native window (cosim/master/native_windows.py) against ConnectedSystem's Python path.

Two batches of the same seeds step through the same windows, one with the native loop of
cosim/fmi/batch_stepping.c and one with ``ConnectedSystem.record_window`` seed by seed,
which is the reference: the windows must be equal bit for bit, the same seeds must fail
in the same window with the same error, and each FMU must have been given the same
inputs (its record of what was written, handed back when a window leaves the native path).
"""

from __future__ import annotations

import numpy as np
import pytest
from experiment_files import constant_outputs, failing_tank_experiment, shortened
from repo_paths import REPO

from cosim.fmi import batch_stepping
from cosim.master.prepare import prepare
from cosim.master.scenario import Scenario
from cosim.master.seed_batch import SeedBatch
from cosim.master.seeding import SeedStreams, random_levels

pytestmark = pytest.mark.skipif(not batch_stepping.available(), reason="no C compiler for the native loop")


def windows_of(path, seeds, n_windows, native, shuffled_at=()):
    """Each window's (clean windows, alive mask, failure messages), the batch's FMU time and its
    systems' records of what was written; windows ``shuffled_at`` give the inputs in reverse order."""
    experiment, bindings = prepare(path)
    streams = [SeedStreams.from_seed(seed) for seed in seeds]
    scenario = Scenario(bindings, experiment.context, streams)
    levels = [len(action.levels) for action in bindings.actions]
    batch = SeedBatch(bindings, seeds, separate_processes=False)
    assert batch._native is not None, "this system is one the native path takes"
    if not native:
        batch._native = None
    out = []
    try:
        batch.start(scenario.inputs(bindings, random_levels(streams, levels)))
        for t in range(n_windows):
            scenario.advance()
            assignments = scenario.inputs(bindings, random_levels(streams, levels))
            if t in shuffled_at:
                assignments = [list(reversed(seed_assignments)) for seed_assignments in assignments]
            clean, failed = batch.record_windows(assignments)
            out.append((clean, batch.alive.copy(), {f.seed: str(f.error) for f in failed}))
        if native and batch._native is not None:
            batch._native._hand_back()
        written = [dict(s.system.written) for s in batch.systems]
        return out, [s.system.steps for s in batch.systems], written
    finally:
        batch.close()


def assert_same_runs(native, python):
    (native_windows, native_steps, native_written), (python_windows, python_steps, python_written) = native, python
    for t, (window, reference) in enumerate(zip(native_windows, python_windows)):
        (clean, alive, failed), (clean_ref, alive_ref, failed_ref) = window, reference
        assert np.array_equal(clean, clean_ref, equal_nan=True), f"window {t}"
        assert np.array_equal(alive, alive_ref), f"window {t}"
        assert failed == failed_ref, f"window {t}"
    assert native_steps == python_steps
    assert native_written == python_written


def test_the_beams_static_windows_are_those_of_the_python_path(tmp_path, beam_fmu):
    path = constant_outputs(shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=1, active=1))
    seeds = list(range(6))
    native = windows_of(path, seeds, 60, native=True)
    assert_same_runs(native, windows_of(path, seeds, 60, native=False))
    clean = np.stack([window for window, _, _ in native[0]])
    assert np.isfinite(clean).all() and np.ptp(clean[:, 0], axis=0).max() > 0  # the inputs did change the response


def test_the_frames_windows_read_every_sample_are_those_of_the_python_path(tmp_path, frame_fmu):
    path = shortened(tmp_path, "portal_frame_random.toml", frame_fmu, prelearning=1, active=1)
    seeds = [0, 1, 2]
    assert_same_runs(windows_of(path, seeds, 4, native=True), windows_of(path, seeds, 4, native=False))


def test_failing_seeds_fail_in_the_same_window_with_the_same_error(tmp_path, drain_tank_fmu):
    path = failing_tank_experiment(tmp_path, drain_tank_fmu)
    seeds = list(range(8))
    native = windows_of(path, seeds, 50, native=True)
    assert_same_runs(native, windows_of(path, seeds, 50, native=False))
    _, alive, _ = native[0][-1]
    assert 0 < alive.sum() < len(seeds), "these seeds have both failing and surviving chains"
    errors = " ".join(message for _, _, failed in native[0] for message in failed.values())
    assert "fmi2DoStep returned Error" in errors and "non-finite output" in errors


def test_windows_the_native_path_does_not_take_go_through_the_python_path_with_what_was_written(tmp_path, beam_fmu):
    path = constant_outputs(shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=1, active=1))
    seeds = list(range(4))
    shuffled = (5, 6, 20)  # the same inputs named in another order: not the native path's plan
    native = windows_of(path, seeds, 30, native=True, shuffled_at=shuffled)
    assert_same_runs(native, windows_of(path, seeds, 30, native=False, shuffled_at=shuffled))


def test_real_integer_and_boolean_inputs_reach_the_fmu_as_on_the_python_path(tmp_path, drain_tank_fmu):
    # the foreign example: the valve an Integer input, the pump a Boolean, the supply a Real (the context)
    text = (REPO / "examples" / "foreign" / "drain_tank.toml").read_text()
    path = tmp_path / "drain_tank.toml"
    path.write_text(text.replace('path = "drain_tank.fmu"', f'path = "{drain_tank_fmu}"'))
    seeds = list(range(5))
    native = windows_of(path, seeds, 40, native=True)
    assert_same_runs(native, windows_of(path, seeds, 40, native=False))
    written = {value for record in native[2] for key, value in record.items() if key[1] == "pump_on"}
    assert written == {False, True}  # both of the pump's levels were written
