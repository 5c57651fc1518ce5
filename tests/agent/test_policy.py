"""ActiveInferencePolicy through the seam the master uses: settings, shapes, report, variants, BMR."""

import tomllib

import numpy as np
import pytest
from agent_synthetic_environment import SyntheticContexts
from repo_paths import EXAMPLES

from agent import VARIANTS, ActiveInferencePolicy
from agent.generative_model import GenerativeModel
from agent.settings import SettingsError, parse_settings


def _example_agent(name: str) -> dict:
    """The case study's [agent] section, as its experiment file writes it."""
    return tomllib.loads((EXAMPLES / name).read_text())["agent"]


# the case studies' agents, with a small reservoir and short schedules for speed
BEAM = {
    "encoder": {"reservoir_size": 50},
    "agent": _example_agent("pinball_beam.toml"),
    "schedule": {"prelearning": 60, "active": 40},
}
FRAME = {
    "encoder": {"reservoir_size": 50},
    "agent": _example_agent("portal_frame.toml"),
    "schedule": {"prelearning": 40, "active": 10},
}


def _with(settings, section, **values):
    copy = {k: dict(v) for k, v in settings.items()}
    copy[section].update(values)
    return copy


@pytest.mark.parametrize(
    "section, values, message",
    [
        ("agent", {"context_slots": 0}, "agent.context_slots: Input should be greater than or equal to 1 (got 0)"),
        ("agent", {"context_slots": 3.0}, "agent.context_slots: Input should be a valid integer (got 3.0)"),
        ("agent", {"learning_rate": 1.5}, "agent.learning_rate: Input should be less than or equal to 1 (got 1.5)"),
        ("agent", {"gamma": True}, "agent.gamma: Input should be a valid number (got True)"),
        (
            "agent",
            {"controlled_factors": ["a", "b"]},
            "agent.controlled_factors: expected one name per action factor (1) (got ['a', 'b'])",
        ),
        ("agent", {"controlled_factors": ["context"]}, "agent.controlled_factors: expected names other than"),
        (
            "agent",
            {"identity_observations": ["k_c"]},
            "agent.identity_observations: expected names of controlled factors ['mass_position'] (got ['k_c'])",
        ),
        (
            "agent",
            {"identity_observations": ["mass_position", "mass_position"]},
            "agent.identity_observations: expected distinct names, repeated: ['mass_position']",
        ),
        (
            "agent",
            {"initial_levels": [10]},
            "agent.initial_levels: entry 0 (mass_position) is 10; expected a level index below its 10 levels",
        ),
        ("agent", {"initial_levels": [0, 0]}, "agent.initial_levels: expected one level index per action factor (1)"),
        ("agent", {"initial_context": 3}, "agent.initial_context: expected a slot index below context_slots = 3"),
        (
            "agent",
            {"modality_dependencies": {"signal_norm": ["mass_position", "support"]}},
            "agent.modality_dependencies: signal_norm names ['support']; "
            "expected names of factors ['mass_position', 'context']",
        ),
        (
            "agent",
            {"modality_dependencies": {"signal": ["context"]}},
            "agent.modality_dependencies.signal: unknown key; expected one of: context_cluster, signal_norm",
        ),
        ("agent", {"contxt_slots": 3}, "agent.contxt_slots: unknown key; expected one of: context_slots, "),
        (
            "agent",
            {"preferences": {"signal_norm": {"scale": "high"}}},
            "agent.preferences.signal_norm.scale: Input should be a valid number (got 'high')",
        ),
        (
            "agent",
            {"preferences": {"signal_norm": {"scal": 1.0}}},
            "agent.preferences.signal_norm.scal: unknown key; expected one of: scale, exponent",
        ),
        (
            "agent",
            {"preferences": {"k_c": {"scale": -1.0}}},
            "agent.preferences: ['k_c'] are no modalities; expected keys among ['context_cluster', 'signal_norm']",
        ),
        ("agent", {"parameter_info_gain": "kl"}, "agent.parameter_info_gain: Input should be 'spm' or 'exact'"),
        ("agent", {"action_selection": "softmax"}, "agent.action_selection: Input should be 'sample', 'argmax' or"),
        ("agent", {"action_precision": 0}, "agent.action_precision: Input should be greater than 0 (got 0)"),
        ("encoder", {"spectral_radius": 0}, "encoder.spectral_radius: Input should be greater than 0 (got 0)"),
        (
            "encoder",
            {"lower_percentile": 95},
            "encoder.upper_percentile: expected a percentile above lower_percentile = 95.0 (got 90.0)",
        ),
        (
            "schedule",
            {"model_reduction": {"step": 600, "factor": "position", "remove": 4}},
            "schedule.model_reduction.factor: expected one of the controlled factors ['mass_position'] "
            "(got 'position')",
        ),
        (
            "schedule",
            {"model_reduction": {"step": 600, "factor": "mass_position", "remove": 10}},
            "schedule.model_reduction.remove: expected fewer than the 10 levels of mass_position (got 10)",
        ),
        (
            "schedule",
            {"model_reduction": {"factor": "mass_position", "remove": 4}},
            "schedule.model_reduction.step: missing; this key is required",
        ),
    ],
)
def test_bad_settings_name_the_key_and_what_is_expected(section, values, message):
    with pytest.raises(SettingsError) as error:
        parse_settings(_with(BEAM, section, **values), (10,))
    assert message in str(error.value)


