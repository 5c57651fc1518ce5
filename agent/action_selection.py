"""The next action from the policy posterior q(pi): pymdp.legacy's selection, or pymdp 1.x's.

The paper's agent is adapted from pymdp, whose reference implementation for it is
``pymdp.legacy`` (``control.sample_action``): the marginal of q(pi) over each controlled
factor's first action, ``p(u_f) = sum over the policies whose first action on f is u_f``,
then, per factor,

- ``"sample"`` (the default): ``u_f ~ softmax(alpha ln p(u_f))``, alpha the action precision
  (``agent.action_precision``, 16 as in pymdp.legacy);
- ``"argmax"``: ``u_f = argmax p(u_f)`` (ties go to the lowest level; pymdp.legacy breaks
  them at random);
- ``"sample_policy"``: pymdp 1.x's ``sampling_mode = "full"``: one policy drawn from
  ``softmax(alpha ln q(pi))`` and its first action on every factor. With alpha = 1 that is
  q(pi) itself, this project's selection before the legacy one became the default.

The factors are drawn independently, each with its own key split from the seed's key
(pymdp 1.x's marginal sampling reuses one key for every factor, which couples the draws
of factors with as many levels, the frame's k_c and k_b). Every function works on one
seed's row and is vmapped over the batch, so a seed's draws do not depend on its batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax.random as jr
from pymdp.maths import log_stable

SELECTIONS = ("sample", "argmax", "sample_policy")


def action_marginals(q_pi: jnp.ndarray, policies: jnp.ndarray, num_controls: list[int]) -> list[jnp.ndarray]:
    """``p(u_f)`` per factor, ``(n_f,)``, from q(pi) ``(P,)`` and the policies ``(P, 1, F)``."""
    return [jnp.zeros(n).at[policies[:, 0, f]].add(q_pi) for f, n in enumerate(num_controls)]


def action_distribution(
    q_pi: jnp.ndarray, policies: jnp.ndarray, num_controls: list[int], alpha: jnp.ndarray
) -> list[jnp.ndarray]:
    """What ``"sample"`` draws each factor's action from: ``softmax(alpha ln p(u_f))``, ``(n_f,)`` per factor."""
    return [jax.nn.softmax(alpha * log_stable(p)) for p in action_marginals(q_pi, policies, num_controls)]


def select_action(
    q_pi: jnp.ndarray,
    policies: jnp.ndarray,
    num_controls: list[int],
    alpha: jnp.ndarray,
    key: jnp.ndarray,
    selection: str,
) -> jnp.ndarray:
    """One seed's next action ``(F,)`` (a level index per factor) under ``selection``."""
    if selection == "sample_policy":
        return policies[jr.categorical(key, alpha * log_stable(q_pi)), 0]
    marginals = action_marginals(q_pi, policies, num_controls)
    if selection == "argmax":
        return jnp.stack([jnp.argmax(p) for p in marginals])
    if selection == "sample":
        keys = jr.split(key, len(num_controls))
        return jnp.stack([jr.categorical(k, alpha * log_stable(p)) for k, p in zip(keys, marginals)])
    raise ValueError(f"action selection {selection!r} is unknown; expected one of {list(SELECTIONS)}")


def uniform_action(key: jnp.ndarray, num_controls: list[int]) -> jnp.ndarray:
    """One seed's uniformly random action ``(F,)``: every level of every factor equally likely."""
    keys = jr.split(key, len(num_controls))
    return jnp.stack([jr.randint(k, (), 0, n) for k, n in zip(keys, num_controls)])
