"""The agent's generative model, built from the settings' description (paper, Methods and Supplementary A).

Factors, in pymdp's order: the controlled factors, one per action factor and in the
master's order, then the hidden ``context`` factor with ``context_slots`` states.
Modalities: ``context_cluster`` (one outcome per cluster = per slot), ``signal_norm``
(``signal_levels`` outcomes, level 1 = outcome 0), then one identity observation per
factor named in ``identity_observations`` (outcome j = level j of that factor).

- A: learned modalities start flat plus N(0, variance) noise, renormalised; identity
  modalities are exact identities. pA = ``prior_concentration`` * A.
- B: controlled factors are deterministic, ``B[s', s, u] = 1`` iff ``s' = u``; the
  context persists with probability ``context_persistence`` and moves to each other
  slot with the rest shared equally.
- C: ``log_softmax`` of the log-preferences (flat where none is given), so that
  pymdp's utility ``E_q(o)[C]`` is the paper's ``E_q(o)[ln p~(o)]``.
- D: ``softmax(amplitude * one_hot(initial state))`` per factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.settings import CLUSTER_MODALITY, CONTEXT_FACTOR, SIGNAL_NORM_MODALITY, AgentSettings


@dataclass(frozen=True)
class Factor:
    name: str
    n_states: int
    controlled: bool
    initial_state: int


@dataclass(frozen=True)
class Modality:
    name: str
    n_outcomes: int
    factors: tuple[int, ...]  # indices into GenerativeModel.factors
    learned: bool
    log_preferences: tuple[float, ...]
    # outcomes held in reserve for re-clustering (agent/novelty.py): never observed, zero
    # counts, until a new cluster takes one; 0 without novelty detection
    reserve_outcomes: int = 0

    @property
    def outcomes_in_use(self) -> int:
        return self.n_outcomes - self.reserve_outcomes


def _softmax(x: np.ndarray) -> np.ndarray:
    z = np.exp(x - x.max())
    return z / z.sum()


def _log_softmax(x: np.ndarray) -> np.ndarray:
    shifted = x - x.max()
    return shifted - np.log(np.exp(shifted).sum())


@dataclass(frozen=True)
class GenerativeModel:
    factors: tuple[Factor, ...]
    modalities: tuple[Modality, ...]
    context_persistence: float
    initial_prior_amplitude: float
    prior_noise_variance: float
    prior_concentration: float

    @classmethod
    def from_settings(
        cls, settings: AgentSettings, action_levels: tuple[int, ...], signal_levels: int
    ) -> GenerativeModel:
        controlled = tuple(
            Factor(name, int(n), True, int(initial))
            # parse_settings fills both in (names and levels per action factor)
            for name, n, initial in zip(settings.controlled_factors or (), action_levels, settings.initial_levels or ())
        )
        factors = controlled + (Factor(CONTEXT_FACTOR, settings.context_slots, False, settings.initial_context),)
        index = {f.name: i for i, f in enumerate(factors)}

        def preference(name: str, n: int) -> tuple[float, ...]:
            chosen = settings.preferences.get(name)
            return tuple(chosen.log_preferences(n)) if chosen else (0.0,) * n

        def dependencies(name: str) -> tuple[int, ...]:
            names = getattr(settings.modality_dependencies, name)
            return tuple(sorted(index[n] for n in names)) if names else tuple(range(len(factors)))

        # with novelty detection, the modality is allocated at its bound from the start, so that
        # the batched agent's shapes never change; the clusters beyond pre-learning's are reserve
        clusters = settings.novelty.max_clusters if settings.novelty.enabled else settings.context_slots
        modalities = [
            Modality(
                CLUSTER_MODALITY,
                clusters,
                dependencies(CLUSTER_MODALITY),
                True,
                preference(CLUSTER_MODALITY, clusters),
                clusters - settings.context_slots,
            ),
            Modality(
                SIGNAL_NORM_MODALITY,
                signal_levels,
                dependencies(SIGNAL_NORM_MODALITY),
                True,
                preference(SIGNAL_NORM_MODALITY, signal_levels),
            ),
        ]
        for name in settings.identity_observations:
            f = index[name]
            modalities.append(Modality(name, factors[f].n_states, (f,), False, preference(name, factors[f].n_states)))
        return cls(
            factors,
            tuple(modalities),
            settings.context_persistence,
            settings.initial_prior_amplitude,
            settings.prior_noise_variance,
            settings.prior_concentration,
        )

    @property
    def num_states(self) -> list[int]:
        return [f.n_states for f in self.factors]

    @property
    def A_dependencies(self) -> list[list[int]]:
        return [list(m.factors) for m in self.modalities]

    @property
    def controlled_factors(self) -> list[int]:
        return [i for i, f in enumerate(self.factors) if f.controlled]

    def factor_index(self, name: str) -> int:
        return [f.name for f in self.factors].index(name)

    def observation_model(self, seeds: list[int]) -> list[np.ndarray]:
        """A, one array ``(B, n_outcomes, *n_states of its factors)`` per modality; noise drawn per seed."""
        A = []
        for m, modality in enumerate(self.modalities):
            shape = (modality.n_outcomes,) + tuple(self.factors[f].n_states for f in modality.factors)
            if not modality.learned:
                identity = np.eye(modality.n_outcomes)
                A.append(np.broadcast_to(identity, (len(seeds),) + identity.shape).copy())
                continue
            per_seed = []
            in_use = (modality.outcomes_in_use,) + shape[1:]
            for seed in seeds:
                # one stream per (seed, modality): adding a modality does not change the others' draws
                rng = np.random.default_rng([seed, m])
                noisy = self.uninformative_outcomes(rng, modality.outcomes_in_use, in_use)
                padded = np.zeros(shape)  # reserve outcomes: probability 0 until a cluster takes one
                padded[: in_use[0]] = noisy / noisy.sum(axis=0, keepdims=True)
                per_seed.append(padded)
            A.append(np.stack(per_seed))
        return A

    def uninformative_outcomes(self, rng: np.random.Generator, n_outcomes: int, shape: tuple[int, ...]) -> np.ndarray:
        """The initial law of A's entries, before normalisation: ``1/n_outcomes + N(0, variance)``,
        clipped at 1e-6, drawn ``shape``; the Dirichlet counts are ``prior_concentration`` times it."""
        noisy = 1.0 / n_outcomes + rng.normal(0.0, np.sqrt(self.prior_noise_variance), shape)
        return np.clip(noisy, 1e-6, None)

    def observation_prior(self, A: list[np.ndarray]) -> list[np.ndarray]:
        """pA: Dirichlet concentrations of A (identity modalities keep their identity)."""
        return [a * self.prior_concentration if m.learned else a.copy() for a, m in zip(A, self.modalities)]

    def transition_model(self) -> list[np.ndarray]:
        """B, one array ``(n_states, n_states, n_controls)`` per factor (no batch axis)."""
        B = []
        for factor in self.factors:
            n = factor.n_states
            if factor.controlled:
                b = np.zeros((n, n, n))
                for u in range(n):
                    b[u, :, u] = 1.0
            else:
                move = (1.0 - self.context_persistence) / (n - 1) if n > 1 else 0.0
                b = np.full((n, n), move)
                np.fill_diagonal(b, self.context_persistence if n > 1 else 1.0)
                b = b[:, :, None]
            B.append(b)
        return B

    def preferences(self) -> list[np.ndarray]:
        """C, ``log_softmax`` of each modality's log-preferences."""
        return [_log_softmax(np.asarray(m.log_preferences, dtype=float)) for m in self.modalities]

    def initial_beliefs(self) -> list[np.ndarray]:
        """D, ``softmax(amplitude * one_hot(initial_state))`` per factor."""
        return [_softmax(self.initial_prior_amplitude * np.eye(f.n_states)[f.initial_state]) for f in self.factors]