def test_every_problem_is_one_line_naming_its_key():
    settings = _with(BEAM, "agent", context_slots=0, learning_rate=-1.0)
    settings["encoder"]["density"] = 2.0
    with pytest.raises(SettingsError) as error:
        parse_settings(settings, (10,))
    lines = str(error.value).splitlines()
    assert [line.split(":")[0] for line in lines] == ["encoder.density", "agent.context_slots", "agent.learning_rate"]


def test_settings_are_frozen():
    parsed = parse_settings(BEAM, (10,))
    with pytest.raises(ValueError, match="frozen"):
        parsed.agent.gamma = 1.0


def test_defaults_are_the_papers_common_hyperparameters():
    parsed = parse_settings({}, (10,))
    e, a = parsed.encoder, parsed.agent
    assert (e.reservoir_size, e.spectral_radius, e.density, e.signal_levels) == (400, 0.9, 0.1, 6)
    assert (a.learning_rate, a.prior_noise_variance, a.gamma, a.context_persistence) == (0.6, 5e-4, 16.0, 0.9)
    assert parsed.schedule.model_reduction is None


def test_frame_model_follows_supplementary_a():
    parsed = parse_settings(FRAME, (5, 5))
    model = GenerativeModel.from_settings(parsed.agent, (5, 5), 6)
    assert [f.name for f in model.factors] == ["k_c", "k_b", "context"]
    assert [m.name for m in model.modalities] == ["context_cluster", "signal_norm", "k_c", "k_b"]
    C = model.preferences()
    i = np.arange(6)
    np.testing.assert_allclose(np.exp(C[1]), np.exp(-(i**1.3)) / np.exp(-(i**1.3)).sum())
    j = np.arange(5)
    np.testing.assert_allclose(np.exp(C[2]), np.exp(-(j**0.6)) / np.exp(-(j**0.6)).sum())
    np.testing.assert_allclose(C[0], np.log(1 / 3))  # no preference over clusters
    D = model.initial_beliefs()
    assert D[0].argmax() == 2 and D[0][2] == pytest.approx(1.0) and D[2][0] == pytest.approx(1.0)
    B = model.transition_model()
    np.testing.assert_allclose(B[2][:, :, 0], [[0.9, 0.05, 0.05], [0.05, 0.9, 0.05], [0.05, 0.05, 0.9]])
    A = model.observation_model([0, 1])
    assert A[1].shape == (2, 6, 5, 5, 3)
    np.testing.assert_allclose(A[1].sum(axis=1), 1.0)
    # flat plus N(0, 5e-4), renormalised: each column loses its mean deviation, so the
    # entries spread with variance 5e-4 (1 - 1/6)
    assert np.std(A[1] - 1 / 6) == pytest.approx(np.sqrt(5e-4 * 5 / 6), rel=0.1)
    np.testing.assert_array_equal(A[2][0], np.eye(5))


