"""ActiveInferencePolicy: the decision maker the master drives through cosim's policy seam.

Batch-first: one row per seed, all seeds stepping in lockstep through one batched pymdp
agent. The master speaks in the ORIGINAL level indices of each action factor, before and
after model reduction; the agent's reduced indices never leave this class.

The report of ``act`` is built in ``agent/step_report.py``; its keys are in docs/agent.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agent.clustering import ContextClusters
from agent.generative_model import GenerativeModel
from agent.levels import RetainedLevels
from agent.model_reduction import best_reduction, prune_factor
from agent.reservoir import EchoStateReservoir
from agent.settings import parse_settings
from agent.signal_norm import SignalNormLevels, signal_energy
from agent.standardizer import ChannelStandardizer
from agent.step_report import step_report
from agent.variants import variant as find_variant


class ActiveInferencePolicy:
    """Reservoir encoder + contextual observations + pymdp agent, batched over seeds.

    Parameters
    ----------
    action_levels : number of levels of each action factor, in the master's order.
    n_sensors : sensor channels N_s per window.
    samples_per_window : samples N_l per window.
    settings : the experiment's ``encoder``, ``agent``, ``schedule`` (and ``metric``) sections.
    variant : one of ``agent.VARIANTS``.
    seeds : one integer per batch row; every random draw of row b derives from seeds[b].
    """

    def __init__(
        self,
        action_levels: tuple[int, ...],
        n_sensors: int,
        samples_per_window: int,
        settings: Mapping[str, Any],
        variant: str,
        seeds: Sequence[int],
    ):
        self.action_levels = tuple(int(n) for n in action_levels)
        if not self.action_levels or any(n < 2 for n in self.action_levels):
            raise ValueError(
                f"ActiveInferencePolicy: action_levels must list >= 2 levels per factor, got {action_levels}"
            )
        if n_sensors < 1 or samples_per_window < 1:
            raise ValueError(
                f"ActiveInferencePolicy: expected n_sensors, samples_per_window >= 1, "
                f"got {n_sensors}, {samples_per_window}"
            )
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("ActiveInferencePolicy: seeds is empty; expected one seed per batch row")
        self.n_sensors, self.samples_per_window = int(n_sensors), int(samples_per_window)
        self.variant = find_variant(variant)
        self.settings = parse_settings(settings, self.action_levels)
        self.model = GenerativeModel.from_settings(
            self.settings.agent, self.action_levels, self.settings.encoder.signal_levels
        )
        batch = len(self.seeds)
        n_controlled = len(self.action_levels)
        self.levels = RetainedLevels(self.action_levels, batch)
        self.steps_done = 0
        self.reduced = False
        self._before_reduction: dict[str, np.ndarray] = {}  # A just before model reduction, once done
        self._prelearned = False
        A = self.model.observation_model(self.seeds)
        self._arrays = {
            "A": A,
            "pA": self.model.observation_prior(A),
            "B": [np.broadcast_to(b, (batch,) + b.shape).copy() for b in self.model.transition_model()],
            "C": [np.broadcast_to(c, (batch,) + c.shape).copy() for c in self.model.preferences()],
            "D": [np.broadcast_to(d, (batch,) + d.shape).copy() for d in self.model.initial_beliefs()],
        }
        reduction = self.settings.schedule.model_reduction
        concentration = reduction.prior_concentration if reduction else 1.0
        self._pD = [np.full((batch, f.n_states), concentration) for f in self.model.factors]
        self._qs = [np.array(d) for d in self._arrays["D"]]
        self._n_controlled = n_controlled
        self._build_agent()
        import jax.numpy as jnp
        import jax.random as jr

        self._keys = jnp.stack([jr.PRNGKey(s) for s in self.seeds])

    # ---- the seam ---------------------------------------------------------------------

    def initial_actions(self) -> np.ndarray:
        levels = np.array(self.settings.agent.initial_levels, dtype=np.int64)
        return np.tile(levels, (len(self.seeds), 1))

    def prelearn(self, windows: np.ndarray, actions: np.ndarray) -> None:
        """Fit the standardiser, reservoirs, clusters and signal-norm percentiles on ``(T, B, N_l, N_s)``."""
        windows = np.asarray(windows, dtype=float)
        expected = (len(self.seeds), self.samples_per_window, self.n_sensors)
        if windows.ndim != 4 or windows.shape[1:] != expected:
            raise ValueError(
                f"prelearn: expected windows (T, {expected[0]}, {expected[1]}, {expected[2]}), got {windows.shape}"
            )
        actions = np.asarray(actions)
        if actions.shape != windows.shape[:2] + (self._n_controlled,):
            raise ValueError(
                f"prelearn: expected actions {windows.shape[:2] + (self._n_controlled,)} "
                f"(T, B, F) for windows {windows.shape}, got {actions.shape}"
            )
        # the encoder is fitted on the windows alone: actions only vary the responses it sees
        per_seed = np.swapaxes(windows, 0, 1)  # (B, T, N_l, N_s)
        encoder = self.settings.encoder
        self.standardizer = ChannelStandardizer().fit(per_seed)
        standardized = self.standardizer.transform(per_seed)
        self.reservoir = EchoStateReservoir(
            encoder.reservoir_size, encoder.spectral_radius, encoder.density, random_state=self.seeds
        ).fit(standardized)
        features = self.reservoir.transform(standardized)
        slots = self.settings.agent.context_slots
        self.clusters = ContextClusters(
            slots, encoder.kmeans_batch_size, encoder.kmeans_n_init, random_state=self.seeds
        ).fit(features)
        assigned = self.clusters.predict(features)
        self.signal_norm = SignalNormLevels(
            encoder.signal_levels, encoder.lower_percentile, encoder.upper_percentile
        ).fit(signal_energy(per_seed), assigned, slots)
        self._prelearned = True

    def act(self, windows: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if not self._prelearned:
            raise RuntimeError("act: call prelearn(windows, actions) before the first act()")
        windows = np.asarray(windows, dtype=float)
        batch = len(self.seeds)
        if windows.shape != (batch, self.samples_per_window, self.n_sensors):
            raise ValueError(
                f"act: expected windows ({batch}, {self.samples_per_window}, {self.n_sensors}), got {windows.shape}"
            )
        actions = self._check_actions(np.asarray(actions), "act")
        cluster, level, energy = self.encode(windows)
        reduced_actions = self.levels.to_reduced(actions, self.seeds, [f.name for f in self.model.factors])
        observations = [cluster, level - 1] + [
            actions[:, self.model.factor_index(m.name)] for m in self.model.modalities[2:]
        ]
        result = self._step(observations, reduced_actions)
        self.steps_done += 1
        report = step_report(
            self.model, self.levels, self.variant, result, self._policies(), cluster, level, energy, actions
        )
        reduction = self.settings.schedule.model_reduction
        if reduction and not self.reduced and self.steps_done == reduction.step:
            self._reduce(reduction)
            next_reduced = self._replan()
        else:
            next_reduced = np.asarray(result.action)[:, : self._n_controlled]
        return self.levels.to_original(next_reduced), report

    def snapshot(self) -> dict[str, np.ndarray]:
        """The observation model in original level indices (NaN where a state was pruned)."""
        out = {}
        A = [np.asarray(a) for a in self._agent.A]
        pA = [np.asarray(p) for p in self._agent.pA]
        for m, modality in enumerate(self.model.modalities):
            out[f"A_{modality.name}"] = self.levels.expand(A[m], list(modality.factors), offset=2)
            out[f"pA_{modality.name}"] = self.levels.expand(pA[m], list(modality.factors), offset=2)
        for f in self.model.controlled_factors:
            out[f"retained_{self.model.factors[f].name}"] = self.levels.kept[f].copy()
        out.update(self._before_reduction)
        return out

    # ---- encoding ---------------------------------------------------------------------

    def encode(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cluster index (0-based), signal level (1..6) and energy (units^2) of windows ``(B, N_l, N_s)``."""
        per_seed = windows[:, None]
        features = self.reservoir.transform(self.standardizer.transform(per_seed))
        cluster = self.clusters.predict(features)
        energy = signal_energy(per_seed)
        level = self.signal_norm.transform(energy, cluster)
        return cluster[:, 0], level[:, 0], energy[:, 0]

    # ---- the agent --------------------------------------------------------------------

    def _build_agent(self) -> None:
        from agent.aif_step import build_agent

        a = self._arrays
        self._agent = build_agent(
            a["A"],
            a["pA"],
            a["B"],
            a["C"],
            a["D"],
            self.model.A_dependencies,
            self.variant,
            self.settings.agent.gamma,
            self.settings.agent.inference_iterations,
            len(self.seeds),
            action_precision=self.settings.agent.action_precision,
        )

    def _step(self, observations: list[np.ndarray], reduced_actions: np.ndarray):
        import jax.numpy as jnp

        from agent.aif_step import step

        batch = len(self.seeds)
        actions_full = np.concatenate([reduced_actions, np.zeros((batch, 1), np.int64)], axis=1)
        keys = self._next_keys()
        reduction = self.settings.schedule.model_reduction
        result = step(
            self._agent,
            [jnp.asarray(q, jnp.float32) for q in self._qs],
            jnp.asarray(actions_full),
            jnp.asarray(self.steps_done == 0),
            [jnp.asarray(o) for o in observations],
            [jnp.asarray(p, jnp.float32) for p in self._pD],
            keys,
            jnp.asarray(self.settings.agent.learning_rate, jnp.float32),
            jnp.asarray(reduction.initial_state_learning_rate if reduction else 1.0, jnp.float32),
            **self._static_step_arguments(),
        )
        self._agent = result.agent
        self._qs = [np.asarray(q) for q in result.qs]
        self._pD = [np.asarray(p) for p in result.pD]
        return result

    def _static_step_arguments(self) -> dict[str, Any]:
        """The jitted step's static arguments (one compilation each): variant, novelty formula, action selection."""
        agent = self.settings.agent
        return {
            "variant": self.variant,
            "exact_novelty": agent.parameter_info_gain == "exact",
            "action_selection": agent.action_selection,
        }

    def _next_keys(self):
        from agent.aif_step import split_keys

        self._keys, use = split_keys(self._keys)
        return use

    def _replan(self) -> np.ndarray:
        import jax.numpy as jnp

        from agent.aif_step import plan

        *_, action = plan(
            self._agent,
            [jnp.asarray(q, jnp.float32) for q in self._qs],
            self._next_keys(),
            **self._static_step_arguments(),
        )
        return np.asarray(action)[:, : self._n_controlled]

    def _reduce(self, reduction) -> None:
        f = self.model.factor_index(reduction.factor)
        kept, _ = best_reduction(
            self._pD[f], reduction.remove, reduction.prior_concentration, reduction.removed_concentration
        )
        current = {k: [np.asarray(x) for x in getattr(self._agent, k)] for k in ("A", "pA", "B", "D")}
        # kept for the before/after figures (Fig. 4d): snapshot() reports them from now on
        self._before_reduction = {
            f"A_{m.name}_before_reduction": self.levels.expand(a, list(m.factors), offset=2)
            for m, a in zip(self.model.modalities, current["A"])
        }
        A, pA, B, D, self._qs, self._pD = prune_factor(
            f,
            kept,
            current["A"],
            current["pA"],
            self.model.A_dependencies,
            current["B"],
            current["D"],
            self._qs,
            self._pD,
        )
        self.levels.keep(f, kept)
        self._arrays = {"A": A, "pA": pA, "B": B, "C": [np.asarray(c) for c in self._agent.C], "D": D}
        self.reduced = True
        self._build_agent()

    def _check_actions(self, actions: np.ndarray, where: str) -> np.ndarray:
        batch = len(self.seeds)
        if actions.shape != (batch, self._n_controlled):
            raise ValueError(f"{where}: expected actions ({batch}, {self._n_controlled}), got {actions.shape}")
        for f, n in enumerate(self.action_levels):
            if actions[:, f].min() < 0 or actions[:, f].max() >= n:
                raise ValueError(f"{where}: actions[:, {f}] must be level indices in [0, {n}), got {actions[:, f]}")
        return actions.astype(np.int64)

    def _policies(self) -> np.ndarray:
        """The agent's policies as reduced levels of the controlled factors, ``(P, F)``."""
        return np.asarray(self._agent.policies.policy_arr)[:, 0, : self._n_controlled]
