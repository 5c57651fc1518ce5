"""Recorded windows through the controller FMU (fmpy) and through agent/'s own code in float64.

``fmu_replay`` feeds a run's windows to an exported controller FMU one sample per
``fmi2DoStep`` and reads, after each window, its action, observations, beliefs, EFE terms
and Dirichlet counts. ``float64_reference`` does the same windows with the agent's code
(``agent.reservoir.dense_features``, ``agent.signal_norm.SignalNormLevels``,
``agent.aif_step.build_agent`` and ``step``) on the same stored controller description, under
``jax.enable_x64``: the agent's math in float64, independent of the C code. Both return
``{name: (T, ...)}`` with the same names.
"""

from __future__ import annotations

import itertools
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from agent.controller_description import ControllerDescription

TERMS = ("efe_utility", "efe_state_info_gain", "efe_parameter_info_gain")


class ControllerSlave:
    """An exported controller FMU through fmpy, FMI 2.0 (FMU2Slave) or 3.0 (FMU3Slave), by type name."""

    def __init__(self, fmu: Path, parameters: dict[str, int | float]) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.description = read_model_description(str(fmu))
        self.fmi3 = self.description.fmiVersion.startswith("3")
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.folder = extract(str(fmu), tempfile.mkdtemp(prefix="controller-replay-"))
        kind = FMU3Slave if self.fmi3 else FMU2Slave
        self.slave = kind(
            guid=self.description.guid,
            unzipDirectory=self.folder,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName="controller",
        )
        self.slave.instantiate()
        if self.fmi3:
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        for name, value in parameters.items():
            self.set([name], [value])
        self.slave.exitInitializationMode()

    def _access(self, verb: str, name: str):
        kind = self.variables[name].type
        if not self.fmi3:
            return getattr(self.slave, verb + kind)
        suffix = {"Enumeration": "Int64", "Boolean": "Boolean"}.get(kind, kind)
        return getattr(self.slave, verb + suffix)

    def set(self, names: list[str], values: list) -> None:
        refs = [self.variables[n].valueReference for n in names]
        if self.variables[names[0]].type == "Boolean":
            values = [bool(v) for v in values]
        self._access("set", names[0])(refs, values)

    def get(self, names: list[str]) -> list:
        return self._access("get", names[0])([self.variables[n].valueReference for n in names])

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()
            shutil.rmtree(self.folder, ignore_errors=True)


def fmu_replay(fmu: Path, windows: np.ndarray, step, parameters: dict[str, int | float]) -> dict:
    """The FMU's outputs and counts after each of ``windows`` ``(T, N_l, N_s)``.

    ``step`` (s) is the communication step, or a list of steps taken in turn; the FMU is
    FMI 2.0 or 3.0 (``parameters`` by name, in the FMU's types).
    """
    steps = itertools.cycle(step if isinstance(step, list) else [step])
    fmu_slave = ControllerSlave(fmu, parameters)
    variables = fmu_slave.variables
    sensors = [name for name, v in variables.items() if v.causality == "input"]
    levels = [name for name in variables if name.endswith("_level") and variables[name].causality == "output"]
    groups: dict[str, list[str]] = {}
    for name in variables:  # "belief_context[2]" -> group "belief_context"; order of the description = index order
        match = re.fullmatch(r"(.+)\[[0-9,]+\]", name)
        if match:
            groups.setdefault(match.group(1), []).append(name)
    out: dict[str, list] = {}
    get = fmu_slave.get
    try:
        time = 0.0
        for window in windows:
            for sample in window:
                fmu_slave.set(sensors, [float(x) for x in sample])
                h = next(steps)
                fmu_slave.slave.doStep(time, h)
                time += h
            row = {
                "action": get(levels),
                "cluster": get(["context_cluster"])[0],
                "signal_norm": get(["signal_norm"])[0],
                "signal_energy": get(["signal_energy"])[0],
                "windows": get(["windows"])[0],
                **{f"chosen_{t}": get([f"chosen_{t}"])[0] for t in (*TERMS, "efe")},
                **{group: get(names) for group, names in groups.items()},
            }
            for key, value in row.items():
                out.setdefault(key, []).append(np.asarray(value))
    finally:
        fmu_slave.close()
    return {key: np.stack(values) for key, values in out.items()}


