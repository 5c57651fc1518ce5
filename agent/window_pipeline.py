"""One window, from the standardised samples to the next action: one jitted function per batch.

``window_step`` runs, for every seed of the batch at once,

1. the reservoir's window feature ``s = mean_l h_l^2`` (the native kernel of
   ``agent/esn_kernel.py``, or XLA's dense recurrence where it is unavailable);
2. the nearest of the seed's k-means centroids, ``o_ctx`` (the argmax of the normalised
   inverse distances is the argmin of the distances);
3. the signal-norm level ``o_E`` of that cluster: the host computes, from the window's
   energy, the level it would get in every cluster, and the device picks the one found;
4. the AIF step of ``agent/aif_step.py``: the empirical prior, state inference, EFE of
   every policy, the action, the Dirichlet updates of A and of the initial-state counts;
5. the step report's arrays in original level indices (``agent/step_report.py``) and the
   next action, also in original level indices.

Everything a seed carries from one window to the next (the pymdp agent with its Dirichlet
counts, the beliefs, the initial-state counts, the PRNG keys) is one pytree, ``Carry``, and
the encoder's fitted arrays another, ``Encoder``; both stay on the device between calls.
What crosses to the host is the report and the action, once per window.

What stays on the host, in float64 as it always was: the energy E(U), which the step log
records, with the level it gives in each cluster (a float32 E near a level boundary could
change the level), and the per-channel standardisation (float32 would cancel the static
offset of a channel whose variation is small against its mean, as a displacement's is).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from pymdp.agent import Agent

from agent import esn_kernel
from agent.aif_step import StepResult, next_keys, transition
from agent.generative_model import GenerativeModel
from agent.step_report import LevelMap, columns, device_report, packed
from agent.variants import Variant


class DenseReservoir(NamedTuple):
    """W_i ``(B, N, N_s)`` and W_r ``(B, N, N)`` f32, for XLA's dense recurrence."""

    input_weights: jnp.ndarray
    recurrent_weights: jnp.ndarray


class Encoder(NamedTuple):
    """The fitted encoder on the device: the reservoirs (packed or dense) and the centroids ``(B, K, N)`` f32."""

    reservoir: esn_kernel.PackedReservoir | DenseReservoir
    centroids: jnp.ndarray


class Carry(NamedTuple):
    """What one window changes: A and its Dirichlet counts pA, beliefs and initial-state counts per factor, keys.

    The rest of pymdp's agent (B, C, D, the policies, ...) is an argument that is not
    returned, so that XLA does not copy it every window.
    """

    A: list
    pA: list
    qs: list
    pD: list
    keys: jnp.ndarray  # (B, 2) one PRNG key per seed
    first: jnp.ndarray  # () bool: the next window is the first of active operation


def with_learned(agent: Agent, carry: Carry) -> Agent:
    """pymdp's agent with the carry's A and pA."""
    return eqx.tree_at(lambda a: (a.A, a.pA), agent, (carry.A, carry.pA))


class WindowInputs(NamedTuple):
    """One window's arrays from the host.

    ``standardized`` ``(B, N_l, N_s)`` f32; ``level_by_cluster`` ``(B, K)`` int32, levels 1..N_g;
    ``identity`` ``(B, n_identity)`` int32, the applied levels of the identity-observed factors;
    ``actions`` ``(B, F)`` int32, the applied actions in the agent's (reduced) level indices.
    """

    standardized: np.ndarray | jnp.ndarray
    level_by_cluster: np.ndarray | jnp.ndarray
    identity: np.ndarray | jnp.ndarray
    actions: np.ndarray | jnp.ndarray


@dataclass(frozen=True)
class PipelineConfig:
    """The pipeline's static choices: one compilation per value (and per shape)."""

    model: GenerativeModel
    variant: Variant
    action_levels: tuple[int, ...]  # original levels per controlled factor
    exact_novelty: bool
    action_selection: str
    learning_rate: float
    initial_state_learning_rate: float
    inference_tolerance: float  # 0: pymdp 1.x's fixed iterations; > 0: legacy's stop


