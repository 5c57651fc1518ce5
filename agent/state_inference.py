"""State inference of the batched agent: pymdp's fixed-point iteration, with or without legacy's stop.

pymdp 1.x (``Agent.infer_states`` with ``inference_algo = "fpi"``) runs the factorised
fixed-point iteration a fixed ``num_iter`` times from log q = 0. pymdp.legacy runs the same
iteration (``algos.fpi.run_vanilla_fpi_factorized``, its ``Agent`` defaults ``num_iter = 10``,
``dF_tol = 0.001``) but stops once the variational free energy changes by less than
``dF_tol`` between iterations, usually after 2-3 of them: its beliefs are those of an
unfinished iteration, a few 1e-3 off the fixed point. ``tolerance = 0`` is pymdp 1.x's own
call; ``tolerance > 0`` is legacy's rule on pymdp's update, per seed (under ``vmap`` each
seed's loop stops on its own test; the batch runs as long as its slowest seed).

Legacy's free energy, as ``maths.calc_free_energy``: ``sum_f q_f . (ln(q_f + 1e-16) - ln prior_f)``
minus the accuracy ``E_q[ln A[o, s]]``; before the first iteration it is taken without the
accuracy and the change counts as 1 (its ``dF = 1.0``), so at least one iteration runs.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import nn
from pymdp.agent import Agent
from pymdp.algos import all_marginal_log_likelihood
from pymdp.maths import compute_log_likelihood_per_modality, factor_dot, log_stable

_LEGACY_EPSILON = 1e-16  # legacy's EPS_VAL in ln(q + eps)


def infer_states(agent: Agent, observations: list, prior: list, tolerance: float) -> list:
    """Posterior per factor ``(B, n_states)`` of the observations ``(B,)`` per modality under ``prior``."""
    if tolerance <= 0.0:
        return [q[:, -1] for q in agent.infer_states(observations, prior)]
    one_hot = [nn.one_hot(o, n, dtype=prior[0].dtype) for o, n in zip(observations, agent.num_obs)]

    def per_seed(A, obs, seed_prior):
        return stopped_fpi(A, obs, seed_prior, agent.A_dependencies, agent.num_iter, tolerance)

    return jax.vmap(per_seed)(agent.A, one_hot, prior)


def stopped_fpi(A: list, obs: list, prior: list, A_dependencies: list, num_iter: int, tolerance: float) -> list:
    """One seed's posterior: pymdp's factorised update from uniform beliefs, at most ``num_iter``
    times, while the free energy still changes by ``tolerance`` or more (pymdp.legacy's rule)."""
    log_likelihoods = compute_log_likelihood_per_modality(obs, A, distr_obs=True)
    log_prior = [log_stable(p) for p in prior]

    def free_energy(qs, with_accuracy: bool):
        energy = sum(q @ (jnp.log(q + _LEGACY_EPSILON) - lp) for q, lp in zip(qs, log_prior))
        if with_accuracy:
            for ll, deps in zip(log_likelihoods, A_dependencies):
                energy = energy - factor_dot(ll, [qs[f] for f in deps])
        return energy

    def going_on(carry):
        iteration, _, _, change = carry
        return (iteration < num_iter) & (change >= tolerance)

    def iterate(carry):
        iteration, qs, previous, _ = carry
        messages = all_marginal_log_likelihood(qs, log_likelihoods, A_dependencies)
        qs = [nn.softmax(message + lp) for message, lp in zip(messages, log_prior)]
        energy = free_energy(qs, True)
        return iteration + 1, qs, energy, jnp.abs(previous - energy)

    uniform = [jnp.full_like(p, 1.0 / p.shape[-1]) for p in prior]
    start = (jnp.asarray(0), uniform, free_energy(uniform, False), jnp.asarray(1.0, prior[0].dtype))
    _, qs, _, _ = jax.lax.while_loop(going_on, iterate, start)
    return qs