def _float64_agent(controller: ControllerDescription):
    """The stored agent as pymdp's Agent in float64 (call under ``jax.enable_x64``)."""
    import jax.numpy as jnp

    from agent.aif_step import build_agent
    from agent.variants import variant

    factors, modalities, settings = controller.agent.factors, controller.agent.modalities, controller.settings
    return build_agent(
        [m.A[None] for m in modalities],
        [m.pA[None] for m in modalities],
        [f.B[None] for f in factors],
        [m.C[None] for m in modalities],
        [f.D[None] for f in factors],
        [list(m.dependencies) for m in modalities],
        variant(settings.variant),
        settings.gamma,
        settings.inference_iterations,
        1,
        action_precision=settings.action_precision,
        dtype=jnp.float64,
    )


def _float64_encoder(controller: ControllerDescription):
    """``window (N_l, N_s) -> (cluster, level)`` with the agent's encoder pieces, in float64."""
    import jax
    import jax.numpy as jnp

    from agent.reservoir import dense_features
    from agent.signal_norm import SignalNormLevels, signal_energy

    encoder = controller.encoder
    levels = SignalNormLevels(encoder.signal_levels)
    levels.lower_, levels.upper_ = encoder.signal_lower[None], encoder.signal_upper[None]
    features = jax.jit(dense_features)
    w_in = jnp.asarray(encoder.reservoir_input_weights[None], jnp.float64)
    w_rec = jnp.asarray(encoder.reservoir_recurrent_weights[None], jnp.float64)

    def encode(window: np.ndarray) -> tuple[int, int]:
        standardized = (window - encoder.standardizer_mean) / encoder.standardizer_scale
        feature = np.asarray(features(jnp.asarray(standardized[None, None]), w_in, w_rec))[0, 0]
        cluster = int(np.argmin(((feature - encoder.cluster_centroids) ** 2).sum(axis=1)))
        return cluster, int(levels.levels_by_cluster(signal_energy(window[None]))[0, cluster])

    return encode


def float64_reference(controller: ControllerDescription, windows: np.ndarray) -> dict:
    """agent/'s window pipeline, piece by piece, in float64, from the stored description: argmax, learning on."""
    import jax
    import jax.numpy as jnp

    from agent.aif_step import step
    from agent.compilation_cache import enable_compilation_cache
    from agent.signal_norm import signal_energy
    from agent.variants import variant

    factors = [f.name for f in controller.agent.factors]
    modalities = [m.name for m in controller.agent.modalities]
    settings = controller.settings
    n_controlled = len(controller.sizes.action_levels)
    identity = [factors.index(m.name) for m in controller.agent.modalities if not m.learned]
    out: dict[str, list] = {}
    enable_compilation_cache()  # the float64 compilation, once per machine
    with jax.enable_x64(True):
        agent, encode = _float64_agent(controller), _float64_encoder(controller)
        qs = [jnp.asarray(f.D[None], jnp.float64) for f in controller.agent.factors]
        pD = [jnp.asarray(f.pD[None], jnp.float64) for f in controller.agent.factors]
        applied = np.asarray(settings.initial_levels, np.int64)
        key = jax.random.PRNGKey(controller.sizes.seed)[None]
        for t, window in enumerate(windows):
            cluster, level = encode(window)
            observations = [cluster, level - 1] + [int(applied[f]) for f in identity]
            result = step(
                agent,
                qs,
                jnp.asarray(np.append(applied, 0)[None]),
                jnp.asarray(t == 0),
                [jnp.asarray([o]) for o in observations],
                pD,
                key,
                jnp.asarray(settings.learning_rate, jnp.float64),
                jnp.asarray(1.0, jnp.float64),
                variant=variant(settings.variant),
                exact_novelty=settings.parameter_info_gain == "exact",
                action_selection="argmax",
                inference_tolerance=settings.inference_tolerance,
            )
            agent, qs, pD = result.agent, result.qs, result.pD
            applied = np.asarray(result.action)[0, :n_controlled]
            row = {"action": applied, "cluster": cluster, "signal_norm": level, "signal_energy": signal_energy(window)}
            row.update({f"belief_{f}": np.asarray(q[0]) for f, q in zip(factors, qs)})
            row.update({term: np.asarray(getattr(result, term.removeprefix("efe_"))[0]) for term in TERMS})
            row.update({f"pA_{m}": np.asarray(p[0]).ravel() for m, p in zip(modalities, agent.pA)})
            for name, value in row.items():
                out.setdefault(name, []).append(np.asarray(value))
    return {name: np.stack(values) for name, values in out.items()}
