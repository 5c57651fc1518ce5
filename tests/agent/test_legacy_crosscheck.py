"""One agent, one step: the jitted pymdp 1.x step against pymdp.legacy (numpy).

Tolerances: 1.x runs in float32, legacy in float64, so 1e-4 absolute on beliefs and
EFE terms, 1e-5 relative on the Dirichlet counts.

Novelty (parameter information gain) is where pymdp 1.x and legacy differ by design:
- pymdp 1.x (agent.parameter_info_gain = "exact"): the exact expected information gain,
  sum_{o,s} q(o) q(s) [ln a0_s - ln a_os + psi(a_os + 1) - psi(a0_s + 1)], which is
  KL[Dir(a_s + e_o) || Dir(a_s)] for one more count of outcome o in column s
  (Da Costa et al. 2020, eq. D.15);
- pymdp.legacy (and this project's default, "spm"): SPM's approximation
  sum_{o,s} q(o) q(s) [1/a_os - 1/a0_s].
Each is checked against its own formula written out here with scipy; everything else
(beliefs, utility, state information gain, policy posterior, the A update) must agree.

Action selection (agent/action_selection.py) is pymdp.legacy's control.sample_action:
the distribution each factor's action is drawn from, softmax(alpha ln p(u)), is compared
with legacy's for given q(pi) to 1e-6 (float32 against float64, alpha = 16).
"""

import itertools

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import pytest
from pymdp import control as pymdp_control
from pymdp.legacy import control as legacy_control
from pymdp.legacy import utils as legacy_utils
from pymdp.legacy.agent import Agent as LegacyAgent
from scipy.special import digamma, gammaln

from agent.action_selection import action_distribution, select_action
from agent.aif_step import build_agent, efe_terms, step
from agent.generative_model import GenerativeModel
from agent.settings import parse_settings
from agent.variants import variant

# DOLFINx solves, or many jitted agent steps: left out of make test-fast
pytestmark = pytest.mark.slow

OBSERVATION = [2, 4]  # cluster 2, signal level 5
LEARNING_RATE = 0.6


@pytest.fixture(scope="module")
def model_arrays():
    settings = parse_settings({"agent": {"context_slots": 3, "preferences": {"signal_norm": {}}}}, (4,))
    model = GenerativeModel.from_settings(settings.agent, (4,), 6)
    A = model.observation_model([7])
    arrays = {
        "A": A,
        "pA": model.observation_prior(A),
        "B": [b[None] for b in model.transition_model()],
        "C": [c[None] for c in model.preferences()],
        "D": [d[None] for d in model.initial_beliefs()],
    }
    # a non-trivial pA, as after some learning, so that novelty is not the same everywhere
    rng = np.random.default_rng(1)
    arrays["pA"] = [p + rng.uniform(0, 3, p.shape) for p in arrays["pA"]]
    arrays["A"] = [p / p.sum(1, keepdims=True) for p in arrays["pA"]]
    return model, arrays


def _jax_step(model, arrays, name, exact_novelty=False, D=None, iterations=16, inference_tolerance=0.0):
    """One step of the jitted agent from ``D`` (the model's by default), 16 fixed iterations unless told."""
    D = arrays["D"] if D is None else D
    agent = build_agent(
        arrays["A"],
        arrays["pA"],
        arrays["B"],
        arrays["C"],
        D,
        model.A_dependencies,
        variant(name),
        16.0,
        iterations,
        1,
        action_precision=16.0,
    )
    result = step(
        agent,
        [jnp.asarray(d) for d in D],
        jnp.zeros((1, 2), int),
        jnp.asarray(True),
        [jnp.asarray([o]) for o in OBSERVATION],
        [jnp.ones((1, n)) for n in model.num_states],
        jr.PRNGKey(0)[None],
        jnp.asarray(LEARNING_RATE),
        jnp.asarray(1.0),
        variant=variant(name),
        exact_novelty=exact_novelty,
        action_selection="sample",
        inference_tolerance=inference_tolerance,
    )
    return agent, result


