"""ActiveInferencePolicy: the decision maker the master drives through cosim's policy seam.

Batch-first: one row per seed, all seeds stepping in lockstep through one batched pymdp
agent. The master speaks in the ORIGINAL level indices of each action factor, before and
after model reduction; the agent's reduced indices never leave this class.

``act`` is one call of the jitted window pipeline (``agent/window_pipeline.py``): the
fitted encoder and the agent's state stay on the device between calls, the host computes
the window's energy and standardisation in float64 and receives the report and the next
action. The report's keys are in docs/agent.md (``agent/step_report.py``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from pymdp.agent import Agent

from agent import esn_kernel
from agent.clustering import ContextClusters
from agent.compilation_cache import enable_compilation_cache
from agent.controller_description import (
    AgentArrays,
    AgentProgress,
    ControllerDescription,
    ControllerSettings,
    ControllerSizes,
    EncoderArrays,
    FactorArrays,
    ModalityArrays,
)
from agent.controller_description import check as check_description
from agent.cpu_threads import start_cpu_backend
from agent.device_arrays import to_device
from agent.exported_step import WindowStep
from agent.generative_model import GenerativeModel
from agent.levels import RetainedLevels
from agent.model_reduction import best_reduction, prune_factor
from agent.online_clusters import OnlineClusters
from agent.policy_state import encoder_arrays, fitted_encoder, listed, unlisted
from agent.principal_plane import principal_plane
from agent.reservoir import EchoStateReservoir
from agent.settings import CLUSTER_MODALITY, parse_settings
from agent.signal_norm import SignalNormLevels, signal_energy
from agent.standardizer import ChannelStandardizer
from agent.step_report import LevelMap, columns, host_report
from agent.surprise import empirical_prior, surprise
from agent.variants import variant as find_variant
from agent.window_pipeline import (
    Carry,
    DenseReservoir,
    Encoder,
    PipelineConfig,
    WindowInputs,
    encode,
    prelearning_features,
    reservoir_feature,
    with_learned,
)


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

    _carry: Carry  # the agent's state on the device, from one window to the next
    _agent: Agent  # pymdp's agent: its A and pA are the carry's
    _level_map: LevelMap
    _encoder: Encoder
    _reservoir_space: dict[str, np.ndarray]  # the pre-learning in its principal plane, once prelearned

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
        self.seeds = [int(s) for s in seeds]
        self.n_sensors, self.samples_per_window = int(n_sensors), int(samples_per_window)
        _check_shapes(self.action_levels, self.n_sensors, self.samples_per_window, self.seeds)
        self.variant = find_variant(variant)
        self.settings = parse_settings(settings, self.action_levels)
        self.model = GenerativeModel.from_settings(
            self.settings.agent, self.action_levels, self.settings.encoder.signal_levels
        )
        self.levels = RetainedLevels(self.action_levels, len(self.seeds))
        self.steps_done = 0
        self.reduced = False
        self._before_reduction: dict[str, np.ndarray] = {}  # A just before model reduction, once done
        self._prelearned = False
        self._online: OnlineClusters | None = None  # with novelty detection on, once prelearned
        self._n_controlled = len(self.action_levels)
        self._identity_factors = [self.model.factor_index(m.name) for m in self.model.modalities[2:]]
        enable_compilation_cache()  # before the process's first compilation
        start_cpu_backend()  # one compute thread (agent/cpu_threads.py), before JAX's first use
        arrays, pD, keys = self._initial_model()
        self._build(arrays, [np.array(d) for d in arrays["D"]], pD, keys, first=True)
        self._columns = columns(self.model, self.action_levels)  # the report's float columns, as packed
        reduction = self.settings.schedule.model_reduction
        self._config = PipelineConfig(
            self.model,
            self.variant,
            self.action_levels,
            self.settings.agent.parameter_info_gain == "exact",
            self.settings.agent.action_selection,
            self.settings.agent.learning_rate,
            reduction.initial_state_learning_rate if reduction else 1.0,
            self.settings.agent.inference_tolerance,
        )
        self._window_step = WindowStep(self._config)  # read back from disk instead of traced, where it can be

    def _initial_model(self) -> tuple[dict[str, list[np.ndarray]], list[np.ndarray], np.ndarray]:
        """A, pA, B, C, D per seed (noise drawn per seed), the initial-state counts pD and the seeds' keys."""
        import jax.random as jr

        batch = len(self.seeds)
        A = self.model.observation_model(self.seeds)
        arrays = {
            "A": A,
            "pA": self.model.observation_prior(A),
            "B": [np.broadcast_to(b, (batch,) + b.shape).copy() for b in self.model.transition_model()],
            "C": [np.broadcast_to(c, (batch,) + c.shape).copy() for c in self.model.preferences()],
            "D": [np.broadcast_to(d, (batch,) + d.shape).copy() for d in self.model.initial_beliefs()],
        }
        reduction = self.settings.schedule.model_reduction
        concentration = reduction.prior_concentration if reduction else 1.0
        pD = [np.full((batch, f.n_states), concentration) for f in self.model.factors]
        keys = np.stack([np.asarray(jr.PRNGKey(s)) for s in self.seeds])
        return arrays, pD, keys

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
        reservoir = self.device_reservoir()
        features = self.prelearning_features(reservoir, standardized)
        slots = self.settings.agent.context_slots
        self.clusters = ContextClusters(
            slots, encoder.kmeans_batch_size, encoder.kmeans_n_init, random_state=self.seeds
        ).fit(features)
        assigned = self.clusters.predict(features)
        points, centroids = principal_plane(features, self.clusters.centroids_)  # for the report's Fig. 5c
        self._reservoir_space = {"points": points, "centroids": centroids}
        self.signal_norm = SignalNormLevels(
            encoder.signal_levels, encoder.lower_percentile, encoder.upper_percentile
        ).fit(signal_energy(per_seed), assigned, slots)
        centroids = self.clusters.centroids_
        novelty = self.settings.agent.novelty
        if novelty.enabled:
            self._online = OnlineClusters(novelty, self.clusters, features, assigned, self.signal_norm)
            centroids = self._online.clusters.centroids_  # allocated at the bound, the reserve ones FAR
        self._encoder = Encoder(reservoir, to_device(centroids, np.float32))
        self._prelearned = True

    def device_reservoir(self) -> esn_kernel.PackedReservoir | DenseReservoir:
        """The fitted reservoirs as device arrays, in the native kernel's layout where it runs."""
        w_in, w_rec = self.reservoir.input_weights_, self.reservoir.recurrent_weights_
        if esn_kernel.available():
            return esn_kernel.on_device(esn_kernel.pack(w_in, w_rec))
        return DenseReservoir(to_device(w_in), to_device(w_rec))

    def prelearning_features(
        self, reservoir: esn_kernel.PackedReservoir | DenseReservoir, standardized: np.ndarray
    ) -> np.ndarray:
        """Features ``(B, T, N)`` of the pre-learning's windows, by the arithmetic ``act()`` uses.

        The native kernel where it runs (8 or 16 windows at a time, the same bits as one by one),
        so that the centroids are fitted on the very features they are later compared with.
        """
        return np.asarray(prelearning_features(reservoir, np.asarray(standardized, np.float32)))

    def act(self, windows: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if not self._prelearned:
            raise RuntimeError("act: call prelearn(windows, actions) before the first act()")
        windows = self._check_windows(windows, "act")
        actions = self._check_actions(np.asarray(actions), "act")
        energy = signal_energy(windows)
        names = [f.name for f in self.model.factors]
        reduced = self.levels.to_reduced(actions, self.seeds, names) if self.reduced else actions
        inputs = self._inputs(windows, energy, actions, reduced)
        before = self._before_window(reduced) if self._online is not None else None
        self._carry, outputs = self._window_step(self._carry, self._agent, self._encoder, self._level_map, inputs)
        # one np.asarray per output: jax.device_get's tree walk and asynchronous copies cost
        # 0.2 ms a window for these three small arrays, ten times the copies themselves
        floats, observed, next_actions = (np.asarray(output) for output in outputs)
        self.steps_done += 1
        report = host_report(self.model, self._columns, floats, observed, energy, actions)
        if before is not None:
            report |= self._recluster(inputs.standardized, energy)
            A, prior = before
            report["novelty_surprise"] = surprise(
                A, [observed[:, 0], observed[:, 1] - 1], prior, self._learned_dependencies
            )
        next_actions = next_actions.astype(np.int64)
        reduction = self.settings.schedule.model_reduction
        if reduction and not self.reduced and self.steps_done == reduction.step:
            self._reduce(reduction)
            next_actions = self.levels.to_original(self._replan())
        return next_actions, report

    def report_template(self) -> dict[str, np.ndarray]:
        """Zeros keyed, shaped and typed as every ``act`` report, in its order (the step log's
        schema from the first part on: cosim.policy.protocol)."""
        batch = len(self.seeds)
        width = sum(int(np.prod(shape)) for _, shape in self._columns)
        floats = np.zeros((batch, width), np.float32)
        observed = np.zeros((batch, 2), np.int64)
        actions = np.zeros((batch, self._n_controlled), np.int64)
        report = host_report(self.model, self._columns, floats, observed, np.zeros(batch), actions)
        if self.settings.agent.novelty.enabled:
            report |= OnlineClusters.template(batch) | {"novelty_surprise": np.zeros(batch)}
        return report

    def snapshot(self) -> dict[str, np.ndarray]:
        """The observation model in original level indices (NaN where a state was pruned)."""
        out = {}
        A = [np.asarray(a) for a in self._carry.A]
        pA = [np.asarray(p) for p in self._carry.pA]
        for m, modality in enumerate(self.model.modalities):
            out[f"A_{modality.name}"] = self.levels.expand(A[m], list(modality.factors), offset=2)
            out[f"pA_{modality.name}"] = self.levels.expand(pA[m], list(modality.factors), offset=2)
        for f in self.model.controlled_factors:
            out[f"retained_{self.model.factors[f].name}"] = self.levels.kept[f].copy()
        out.update(self._before_reduction)
        return out

    def reservoir_space(self) -> dict[str, np.ndarray]:
        """The pre-learning windows' reservoir features ``points`` ``(B, T, 2)`` and the k-means
        ``centroids`` ``(B, K, 2)`` in the features' principal plane (agent/principal_plane.py)."""
        if not self._prelearned:
            raise RuntimeError("reservoir_space: call prelearn(windows, actions) first")
        return dict(self._reservoir_space)

    def saved_state(self) -> dict[str, np.ndarray] | None:
        """Everything ``act`` reads and changes, as named arrays (a run's checkpoint, agent/policy_state.py);
        None before ``prelearn`` and with novelty detection on (its online clusters are not saved)."""
        import jax

        if not self._prelearned or self._online is not None:
            return None
        carry = jax.device_get(self._carry)
        arrays = encoder_arrays(self.standardizer, self.reservoir, self.clusters, self.signal_norm)
        arrays |= {"steps_done": np.array(self.steps_done), "reduced": np.array(self.reduced)}
        arrays |= {"keys": np.asarray(carry.keys), "first": np.asarray(carry.first)}
        arrays |= {f"space_{key}": value for key, value in self._reservoir_space.items()}
        arrays |= listed("kept", self.levels.kept)
        for name in ("A", "pA", "B", "C", "D"):
            arrays |= listed(f"model_{name}", self._arrays[name])
        for name in ("A", "pA", "qs", "pD"):
            arrays |= listed(f"carry_{name}", getattr(carry, name))
        return arrays | {f"before_{key}": value for key, value in self._before_reduction.items()}

    def restore_state(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Put this policy, just built, in the state ``saved_state`` gave: ``act`` then goes on bit for
        bit as it would have. ValueError (or KeyError) for arrays that do not fit this agent."""
        import jax

        if self._prelearned or self.settings.agent.novelty.enabled:
            raise ValueError("restore_state: only a policy just built, without novelty detection, is restored")
        fitted = fitted_encoder(
            arrays, self.settings.encoder, self.settings.agent.context_slots, self.seeds, self.n_sensors
        )
        self.standardizer, self.reservoir, self.clusters, self.signal_norm = fitted
        self._reservoir_space = {key: arrays[f"space_{key}"] for key in ("points", "centroids")}
        kept = unlisted(arrays, "kept")
        if len(kept) != len(self.levels.kept) or any(k.shape[0] != len(self.seeds) for k in kept):
            raise ValueError(f"kept: {len(kept)} factors' levels, expected {len(self.levels.kept)}")
        self.levels.kept = [np.asarray(k, np.int64) for k in kept]
        self.steps_done, self.reduced = int(arrays["steps_done"]), bool(arrays["reduced"])
        self._before_reduction = {key[7:]: value for key, value in arrays.items() if key.startswith("before_")}
        model = {name: unlisted(arrays, f"model_{name}") for name in ("A", "pA", "B", "C", "D")}
        carry = {name: unlisted(arrays, f"carry_{name}") for name in ("A", "pA", "qs", "pD")}
        _check_carry(model, carry, len(self.seeds))
        self._build(model, carry["qs"], carry["pD"], arrays["keys"], first=bool(arrays["first"]))
        learned = self._carry._replace(A=[to_device(a) for a in carry["A"]], pA=[to_device(p) for p in carry["pA"]])
        self._carry = jax.device_put(learned, jax.devices()[0])
        self._encoder = Encoder(self.device_reservoir(), to_device(self.clusters.centroids_, np.float32))
        self._prelearned = True
        if not self.reduced:  # the description's checks know the unreduced agent's shapes
            for description in self.controller_descriptions():
                check_description(description)

    def controller_descriptions(self) -> list[ControllerDescription]:
        """Each seed's fitted encoder, generative model, settings and sizes (agent/controller_description.py)."""
        import jax

        if not self._prelearned:
            raise RuntimeError("controller_descriptions: call prelearn(windows, actions) first; nothing is fitted yet")
        carry = jax.device_get(self._carry)
        learned = self.steps_done > 0 or self.reduced
        A = [np.asarray(a) for a in (carry.A if learned else self._arrays["A"])]
        pA = [np.asarray(p) for p in (carry.pA if learned else self._arrays["pA"])]
        settings = self._controller_settings()
        keys = np.asarray(carry.keys, np.uint32)
        return [
            ControllerDescription(
                ControllerSizes(seed, self.n_sensors, self.samples_per_window, self.action_levels),
                settings,
                AgentProgress(self.steps_done, self.reduced, bool(carry.first), keys[b].copy()),
                self._encoder_arrays(b),
                self._agent_arrays(b, carry, A, pA),
            )
            for b, seed in enumerate(self.seeds)
        ]

    def _controller_settings(self) -> ControllerSettings:
        agent, variant = self.settings.agent, self.variant
        return ControllerSettings(
            variant=variant.name,
            use_utility=variant.use_utility,
            use_state_info_gain=variant.use_states_info_gain,
            use_parameter_info_gain=variant.use_param_info_gain,
            learn=variant.learn,
            random_actions=variant.random_actions,
            gamma=agent.gamma,
            action_precision=agent.action_precision,
            learning_rate=agent.learning_rate,
            inference_iterations=agent.inference_iterations,
            inference_tolerance=agent.inference_tolerance,
            parameter_info_gain=agent.parameter_info_gain,
            action_selection=agent.action_selection,
            initial_levels=tuple(agent.initial_levels or ()),  # parse_settings fills them
            model_reduction=self.settings.schedule.model_reduction is not None,
            experiment_settings=json.dumps(self.settings.model_dump(mode="json"), sort_keys=True),
        )

    def _encoder_arrays(self, b: int) -> EncoderArrays:
        """Row ``b``'s fitted encoder."""
        norm = self.signal_norm
        return EncoderArrays(
            standardizer_mean=self.standardizer.mean_[b],
            standardizer_scale=self.standardizer.scale_[b],
            reservoir_input_weights=self.reservoir.input_weights_[b],
            reservoir_recurrent_weights=self.reservoir.recurrent_weights_[b],
            cluster_centroids=self.clusters.centroids_[b],
            signal_levels=norm.n_levels,
            signal_lower=norm.lower_[b],
            signal_upper=norm.upper_[b],
            signal_overall_lower=float(norm.overall_lower_[b]),
            signal_overall_upper=float(norm.overall_upper_[b]),
        )

    def _agent_arrays(self, b: int, carry: Carry, A: list[np.ndarray], pA: list[np.ndarray]) -> AgentArrays:
        """Row ``b``'s generative model and beliefs, factors and modalities in pymdp's order."""
        arrays = self._arrays
        factors = tuple(
            FactorArrays(
                factor.name,
                np.asarray(arrays["B"][f][b]),
                np.asarray(arrays["D"][f][b]),
                np.asarray(carry.pD[f][b]),
                np.asarray(carry.qs[f][b]),
            )
            for f, factor in enumerate(self.model.factors)
        )
        modalities = tuple(
            ModalityArrays(
                modality.name,
                modality.learned,
                tuple(modality.factors),
                A[m][b],
                pA[m][b],
                np.asarray(arrays["C"][m][b]),
            )
            for m, modality in enumerate(self.model.modalities)
        )
        return AgentArrays(factors, modalities, self._policies())

    # ---- encoding ---------------------------------------------------------------------

    def encode(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cluster index (0-based), signal level (1..6) and energy (units^2) of windows ``(B, N_l, N_s)``."""
        windows = self._check_windows(windows, "encode")
        energy = signal_energy(windows)
        no_actions = np.zeros((len(self.seeds), self._n_controlled), np.int64)
        cluster, level = encode(self._encoder, self._inputs(windows, energy, no_actions, no_actions))
        return np.asarray(cluster).astype(np.int64), np.asarray(level).astype(np.int64), energy

    def _inputs(self, windows: np.ndarray, energy: np.ndarray, actions: np.ndarray, reduced: np.ndarray):
        """The host's part of a window (float64, as the step log records it) for the device."""
        return WindowInputs(
            self.standardizer.transform(windows[:, None])[:, 0].astype(np.float32),
            self.signal_norm.levels_by_cluster(energy).astype(np.int32),
            actions[:, self._identity_factors].astype(np.int32),
            reduced.astype(np.int32),
        )

    def _before_window(self, reduced: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """A of the learned modalities and the empirical prior, before this window: its surprise's terms."""
        import jax

        A, qs, first = jax.device_get((self._carry.A[:2], self._carry.qs, self._carry.first))
        context_action = np.zeros((len(self.seeds), 1), np.int64)  # the context factor's one control
        applied = np.concatenate([reduced, context_action], axis=1)
        return list(A), empirical_prior(self._arrays["B"], qs, applied, self._arrays["D"], bool(first))

    @property
    def _learned_dependencies(self) -> list[list[int]]:
        return self.model.A_dependencies[:2]  # context_cluster, signal_norm

    def _recluster(self, standardized: np.ndarray, energy: np.ndarray) -> dict[str, np.ndarray]:
        """The window's novelty columns; the seeds it triggered get a cluster, and an outcome in A."""
        import jax

        assert self._online is not None
        feature = np.asarray(reservoir_feature(self._encoder, standardized))
        columns, grown = self._online.observe(feature, energy)
        if grown:
            carry = jax.device_get(self._carry)
            m = [modality.name for modality in self.model.modalities].index(CLUSTER_MODALITY)
            pA, A = self._online.grown_counts(self.model, carry.pA[m], carry.A[m], grown, self.seeds)
            self._carry = jax.device_put(
                carry._replace(
                    A=[A if i == m else a for i, a in enumerate(carry.A)],
                    pA=[pA if i == m else p for i, p in enumerate(carry.pA)],
                ),
                jax.devices()[0],
            )
            self._encoder = self._encoder._replace(centroids=to_device(self._online.clusters.centroids_, np.float32))
        return columns

    # ---- the agent --------------------------------------------------------------------

    def _build(self, arrays: dict, qs: list, pD: list, keys: np.ndarray, first: bool) -> None:
        """The pymdp agent and its carry on the device, and the level map of the current (reduced) levels."""
        import jax

        from agent.aif_step import build_agent

        self._arrays = arrays
        self._agent = build_agent(
            arrays["A"],
            arrays["pA"],
            arrays["B"],
            arrays["C"],
            arrays["D"],
            self.model.A_dependencies,
            self.variant,
            self.settings.agent.gamma,
            self.settings.agent.inference_iterations,
            len(self.seeds),
            action_precision=self.settings.agent.action_precision,
        )
        carry = Carry(
            self._agent.A,
            self._agent.pA,
            [to_device(q, np.float32) for q in qs],
            [to_device(p, np.float32) for p in pD],
            to_device(keys),
            to_device(first),
        )
        # committed to the device, as every later carry (the step's output) is: jit keys its
        # compilations on that too, and an uncommitted first carry cost a second one (0.13 s)
        self._carry = jax.device_put(carry, jax.devices()[0])
        self._level_map = LevelMap(
            tuple(to_device(kept, np.int32) for kept in self.levels.kept),
            to_device(self.levels.policy_index(self._policies()), np.int32),
        )

    def _planning_arguments(self) -> dict[str, Any]:
        """``plan``'s static arguments (one compilation each): variant, novelty formula, action selection."""
        agent = self.settings.agent
        return {
            "variant": self.variant,
            "exact_novelty": agent.parameter_info_gain == "exact",
            "action_selection": agent.action_selection,
        }

    def _static_step_arguments(self) -> dict[str, Any]:
        """The jitted step's static arguments: planning's and inference's stopping tolerance."""
        return self._planning_arguments() | {"inference_tolerance": self.settings.agent.inference_tolerance}

    def step_arguments(self) -> tuple[Agent, Carry, dict[str, Any]]:
        """pymdp's agent with the learned A and pA, the carry and the static arguments: what
        ``agent.aif_step.step`` takes now besides a window's observations, actions and learning
        rates (benchmarks/agent_step.py times the step alone with them)."""
        return with_learned(self._agent, self._carry), self._carry, self._static_step_arguments()

    def _replan(self) -> np.ndarray:
        """The next action (reduced levels) of the agent just reduced, from the current beliefs."""
        from agent.aif_step import plan, split_keys

        keys, use = split_keys(self._carry.keys)
        self._carry = self._carry._replace(keys=keys)
        agent = with_learned(self._agent, self._carry)
        *_, action = plan(agent, self._carry.qs, use, **self._planning_arguments())
        return np.asarray(action)[:, : self._n_controlled]

    def _reduce(self, reduction) -> None:
        import jax

        carry = jax.device_get(self._carry)
        f = self.model.factor_index(reduction.factor)
        kept, _ = best_reduction(
            carry.pD[f], reduction.remove, reduction.prior_concentration, reduction.removed_concentration
        )
        agent = with_learned(self._agent, carry)
        current = {k: [np.asarray(x) for x in getattr(agent, k)] for k in ("A", "pA", "B", "C", "D")}
        # kept for the before/after figures (Fig. 4d): snapshot() reports them from now on
        self._before_reduction = {
            f"A_{m.name}_before_reduction": self.levels.expand(a, list(m.factors), offset=2)
            for m, a in zip(self.model.modalities, current["A"])
        }
        A, pA, B, D, qs, pD = prune_factor(
            f,
            kept,
            current["A"],
            current["pA"],
            self.model.A_dependencies,
            current["B"],
            current["D"],
            [np.asarray(q) for q in carry.qs],
            [np.asarray(p) for p in carry.pD],
        )
        self.levels.keep(f, kept)
        self.reduced = True
        self._build({"A": A, "pA": pA, "B": B, "C": current["C"], "D": D}, qs, pD, carry.keys, first=False)

    def _check_windows(self, windows: np.ndarray, where: str) -> np.ndarray:
        windows = np.asarray(windows, dtype=float)
        expected = (len(self.seeds), self.samples_per_window, self.n_sensors)
        if windows.shape != expected:
            raise ValueError(f"{where}: expected windows {expected}, got {windows.shape}")
        return windows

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


def _check_carry(model: dict[str, list[np.ndarray]], carry: dict[str, list[np.ndarray]], batch: int) -> None:
    """The saved agent's arrays: A, pA of one shape per modality, the beliefs and counts per factor
    shaped as D, every one finite and leading with the batch."""
    if len(model["A"]) != len(model["pA"]) or len(model["A"]) != len(model["C"]) or len(model["B"]) != len(model["D"]):
        raise ValueError("model: A, pA, C per modality and B, D per factor do not match in number")
    pairs = [("A", "A"), ("pA", "A"), ("A", "pA"), ("qs", "D"), ("pD", "D")]
    for name, like in pairs:
        saved, reference = carry[name] if name in carry else model[name], model[like]
        if len(saved) != len(reference) or any(s.shape != r.shape for s, r in zip(saved, reference)):
            shapes = [s.shape for s in saved]
            raise ValueError(f"carry_{name}: shapes {shapes}, expected {[r.shape for r in reference]}")
    named = [
        (f"{kind}_{name}.{i}", a)
        for kind, part in (("model", model), ("carry", carry))
        for name, arrays in part.items()
        for i, a in enumerate(arrays)
    ]
    for name, array in named:
        if array.ndim == 0 or array.shape[0] != batch or not np.isfinite(array).all():
            raise ValueError(f"{name}: shape {array.shape}, expected ({batch}, ...) of finite values")


def _check_shapes(action_levels: tuple[int, ...], n_sensors: int, samples_per_window: int, seeds: list[int]) -> None:
    if not action_levels or any(n < 2 for n in action_levels):
        raise ValueError(f"ActiveInferencePolicy: action_levels must list >= 2 levels per factor, got {action_levels}")
    if n_sensors < 1 or samples_per_window < 1:
        raise ValueError(
            f"ActiveInferencePolicy: expected n_sensors, samples_per_window >= 1, got {n_sensors}, {samples_per_window}"
        )
    if not seeds:
        raise ValueError("ActiveInferencePolicy: seeds is empty; expected one seed per batch row")