def _beam_policy(variant="aif", seeds=(0, 1), settings=BEAM):
    world = SyntheticContexts(list(seeds))
    windows, actions, _ = world.prelearning(60)
    # the beam's 10 positions: reuse the world's 4 gains cyclically
    policy = ActiveInferencePolicy((10,), 3, 10, settings, variant, list(seeds))
    policy.prelearn(windows, actions)
    return policy, world


def _drive(policy, world, steps):
    action = policy.initial_actions()
    reports, applied = [], []
    for _ in range(steps):
        window = world.step(action[:, 0] % 4)
        applied.append(action.copy())
        action, report = policy.act(window, action)
        reports.append(report)
    return np.stack(applied, 1), reports, action


@pytest.mark.slow
def test_beam_policy_reports_every_documented_key():
    policy, world = _beam_policy()
    applied, reports, last = _drive(policy, world, 3)
    assert policy.initial_actions().tolist() == [[0], [0]]
    assert last.shape == (2, 1) and last.dtype == np.int64 and last.min() >= 0 and last.max() < 10
    report = reports[-1]
    shapes = {k: v.shape for k, v in report.items()}
    for key in (
        "obs_context_cluster",
        "obs_signal_norm",
        "signal_energy",
        "chosen_efe",
        "chosen_efe_utility",
        "chosen_efe_state_info_gain",
        "chosen_efe_parameter_info_gain",
        "a_entropy_context_cluster",
        "a_entropy_signal_norm",
    ):
        assert shapes[key] == (2,)
    for key in (
        "belief_mass_position",
        "action_posterior_mass_position",
        "efe",
        "efe_utility",
        "efe_state_info_gain",
        "efe_parameter_info_gain",
    ):
        assert shapes[key] == (2, 10)
    assert shapes["belief_context"] == (2, 3)
    assert set(report["obs_signal_norm"]) <= set(range(1, 7))
    np.testing.assert_allclose(report["belief_context"].sum(1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(report["action_posterior_mass_position"].sum(1), 1.0, rtol=1e-5)
    # G = -(utility + state gain + parameter gain) for the aif agent
    np.testing.assert_allclose(
        report["efe"],
        -(report["efe_utility"] + report["efe_state_info_gain"] + report["efe_parameter_info_gain"]),
        rtol=1e-6,
    )
    # the position belief follows the deterministic B: certain of the action just applied
    assert np.all(report["belief_mass_position"][np.arange(2), applied[:, -1, 0]] > 0.99)
    snapshot = policy.snapshot()
    assert snapshot["A_signal_norm"].shape == (2, 6, 10, 3)
    assert_template_describes(policy.report_template(), report)


def assert_template_describes(template, report):
    """The report template: the report's keys in its order, each array's shape and dtype."""
    assert list(template) == list(report)
    for key, value in report.items():
        assert (template[key].shape, template[key].dtype) == (value.shape, value.dtype), key


@pytest.mark.slow
def test_frame_policy_with_two_factors_and_identity_observations():
    rng = np.random.default_rng(0)
    seeds = [3, 4]
    policy = ActiveInferencePolicy((5, 5), 3, 100, FRAME, "aif", seeds)
    prelearning_actions = rng.integers(0, 5, (40, 2, 2))
    prelearning = rng.standard_normal((40, 2, 100, 3)) * (1 + prelearning_actions.sum(-1))[..., None, None]
    policy.prelearn(prelearning, prelearning_actions)
    action = policy.initial_actions()
    assert action.tolist() == [[2, 2], [2, 2]]
    for _ in range(3):
        window = rng.standard_normal((2, 100, 3)) * (1 + action.sum(-1))[:, None, None]
        previous = action
        action, report = policy.act(window, action)
    assert action.shape == (2, 2)
    np.testing.assert_array_equal(report["obs_k_c"], previous[:, 0])
    np.testing.assert_array_equal(report["obs_k_b"], previous[:, 1])
    assert report["efe"].shape == (2, 25)
    assert report["belief_k_c"].shape == report["action_posterior_k_b"].shape == (2, 5)
    assert "a_entropy_k_c" not in report  # identity observations are not learned
    assert_template_describes(policy.report_template(), report)


@pytest.mark.slow
def test_utility_only_does_not_learn_and_random_learning_ignores_its_posterior():
    policy, world = _beam_policy("utility_only")
    before = policy.snapshot()["A_signal_norm"]
    _drive(policy, world, 5)
    np.testing.assert_allclose(policy.snapshot()["A_signal_norm"], before, rtol=1e-6)
    policy, world = _beam_policy("random_learning", seeds=tuple(range(8)))
    before = policy.snapshot()["A_signal_norm"]
    applied, _, _ = _drive(policy, world, 25)
    counts = np.bincount(applied.ravel(), minlength=10)
    # 200 uniform draws over 10 levels: every level appears (P(miss one) < 1e-8)
    assert counts.min() > 0
    assert not np.allclose(policy.snapshot()["A_signal_norm"], before)


@pytest.mark.slow
def test_a_batch_behaves_as_its_seeds_run_alone():
    batched, world = _beam_policy(seeds=(5, 9))
    applied_batched, reports_batched, _ = _drive(batched, world, 6)
    for row, seed in enumerate((5, 9)):
        alone, world_alone = _beam_policy(seeds=(seed,))
        applied_alone, reports_alone, _ = _drive(alone, world_alone, 6)
        np.testing.assert_array_equal(applied_alone[0], applied_batched[row])
        for r_alone, r_batched in zip(reports_alone, reports_batched):
            assert r_alone["obs_context_cluster"][0] == r_batched["obs_context_cluster"][row]
            np.testing.assert_allclose(r_alone["belief_context"][0], r_batched["belief_context"][row], atol=1e-5)


@pytest.mark.slow
def test_model_reduction_prunes_levels_and_keeps_original_indices():
    settings = _with(BEAM, "schedule", model_reduction={"step": 30, "factor": "mass_position", "remove": 4})
    policy, world = _beam_policy("aif", seeds=(0, 1, 2), settings=settings)
    applied, reports, _ = _drive(policy, world, 45)
    retained = policy.snapshot()["retained_mass_position"]
    assert retained.shape == (3, 6)
    for b in range(3):
        before = np.bincount(applied[b, :30, 0], minlength=10)
        removed = sorted(set(range(10)) - set(retained[b]))
        # the evidence favours keeping the positions the agent occupied most
        assert before[removed].max() <= before[retained[b]].min()
        # after the reduction only kept levels are applied, in the original numbering
        assert set(applied[b, 31:, 0]) <= set(retained[b])
        late = reports[-1]
        assert np.isnan(late["efe"][b, removed]).all() and np.isfinite(late["efe"][b, retained[b]]).all()
        np.testing.assert_allclose(late["action_posterior_mass_position"][b, removed], 0.0)
    assert policy.snapshot()["A_signal_norm"].shape == (3, 6, 10, 3)  # NaN columns for removed levels


def test_unknown_variant_is_refused():
    with pytest.raises(ValueError, match="expected one of"):
        ActiveInferencePolicy((10,), 3, 10, BEAM, "greedy", [0])
    assert VARIANTS == ("aif", "utility_learning", "random_learning", "utility_only")


@pytest.mark.slow
def test_the_window_pipeline_compiles_once_per_shape():
    from agent.window_pipeline import window_step

    policy, world = _beam_policy(seeds=(11, 12, 13, 14))
    before = window_step._cache_size()
    _drive(policy, world, 8)
    # eight windows, one compilation at most (none if another test compiled this shape already)
    assert window_step._cache_size() <= before + 1


def test_importing_the_package_loads_no_heavy_library():
    import subprocess
    import sys

    code = "import agent, sys; print(sorted(m for m in ('jax', 'pymdp', 'sklearn', 'scipy') if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"