def _legacy(model, arrays, use_states_info_gain=True, use_param_info_gain=False):
    def first(xs):
        return legacy_utils.obj_array_from_list([np.asarray(x[0], dtype=float) for x in xs])

    legacy = LegacyAgent(
        A=first(arrays["A"]),
        B=first(arrays["B"]),
        C=first(arrays["C"]),
        D=first(arrays["D"]),
        pA=first(arrays["pA"]),
        A_factor_list=model.A_dependencies,
        gamma=16.0,
        use_utility=True,
        use_states_info_gain=use_states_info_gain,
        use_param_info_gain=use_param_info_gain,
        lr_pA=LEARNING_RATE,
        inference_algo="VANILLA",
        inference_params={"num_iter": 16, "dF": 1.0, "dF_tol": 0.0, "compute_vfe": True},
    )
    qs = legacy.infer_states(OBSERVATION)
    q_pi, neg_efe = legacy.infer_policies()
    return legacy, qs, q_pi, neg_efe


def test_beliefs_agree(model_arrays):
    model, arrays = model_arrays
    _, result = _jax_step(model, arrays, "aif")
    _, qs, _, _ = _legacy(model, arrays)
    for f in range(len(model.factors)):
        np.testing.assert_allclose(np.asarray(result.qs[f][0]), qs[f], atol=1e-4)


def test_utility_and_state_information_gain_agree(model_arrays):
    model, arrays = model_arrays
    _, result = _jax_step(model, arrays, "aif")
    _, _, _, legacy_neg_efe = _legacy(model, arrays, use_param_info_gain=False)
    ours = np.asarray(result.utility[0] + result.state_info_gain[0])
    np.testing.assert_allclose(ours, legacy_neg_efe, atol=1e-4)
    _, _, legacy_q_pi, legacy_utility = _legacy(model, arrays, use_states_info_gain=False)
    np.testing.assert_allclose(np.asarray(result.utility[0]), legacy_utility, atol=1e-4)
    # the utility-only agents' policy posterior is legacy's softmax(16 * utility)
    _, utility_result = _jax_step(model, arrays, "utility_learning")
    np.testing.assert_allclose(np.asarray(utility_result.q_pi[0]), legacy_q_pi, atol=1e-4)


def _columns(model, qs):
    """Every joint state of the modality's factors with its mean-field probability."""
    for states in itertools.product(*[range(n) for n in model.num_states]):
        yield states, np.prod([qs[f][s] for f, s in enumerate(states)])


def _predicted(model, arrays, qs_next):
    """q(o) per modality under the predicted states (all modalities depend on all factors here)."""
    return [
        sum(p * arrays["A"][m][0][(slice(None),) + s] for s, p in _columns(model, qs_next))
        for m in range(len(model.modalities))
    ]


def _dirichlet_kl(a_new, a_old):
    """KL[Dir(a_new) || Dir(a_old)], written out."""
    return (
        gammaln(a_new.sum())
        - gammaln(a_new).sum()
        - gammaln(a_old.sum())
        + gammaln(a_old).sum()
        + ((a_new - a_old) * (digamma(a_new) - digamma(a_new.sum()))).sum()
    )


def test_novelty_is_the_exact_dirichlet_information_gain_in_pymdp_and_spm_approximation_in_legacy(model_arrays):
    model, arrays = model_arrays
    _, result = _jax_step(model, arrays, "aif", exact_novelty=True)
    _, _, _, without = _legacy(model, arrays, use_param_info_gain=False)
    _, _, _, with_novelty = _legacy(model, arrays, use_param_info_gain=True)
    legacy_novelty = with_novelty - without
    qs = [np.asarray(q[0], dtype=float) for q in result.qs]
    for policy in range(4):
        qs_next = [np.eye(4)[policy], arrays["B"][1][0][:, :, 0] @ qs[1]]
        qo = _predicted(model, arrays, qs_next)
        exact = approximate = 0.0
        for m in range(len(model.modalities)):
            pa = arrays["pA"][m][0]
            for s, p in _columns(model, qs_next):
                column = pa[(slice(None),) + s]
                for o in range(column.size):
                    exact += qo[m][o] * p * _dirichlet_kl(column + np.eye(column.size)[o], column)
                    approximate += qo[m][o] * p * (1 / column[o] - 1 / column.sum())
        assert float(result.parameter_info_gain[0, policy]) == pytest.approx(exact, abs=1e-4)
        assert legacy_novelty[policy] == pytest.approx(approximate, abs=1e-6)