def window_features(
    reservoir: esn_kernel.PackedReservoir | DenseReservoir, windows: np.ndarray | jnp.ndarray
) -> jnp.ndarray:
    """Reservoir features ``(B, W, N)`` of standardised windows ``(B, W, N_l, N_s)`` f32: the
    native kernel for a packed reservoir, XLA's dense recurrence for a dense one."""
    if isinstance(reservoir, esn_kernel.PackedReservoir):
        return esn_kernel.features(windows, reservoir)
    from agent.reservoir import dense_features

    return dense_features(windows, reservoir.input_weights, reservoir.recurrent_weights)


def features(encoder: Encoder, standardized: np.ndarray | jnp.ndarray) -> jnp.ndarray:
    """Reservoir features ``(B, N)`` of standardised windows ``(B, N_l, N_s)``."""
    return window_features(encoder.reservoir, standardized[:, None])[:, 0]


# pre-learning's features, outside the window pipeline: every window of every seed at once
prelearning_features = jax.jit(window_features)
# one window's features, outside it too: for novelty detection on the host (agent/online_clusters.py)
reservoir_feature = jax.jit(features)


def observe(encoder: Encoder, inputs: WindowInputs) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The window's cluster (0-based) and signal-norm level (1..N_g), each ``(B,)``."""
    feature = features(encoder, inputs.standardized)
    difference = feature[:, None, :] - encoder.centroids
    cluster = jnp.argmin(jnp.sum(difference * difference, axis=-1), axis=1)
    level = jnp.take_along_axis(inputs.level_by_cluster, cluster[:, None], axis=1)[:, 0]
    return cluster, level


encode = jax.jit(observe)


class WindowOutputs(NamedTuple):
    """What the host receives: the report's float columns side by side (``step_report.packed``),
    the cluster and level ``(B, 2)`` and the next action in original level indices ``(B, F)``."""

    report: jnp.ndarray
    observed: jnp.ndarray
    action: jnp.ndarray


@partial(jax.jit, static_argnames=("config",))
def window_step(
    carry: Carry,
    agent: Agent,
    encoder: Encoder,
    level_map: LevelMap,
    inputs: WindowInputs,
    *,
    config: PipelineConfig,
) -> tuple[Carry, WindowOutputs]:
    """One window for the whole batch: the new carry, and the report and next action for the host."""
    cluster, level = observe(encoder, inputs)
    observations = [cluster, level - 1] + [inputs.identity[:, i] for i in range(inputs.identity.shape[1])]
    batch = cluster.shape[0]
    # the context factor has one control: its action is always 0
    actions = jnp.concatenate([inputs.actions, jnp.zeros((batch, 1), inputs.actions.dtype)], axis=1)
    keys, use = next_keys(carry.keys)
    result: StepResult = transition(
        with_learned(agent, carry),
        carry.qs,
        actions,
        carry.first,
        observations,
        carry.pD,
        use,
        jnp.asarray(config.learning_rate, jnp.float32),
        jnp.asarray(config.initial_state_learning_rate, jnp.float32),
        variant=config.variant,
        exact_novelty=config.exact_novelty,
        action_selection=config.action_selection,
        inference_tolerance=config.inference_tolerance,
    )
    report = device_report(config.model, config.variant, config.action_levels, result, level_map)
    chosen = result.action[:, : len(config.action_levels)]
    action = jnp.stack(
        [jnp.take_along_axis(kept, chosen[:, f : f + 1], axis=1)[:, 0] for f, kept in enumerate(level_map.kept)],
        axis=1,
    )
    carry = Carry(result.agent.A, result.agent.pA, result.qs, result.pD, keys, jnp.zeros((), bool))
    observed = jnp.stack([cluster, level], axis=1).astype(jnp.int32)
    return carry, WindowOutputs(packed(report, columns(config.model, config.action_levels)), observed, action)
