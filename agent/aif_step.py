"""One perception-action-learning step of the batched pymdp agent, as a pure jitted function.

``transition(agent, qs_prev, actions_prev, first, observations, pD, key)`` ->
``StepResult`` (``step`` is the same, jitted): the empirical prior (D at the first step,
else B applied to the previous posterior under the previous action), state inference
(``agent/state_inference.py``: pymdp's fixed-point iteration, stopped as pymdp.legacy stops
it where ``inference_tolerance > 0``), the EFE of every depth-1 policy split into its three
terms, the policy posterior ``softmax(gamma * -G + ln E)``, learning of pA (lr from the
settings) and of the initial-state counts pD (lr 1, for model reduction), and the next
action (``agent/action_selection.py``; by default pymdp.legacy's, drawn per factor from
``softmax(alpha ln p(u))``). The order is pymdp's own rollout: infer states, evaluate
policies, learn, select.

EFE terms (each ``(B, P)``, larger is better, ``-G = sum of the terms in use``):
utility ``E_q(o)[C]`` with C = ln softmax(log-preferences); state information gain
``H[q(o)] - E_q(s)[H[A]]``; parameter information gain, either SPM's approximation
``E_q(o) q(s)[1/a - 1/a0]``, which ``pymdp.legacy`` uses (``agent.parameter_info_gain =
"spm"``, the default: the paper's reference implementation), or pymdp 1.x's exact
Dirichlet novelty ``E_q(o) q(s)[ln a0 - ln a + psi(a + 1) - psi(a0 + 1)]`` (``"exact"``;
Da Costa et al. 2020, eq. D.15), the KL divergence between the Dirichlet after one more
count of (o, s) and the current one (see tests/agent/test_legacy_crosscheck.py).

Compiled once per (variant, novelty formula, action selection, shapes): the agent's static
fields (shapes, flags, policies) are part of the jit cache key, its arrays (gamma and the
action precision alpha included) are traced.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.random as jr
import jax.tree_util as jtu
from pymdp import control
from pymdp.agent import Agent
from pymdp.maths import factor_dot, spm_wnorm

from agent.action_selection import select_action, uniform_action
from agent.device_arrays import to_device
from agent.state_inference import infer_states
from agent.variants import Variant


class StepResult(NamedTuple):
    agent: Agent
    qs: list  # posterior per factor, (B, n_states)
    q_pi: jnp.ndarray  # (B, P)
    utility: jnp.ndarray  # (B, P)
    state_info_gain: jnp.ndarray  # (B, P)
    parameter_info_gain: jnp.ndarray  # (B, P)
    action: jnp.ndarray  # (B, F) in the agent's (possibly reduced) level indices
    pD: list  # initial-state Dirichlet counts per factor, (B, n_states)


def build_agent(
    A: list,
    pA: list,
    B: list,
    C: list,
    D: list,
    A_dependencies: list[list[int]],
    variant: Variant,
    gamma: float,
    inference_iterations: int,
    batch_size: int,
    *,
    action_precision: float,
    dtype=jnp.float32,
) -> Agent:
    """The pymdp agent from batched arrays (every array leads with the batch axis).

    The agent carries ``action_precision`` as pymdp's ``alpha``, but its action is chosen
    by ``choose_action`` below, not by pymdp's ``Agent.sample_action``. ``dtype`` is the
    agent's float32; float64 (under ``jax.enable_x64``) is the same math for references.
    """

    def as_jax(xs):
        return [to_device(x, dtype) for x in xs]

    return Agent(
        A=as_jax(A),
        B=as_jax(B),
        C=as_jax(C),
        D=as_jax(D),
        pA=as_jax(pA),
        A_dependencies=A_dependencies,
        B_dependencies=[[f] for f in range(len(B))],
        policy_len=1,
        gamma=gamma,
        alpha=action_precision,
        num_iter=inference_iterations,
        use_utility=variant.use_utility,
        use_states_info_gain=variant.use_states_info_gain,
        use_param_info_gain=variant.use_param_info_gain,
        learn_A=variant.learn,
        inference_algo="fpi",
        batch_size=batch_size,
    )


def parameter_information_gain(
    pA: list, qo: list, qs: list, A_dependencies: list[list[int]], exact: bool
) -> jnp.ndarray:
    """Expected information gain about A's Dirichlet parameters: exact (pymdp 1.x) or SPM's ``1/a - 1/a0``."""
    gain = 0.0
    for pa, qo_m, deps in zip(pA, qo, A_dependencies):
        weights = spm_wnorm(pa, exact_param_info_gain=exact) * (pa > 0.0)
        gain = gain - qo_m @ factor_dot(weights, [qs[i] for i in deps], keep_dims=(0,))
    return jnp.asarray(gain)


def efe_terms(agent: Agent, qs: list, exact_novelty: bool) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """Utility, state and parameter information gain of every policy, each ``(B, P)``."""
    policies = agent.policies.policy_arr

    def per_seed(qs_b, A_b, B_b, C_b, pA_b):
        def per_policy(policy):
            qs_next = control.compute_expected_state(qs_b, B_b, policy[0], agent.B_dependencies)
            qo = control.compute_expected_obs(qs_next, A_b, agent.A_dependencies)
            utility = control.compute_expected_utility(qo, C_b)
            state_gain = control.compute_info_gain(qs_next, qo, A_b, agent.A_dependencies)
            parameter_gain = parameter_information_gain(pA_b, qo, qs_next, agent.A_dependencies, exact_novelty)
            return utility, state_gain, parameter_gain

        return jax.vmap(per_policy)(policies)

    return jax.vmap(per_seed)(qs, agent.A, agent.B, agent.C, agent.pA)


def policy_posterior(agent: Agent, variant: Variant, utility, state_gain, parameter_gain) -> jnp.ndarray:
    neg_efe = jnp.zeros_like(utility)
    if variant.use_utility:
        neg_efe = neg_efe + utility
    if variant.use_states_info_gain:
        neg_efe = neg_efe + state_gain
    if variant.use_param_info_gain:
        neg_efe = neg_efe + parameter_gain
    return jax.nn.softmax(agent.gamma[:, None] * neg_efe + jnp.log(agent.E), axis=-1)


def choose_action(agent: Agent, variant: Variant, q_pi: jnp.ndarray, keys: jnp.ndarray, selection: str) -> jnp.ndarray:
    """The next action ``(B, F)`` from q_pi under ``selection``, or a uniformly random one (``random_learning``)."""
    if variant.random_actions:
        return jax.vmap(lambda key: uniform_action(key, agent.num_controls))(keys)
    policies = agent.policies.policy_arr

    def per_seed(q_pi_b, alpha_b, key):
        return select_action(q_pi_b, policies, agent.num_controls, alpha_b, key, selection)

    return jax.vmap(per_seed)(q_pi, agent.alpha, keys)


def next_keys(keys: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """One PRNG key per seed -> (keys to carry, keys to use now)."""
    split = jax.vmap(jr.split)(keys)
    return split[:, 0], split[:, 1]


split_keys = jax.jit(next_keys)


@partial(jax.jit, static_argnames=("variant", "exact_novelty", "action_selection"))
def plan(
    agent: Agent,
    qs: list,
    keys: jnp.ndarray,
    *,
    variant: Variant,
    exact_novelty: bool,
    action_selection: str,
):
    """Policy evaluation and action choice from the posterior ``qs``; ``keys`` is one PRNG key per seed."""
    utility, state_gain, parameter_gain = efe_terms(agent, qs, exact_novelty)
    q_pi = policy_posterior(agent, variant, utility, state_gain, parameter_gain)
    action = choose_action(agent, variant, q_pi, keys, action_selection)
    return q_pi, utility, state_gain, parameter_gain, action


def transition(
    agent: Agent,
    qs_prev: list,
    actions_prev: jnp.ndarray,
    first: jnp.ndarray,
    observations: list,
    pD: list,
    keys: jnp.ndarray,
    learning_rate: jnp.ndarray,
    initial_state_learning_rate: jnp.ndarray,
    *,
    variant: Variant,
    exact_novelty: bool,
    action_selection: str,
    inference_tolerance: float = 0.0,
) -> StepResult:
    predicted = agent.update_empirical_prior(actions_prev, [q[:, None] for q in qs_prev])
    prior = jtu.tree_map(lambda d, p: jnp.where(first, d, p), agent.D, predicted)
    qs = infer_states(agent, observations, prior, inference_tolerance)
    q_pi, utility, state_gain, parameter_gain, action = plan(
        agent, qs, keys, variant=variant, exact_novelty=exact_novelty, action_selection=action_selection
    )
    if variant.learn:
        agent = agent.infer_parameters(
            [q[:, None] for q in qs], [o[:, None] for o in observations], action, lr_pA=learning_rate
        )
    pD = [p + initial_state_learning_rate * q for p, q in zip(pD, qs)]
    return StepResult(agent, qs, q_pi, utility, state_gain, parameter_gain, action, pD)


# the step alone, jitted (the window pipeline, agent/window_pipeline.py, inlines ``transition``)
step = jax.jit(transition, static_argnames=("variant", "exact_novelty", "action_selection", "inference_tolerance"))