def test_dirichlet_update_of_A_agrees(model_arrays):
    model, arrays = model_arrays
    _, result = _jax_step(model, arrays, "aif")
    legacy, _, _, _ = _legacy(model, arrays)
    legacy.update_A(OBSERVATION)
    for m in range(len(model.modalities)):
        np.testing.assert_allclose(np.asarray(result.agent.pA[m][0]), legacy.pA[m], rtol=1e-5)
        np.testing.assert_allclose(np.asarray(result.agent.A[m][0]), legacy.A[m], atol=1e-5)


def test_the_split_terms_add_up_to_pymdp_agents_own_efe(model_arrays):
    # pymdp 1.x's Agent computes the exact novelty
    model, arrays = model_arrays
    agent, result = _jax_step(model, arrays, "aif", exact_novelty=True)
    q_pi, neg_efe = agent.infer_policies([q[:, None] for q in result.qs])
    utility, state_gain, parameter_gain = efe_terms(agent, result.qs, exact_novelty=True)
    np.testing.assert_allclose(np.asarray(utility + state_gain + parameter_gain), np.asarray(neg_efe), atol=1e-5)
    np.testing.assert_allclose(np.asarray(result.q_pi), np.asarray(q_pi), atol=1e-6)


def test_the_split_terms_add_up_to_pymdp_agents_own_efe_for_the_frame():
    # two controlled factors, identity observations, 25 policies
    settings = parse_settings(
        {
            "agent": {
                "controlled_factors": ["k_c", "k_b"],
                "initial_levels": [2, 2],
                "identity_observations": ["k_c", "k_b"],
                "preferences": {
                    "signal_norm": {"scale": -1.0, "exponent": 1.3},
                    "k_c": {"scale": -1.0, "exponent": 0.6},
                },
            }
        },
        (5, 5),
    )
    model = GenerativeModel.from_settings(settings.agent, (5, 5), 6)
    A = model.observation_model([0, 1])
    pA = [p + np.random.default_rng(2).uniform(0, 2, p.shape) * m.learned for p, m in zip(A, model.modalities)]
    A = [p / p.sum(1, keepdims=True) for p in pA]

    def batch(xs):
        return [np.broadcast_to(x, (2,) + x.shape).copy() for x in xs]

    agent = build_agent(
        A,
        pA,
        batch(model.transition_model()),
        batch(model.preferences()),
        batch(model.initial_beliefs()),
        model.A_dependencies,
        variant("aif"),
        16.0,
        16,
        2,
        action_precision=16.0,
    )
    qs = [
        q[:, -1]
        for q in agent.infer_states(
            [jnp.asarray([1, 0]), jnp.asarray([3, 5]), jnp.asarray([2, 2]), jnp.asarray([2, 2])], agent.D
        )
    ]
    _q_pi, neg_efe = agent.infer_policies([q[:, None] for q in qs])
    utility, state_gain, parameter_gain = efe_terms(agent, qs, exact_novelty=True)
    assert neg_efe.shape == (2, 25)
    np.testing.assert_allclose(np.asarray(utility + state_gain + parameter_gain), np.asarray(neg_efe), atol=1e-5)


def test_a_second_step_from_the_empirical_prior_agrees(model_arrays):
    # after moving to level 3, the prior is B[u = 3] applied to the first posterior
    model, arrays = model_arrays
    _agent, first = _jax_step(model, arrays, "aif")
    second = step(
        first.agent,
        first.qs,
        jnp.asarray([[3, 0]]),
        jnp.asarray(False),
        [jnp.asarray([0]), jnp.asarray([1])],
        first.pD,
        jr.PRNGKey(1)[None],
        jnp.asarray(LEARNING_RATE),
        jnp.asarray(1.0),
        variant=variant("aif"),
        exact_novelty=False,
        action_selection="sample",
    )
    legacy, _, _, _ = _legacy(model, arrays)
    legacy.update_A(OBSERVATION)
    legacy.action = np.array([3.0, 0.0])
    qs = legacy.infer_states([0, 1])
    for f in range(len(model.factors)):
        np.testing.assert_allclose(np.asarray(second.qs[f][0]), qs[f], atol=1e-4)
    assert float(second.qs[0][0, 3]) > 0.99  # the deterministic B put the position at level 3
    # the initial-state counts grew by one posterior per step (learning rate 1)
    np.testing.assert_allclose(np.asarray(second.pD[1][0]), 1.0 + np.asarray(first.qs[1][0]) + qs[1], atol=1e-4)


