"""One perception-action-learning step of the batched pymdp agent, as a pure jitted function.

``step(agent, qs_prev, actions_prev, first, observations, pD, key)`` ->
``StepResult``: the empirical prior (D at the first step, else B applied to the previous
posterior under the previous action), state inference, the EFE of every depth-1 policy
split into its three terms, the policy posterior ``softmax(gamma * -G + ln E)``, learning
of pA (lr from the settings) and of the initial-state counts pD (lr 1, for model
reduction), and the sampled next action. The order is pymdp's own rollout: infer states,
evaluate policies, learn, sample.

EFE terms (each ``(B, P)``, larger is better, ``-G = sum of the terms in use``):
utility ``E_q(o)[C]`` with C = ln softmax(log-preferences); state information gain
``H[q(o)] - E_q(s)[H[A]]``; parameter information gain, pymdp 1.x's exact Dirichlet
novelty ``E_q(o) q(s)[ln a0 - ln a + psi(a + 1) - psi(a0 + 1)]`` (Da Costa et al. 2020,
eq. D.15), which is the KL divergence between the Dirichlet after one more count of
(o, s) and the current one. ``pymdp.legacy`` uses SPM's approximation
``1/a - 1/a0`` instead (see tests/test_agent_legacy_crosscheck.py); the setting
``agent.parameter_info_gain = "spm"`` selects that approximation here too.

Compiled once per (variant, shapes): the agent's static fields (shapes, flags, policies)
are part of the jit cache key, its arrays are traced.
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
) -> Agent:
    """The pymdp agent from batched arrays (every array leads with the batch axis)."""

    def as_jax(xs):
        return [jnp.asarray(x, dtype=jnp.float32) for x in xs]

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
        alpha=1.0,
        num_iter=inference_iterations,
        use_utility=variant.use_utility,
        use_states_info_gain=variant.use_states_info_gain,
        use_param_info_gain=variant.use_param_info_gain,
        learn_A=variant.learn,
        action_selection="stochastic",
        sampling_mode="full",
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
    return gain


def efe_terms(agent: Agent, qs: list, exact_novelty: bool = True) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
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


def choose_action(agent: Agent, variant: Variant, q_pi: jnp.ndarray, keys: jnp.ndarray) -> jnp.ndarray:
    """Sample a policy from q_pi (stochastic selection), or a uniformly random action."""
    if variant.random_actions:

        def uniform(key):
            factor_keys = jr.split(key, len(agent.num_controls))
            return jnp.stack([jr.randint(k, (), 0, n) for k, n in zip(factor_keys, agent.num_controls)])

        return jax.vmap(uniform)(keys)
    return agent.sample_action(q_pi, rng_key=keys)


@jax.jit
def split_keys(keys: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """One PRNG key per seed -> (keys to carry, keys to use now)."""
    split = jax.vmap(jr.split)(keys)
    return split[:, 0], split[:, 1]


@partial(jax.jit, static_argnames=("variant", "exact_novelty"))
def plan(agent: Agent, qs: list, keys: jnp.ndarray, variant: Variant, exact_novelty: bool = True):
    """Policy evaluation and action choice from the posterior ``qs``; ``keys`` is one PRNG key per seed."""
    utility, state_gain, parameter_gain = efe_terms(agent, qs, exact_novelty)
    q_pi = policy_posterior(agent, variant, utility, state_gain, parameter_gain)
    return q_pi, utility, state_gain, parameter_gain, choose_action(agent, variant, q_pi, keys)


@partial(jax.jit, static_argnames=("variant", "exact_novelty"))
def step(
    agent: Agent,
    qs_prev: list,
    actions_prev: jnp.ndarray,
    first: jnp.ndarray,
    observations: list,
    pD: list,
    keys: jnp.ndarray,
    learning_rate: jnp.ndarray,
    initial_state_learning_rate: jnp.ndarray,
    variant: Variant,
    exact_novelty: bool = True,
) -> StepResult:
    predicted = agent.update_empirical_prior(actions_prev, [q[:, None] for q in qs_prev])
    prior = jtu.tree_map(lambda d, p: jnp.where(first, d, p), agent.D, predicted)
    qs = [q[:, -1] for q in agent.infer_states(observations, prior)]
    q_pi, utility, state_gain, parameter_gain, action = plan(agent, qs, keys, variant, exact_novelty)
    if variant.learn:
        agent = agent.infer_parameters(
            [q[:, None] for q in qs], [o[:, None] for o in observations], action, lr_pA=learning_rate
        )
    pD = [p + initial_state_learning_rate * q for p, q in zip(pD, qs)]
    return StepResult(agent, qs, q_pi, utility, state_gain, parameter_gain, action, pD)
