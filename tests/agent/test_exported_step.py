"""The window pipeline read back from disk (agent/exported_step.py) acts as the traced one, bit for bit.

The reference is the same agent with the exported pipelines switched off
(``COGMECH_EXPORT_CACHE=0``): ``window_pipeline.window_step`` traced and jitted as before,
itself held to the encoder's pieces and the AIF step by tests/agent/test_window_pipeline.py.
"""

import numpy as np
import pytest
from agent_synthetic_environment import SyntheticContexts

from agent import ActiveInferencePolicy, exported_step
from agent.signal_norm import signal_energy

SETTINGS = {
    "encoder": {"reservoir_size": 60},
    "agent": {"controlled_factors": ["mass_position"], "preferences": {"signal_norm": {"scale": 1.0}}},
}
WINDOWS = 15


def _run(seeds, settings=SETTINGS):
    """The actions and reports of WINDOWS active windows after 50 pre-learning windows."""
    world = SyntheticContexts(seeds)
    windows, actions, _ = world.prelearning(50)
    policy = ActiveInferencePolicy((4,), 3, 10, settings, "aif", seeds)
    policy.prelearn(windows, actions)
    action, steps = policy.initial_actions(), []
    for _ in range(WINDOWS):
        action, report = policy.act(world.step(action[:, 0]), action)
        steps.append((action, report))
    return steps


def _assert_same(steps, reference):
    for (action, report), (action_ref, report_ref) in zip(steps, reference, strict=True):
        np.testing.assert_array_equal(action, action_ref)
        assert report.keys() == report_ref.keys()
        for key in report:
            np.testing.assert_array_equal(report[key], report_ref[key], err_msg=key)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COGMECH_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("COGMECH_EXPORT_CACHE", raising=False)
    if not exported_step.available():
        pytest.skip("exported pipelines unavailable (flatbuffers missing)")
    return tmp_path / "pipelines"


def test_the_exported_pipeline_written_then_read_back_acts_as_the_traced_one(cache, monkeypatch):
    written = _run([3, 4])  # exports and writes the module
    files = sorted(cache.glob("window_step-*.jaxexport"))
    assert len(files) == 1 and files[0].stat().st_size > 1000
    read_back = _run([3, 4])  # a second agent: reads it
    assert sorted(cache.glob("window_step-*.jaxexport")) == files
    monkeypatch.setenv("COGMECH_EXPORT_CACHE", "0")
    traced = _run([3, 4])
    _assert_same(written, traced)
    _assert_same(read_back, traced)


@pytest.mark.slow
def test_another_batch_or_setting_is_another_module(cache):
    _run([3, 4])
    _run([3, 4, 5])  # another batch shape
    _run([3, 4], {**SETTINGS, "agent": {**SETTINGS["agent"], "action_selection": "argmax"}})
    assert len(list(cache.glob("window_step-*.jaxexport"))) == 3


@pytest.mark.slow
def test_a_file_that_does_not_read_back_is_replaced(cache, monkeypatch):
    _run([6, 7])
    (path,) = cache.glob("window_step-*.jaxexport")
    path.write_bytes(b"half a file")
    again = _run([6, 7])
    assert path.stat().st_size > 1000
    monkeypatch.setenv("COGMECH_EXPORT_CACHE", "0")
    _assert_same(again, _run([6, 7]))


def test_switched_off_nothing_is_written(cache, monkeypatch):
    monkeypatch.setenv("COGMECH_EXPORT_CACHE", "0")
    _run([8, 9])
    assert not cache.exists() or not list(cache.iterdir())


def test_another_agent_of_the_same_shapes_is_not_served_the_first_ones_arrays(cache):
    """WindowStep keeps the flattened agent, encoder and level map between windows: a call
    with another agent of the same shapes (another seeds' reservoirs and counts) must use
    that agent's arrays, not the kept ones."""
    import jax

    world = SyntheticContexts([3, 4])
    windows, actions, _ = world.prelearning(50)
    first = ActiveInferencePolicy((4,), 3, 10, SETTINGS, "aif", [3, 4])
    second = ActiveInferencePolicy((4,), 3, 10, SETTINGS, "aif", [5, 6])
    first.prelearn(windows, actions)
    second.prelearn(windows, actions)
    window, action = world.step(np.zeros(2, int)), first.initial_actions()
    inputs = first._inputs(window, signal_energy(window), action, action)
    first.act(window, action)  # the first agent's arrays are now the kept ones

    def step(policy, window_step):
        carry, outputs = window_step(policy._carry, policy._agent, policy._encoder, policy._level_map, inputs)
        return jax.tree_util.tree_leaves((carry, outputs))

    served = step(second, first._window_step)
    own = step(second, exported_step.WindowStep(second._config))
    first_own = step(first, exported_step.WindowStep(first._config))
    for a, b in zip(served, own, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert any(not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(served, first_own, strict=True))


def test_the_module_is_compiled_once_from_the_first_window_on(cache):
    """jit keys its compilations on whether the arguments are committed to a device as well as
    on their shapes: the policy's first carry (built from host arrays) must be committed as the
    step's outputs are, or the second window compiles the module again (0.13 s a run)."""
    _run([3, 4])  # writes the module: the next policy reads it back
    world = SyntheticContexts([3, 4])
    windows, actions, _ = world.prelearning(50)
    policy = ActiveInferencePolicy((4,), 3, 10, SETTINGS, "aif", [3, 4])
    policy.prelearn(windows, actions)
    action = policy.initial_actions()
    for _ in range(3):
        action, _ = policy.act(world.step(action[:, 0]), action)
    (call,) = policy._window_step._calls.values()
    assert call is not None and call._cache_size() == 1