def test_spm_novelty_setting_gives_legacys_parameter_information_gain(model_arrays):
    """With agent.parameter_info_gain = "spm" the novelty term is pymdp.legacy's, policy by policy."""
    model, arrays = model_arrays
    agent, result = _jax_step(model, arrays, "aif")
    _, _, _, without = _legacy(model, arrays, use_param_info_gain=False)
    _, _, _, with_novelty = _legacy(model, arrays, use_param_info_gain=True)
    _, _, spm_gain = efe_terms(agent, result.qs, exact_novelty=False)
    np.testing.assert_allclose(np.asarray(spm_gain[0]), with_novelty - without, atol=1e-4)


def test_policy_posterior_with_the_default_spm_novelty_is_legacys(model_arrays):
    model, arrays = model_arrays
    _, result = _jax_step(model, arrays, "aif")  # the settings' default: "spm"
    _, _, legacy_q_pi, _ = _legacy(model, arrays, use_param_info_gain=True)
    np.testing.assert_allclose(np.asarray(result.q_pi[0]), legacy_q_pi, atol=1e-4)


def _policy_posteriors(n_policies):
    """q(pi) from flat to sharply peaked, rounded to float32 as the agent holds it."""
    rng = np.random.default_rng(3)
    for concentration in (5.0, 1.0, 0.3, 0.05):
        for _ in range(10):
            yield np.asarray(rng.dirichlet(np.full(n_policies, concentration)), np.float32)


@pytest.mark.parametrize("num_states, num_controls", [([10, 3], [10, 1]), ([5, 5, 3], [5, 5, 1])])
def test_action_distribution_is_legacys_sample_action(num_states, num_controls):
    # the beam (10 positions) and the frame (5 x 5 multipliers); the context factor has one control
    policies = pymdp_control.construct_policies(num_states, num_controls, policy_len=1)
    legacy_policies = [np.asarray(p) for p in policies]
    for q_pi in _policy_posteriors(len(policies)):
        ours = action_distribution(jnp.asarray(q_pi), policies, num_controls, jnp.float32(16.0))
        _, theirs = legacy_control._sample_action_test(
            q_pi.astype(float), legacy_policies, num_controls, action_selection="stochastic", alpha=16.0
        )
        for f in range(len(num_controls)):
            np.testing.assert_allclose(np.asarray(ours[f]), theirs[f], atol=1e-6)


def test_argmax_is_legacys_deterministic_selection():
    num_states, num_controls = [5, 5, 3], [5, 5, 1]
    policies = pymdp_control.construct_policies(num_states, num_controls, policy_len=1)
    legacy_policies = [np.asarray(p) for p in policies]
    for q_pi in _policy_posteriors(len(policies)):
        ours = select_action(jnp.asarray(q_pi), policies, num_controls, jnp.float32(16.0), jr.PRNGKey(0), "argmax")
        theirs, _ = legacy_control._sample_action_test(
            q_pi.astype(float), legacy_policies, num_controls, action_selection="deterministic"
        )
        np.testing.assert_array_equal(np.asarray(ours), theirs.astype(int))


# ---- state inference: pymdp.legacy's stopping rule ----------------------------------


def _inference_cases(model, arrays, n_cases=12):
    """(observation, prior) pairs: every outcome combination's corners and random priors,
    flat enough that the fixed-point iteration needs more than one step."""
    rng = np.random.default_rng(3)
    for _ in range(n_cases):
        observation = [int(rng.integers(0, m.n_outcomes)) for m in model.modalities]
        prior = [rng.dirichlet(np.full(n, 0.7)) for n in model.num_states]
        yield observation, prior


def _legacy_posterior(model, arrays, observation, prior, **inference):
    from pymdp.legacy.algos.fpi import run_vanilla_fpi_factorized

    A = legacy_utils.obj_array_from_list([np.asarray(a[0], dtype=float) for a in arrays["A"]])
    obs = legacy_utils.obj_array_from_list([np.eye(m.n_outcomes)[o] for m, o in zip(model.modalities, observation)])
    factor_modalities = [[m for m, deps in enumerate(model.A_dependencies) if f in deps] for f in range(len(prior))]
    qs = run_vanilla_fpi_factorized(
        A,
        obs,
        [m.n_outcomes for m in model.modalities],
        model.num_states,
        {"A_factor_list": model.A_dependencies, "A_modality_list": factor_modalities},
        prior=legacy_utils.obj_array_from_list(prior),
        **inference,
    )
    return [np.asarray(q) for q in qs]


def _our_posterior(model, arrays, observation, prior, iterations, tolerance):
    from agent.state_inference import infer_states

    with jax.enable_x64(True):  # float64, as legacy: the stopping test sees the same energies
        agent = build_agent(
            arrays["A"], arrays["pA"], arrays["B"], arrays["C"], arrays["D"], model.A_dependencies,
            variant("aif"), 16.0, iterations, 1, action_precision=16.0, dtype=jnp.float64,
        )  # fmt: skip
        qs = infer_states(
            agent, [jnp.asarray([o]) for o in observation], [jnp.asarray(p[None]) for p in prior], tolerance
        )
        return [np.asarray(q[0]) for q in qs]


def test_inference_with_a_tolerance_stops_where_pymdp_legacy_stops(model_arrays):
    """pymdp.legacy's Agent defaults (10 iterations, dF_tol 0.001) against inference_iterations = 10,
    inference_tolerance = 0.001; and pymdp 1.x's 16 iterations (tolerance 0) against legacy run
    16 times. Legacy's early stop leaves beliefs up to ~1e-3 off the fixed point, so the
    two rules must be told apart: the largest difference between them is checked too."""
    model, arrays = model_arrays
    apart = 0.0
    for observation, prior in _inference_cases(model, arrays):
        stopped = _legacy_posterior(model, arrays, observation, prior, num_iter=10, dF=1.0, dF_tol=0.001)
        fixed = _legacy_posterior(model, arrays, observation, prior, num_iter=16, dF=1.0, dF_tol=0.0)
        ours_stopped = _our_posterior(model, arrays, observation, prior, 10, 0.001)
        ours_fixed = _our_posterior(model, arrays, observation, prior, 16, 0.0)
        for f in range(len(prior)):
            np.testing.assert_allclose(ours_stopped[f], stopped[f], atol=1e-12)
            np.testing.assert_allclose(ours_fixed[f], fixed[f], atol=1e-12)
            apart = max(apart, float(np.abs(stopped[f] - fixed[f]).max()))
    assert apart > 1e-4, f"the cases do not tell the two stopping rules apart (at most {apart:.1e})"


def test_the_step_with_a_tolerance_is_its_inference(model_arrays):
    """The jitted step (float32) with inference_tolerance = 0.001 infers what legacy infers (1e-4),
    and the 16 fixed iterations something else, from a flat D and the module's observation."""
    model, arrays = model_arrays
    flat = [np.full((1, n), 1.0 / n) for n in model.num_states]

    def posterior(iterations, tolerance):
        _, result = _jax_step(model, arrays, "aif", D=flat, iterations=iterations, inference_tolerance=tolerance)
        return [np.asarray(q[0]) for q in result.qs]

    prior = [p[0] for p in flat]
    expected = _legacy_posterior(model, arrays, OBSERVATION, prior, num_iter=10, dF=1.0, dF_tol=0.001)
    stopped, fixed = posterior(10, 0.001), posterior(16, 0.0)
    for f in range(len(model.factors)):
        np.testing.assert_allclose(stopped[f], expected[f], atol=1e-4)
    assert max(np.abs(s - x).max() for s, x in zip(stopped, fixed)) > 1e-3
