"""One seed's fitted controller as typed values, and its one file format (``controller/seed_<S>.npz``).

After ``prelearn`` the agent of one seed is fully described by arrays and settings: the
encoder (the standardiser's mean and std per channel, the reservoir's W_i and W_r as the
float32 the agent uses, the k-means centroids, the signal-norm percentiles of every
cluster and of all windows), the agent (per factor B, D, the initial-state counts pD and
the current beliefs; per modality A, its Dirichlet counts pA, C, its factors; the
policies), the settings, the sizes, and how far the agent has come. The policy builds one
``ControllerDescription`` per seed (``ActiveInferencePolicy.controller_descriptions``);
``cogmech export-controller`` loads it back with ``load`` and hands it to fmu_build, which
reads it through its own structural type (``fmu_build/controller_codegen.py``). This
module imports nothing of the policy.

The file is a plain ``numpy.savez``, readable without cogmech: every scalar and array
field under its own name, and per factor or modality ``<field>_<name>`` (``A_context_cluster``,
``B_mass_position``, ...) with the names in ``factor_names`` and ``modality_names``
(docs/controller_fmu.md lists the keys). ``FORMAT_VERSION`` changes whenever a key does.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np

FORMAT_VERSION = 2  # 1: the flat dictionary of agent/controller_state.py, before the typed description


@dataclass(frozen=True)
class ControllerSizes:
    """Which seed, and the shapes the environment gives the controller."""

    seed: int
    n_sensors: int  # N_s channels per sample
    samples_per_window: int  # N_l, the run's window
    action_levels: tuple[int, ...]  # levels per controlled factor, in the master's order


@dataclass(frozen=True)
class ControllerSettings:
    """The variant's switches and the agent's numbers (agent/settings.py), as the run used them."""

    variant: str
    use_utility: bool
    use_state_info_gain: bool
    use_parameter_info_gain: bool
    learn: bool
    random_actions: bool
    gamma: float  # policy precision
    action_precision: float  # alpha of the action selection
    learning_rate: float  # of A's Dirichlet counts
    inference_iterations: int
    inference_tolerance: float
    parameter_info_gain: str  # "spm" or "exact"
    action_selection: str  # "sample", "argmax" or "sample_policy"
    initial_levels: tuple[int, ...]  # the levels applied before the first window
    model_reduction: bool  # whether the settings schedule Bayesian model reduction
    experiment_settings: str  # the experiment's encoder, agent and schedule sections, JSON


@dataclass(frozen=True)
class AgentProgress:
    """How far the agent has come when it was described."""

    steps_done: int  # windows acted on
    reduced: bool  # model reduction done
    first_window: bool  # the next window's prior is D


@dataclass(frozen=True)
class EncoderArrays:
    """The fitted encoder of one seed: window (N_l, N_s) -> (context cluster, signal-norm level)."""

    standardizer_mean: np.ndarray  # (N_s,) in the sensors' units
    standardizer_scale: np.ndarray  # (N_s,)
    reservoir_input_weights: np.ndarray  # W_i (N, N_s), float32
    reservoir_recurrent_weights: np.ndarray  # W_r (N, N), float32
    cluster_centroids: np.ndarray  # (K, N)
    signal_levels: int  # N_g
    signal_lower: np.ndarray  # (K,) the lower percentile of E(U) per cluster, units^2
    signal_upper: np.ndarray  # (K,)
    signal_overall_lower: float  # of all windows: what a cluster without a window got
    signal_overall_upper: float


@dataclass(frozen=True)
class FactorArrays:
    """One hidden-state factor: the controlled ones first, then the context (pymdp's order)."""

    name: str
    B: np.ndarray  # (states, states, controls)
    D: np.ndarray  # (states,)
    pD: np.ndarray  # (states,) initial-state counts
    belief: np.ndarray  # (states,) the current q


@dataclass(frozen=True)
class ModalityArrays:
    """One observation modality: the encoder's two (learned), then one identity modality per controlled factor."""

    name: str
    learned: bool
    dependencies: tuple[int, ...]  # its factors, ascending
    A: np.ndarray  # (outcomes, states of its factors...)
    pA: np.ndarray  # A's Dirichlet counts, same shape
    C: np.ndarray  # (outcomes,) log preferences


@dataclass(frozen=True)
class AgentArrays:
    """The generative model and the beliefs. A and pA are the agent's current, learned ones after
    ``act``; before, the float64 arrays the agent was built from (its device copies are float32)."""

    factors: tuple[FactorArrays, ...]
    modalities: tuple[ModalityArrays, ...]
    policies: np.ndarray  # (P, n_controlled) level of each controlled factor per policy


@dataclass(frozen=True)
class ControllerDescription:
    """One seed's fitted controller: what a native controller needs to act as the agent does."""

    sizes: ControllerSizes
    settings: ControllerSettings
    progress: AgentProgress
    encoder: EncoderArrays
    agent: AgentArrays

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's named arrays (module docstring)."""
        out = {"format_version": np.array(FORMAT_VERSION), "policies": np.asarray(self.agent.policies)}
        for part in (self.sizes, self.settings, self.progress, self.encoder):
            out.update(_encode(part))
        for group, items in (("factor", self.agent.factors), ("modality", self.agent.modalities)):
            out[f"{group}_names"] = np.array([item.name for item in items])
            for item in items:
                out.update({f"{key}_{item.name}": value for key, value in _encode(item).items() if key != "name"})
        return out

    def save(self, path: str | Path) -> None:
        """Write the file to ``path`` as it is named (numpy would append ``.npz`` to a name)."""
        with open(path, "wb") as file:
            np.savez(file, **self.arrays())  # type: ignore[arg-type]  # numpy's stubs type the keywords as bool


def load(path: str | Path) -> ControllerDescription:
    """The description a run stored; a ValueError names a file of another format version."""
    with np.load(path) as stored:
        arrays = {key: stored[key] for key in stored.files}
    version = int(arrays.get("format_version", 0))
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: controller file format {version}, expected {FORMAT_VERSION}; run pre-learning again")
    return ControllerDescription(
        _decode(ControllerSizes, arrays.__getitem__),
        _decode(ControllerSettings, arrays.__getitem__),
        _decode(AgentProgress, arrays.__getitem__),
        _decode(EncoderArrays, arrays.__getitem__),
        AgentArrays(
            tuple(_decode_named(FactorArrays, name, arrays) for name in arrays["factor_names"]),
            tuple(_decode_named(ModalityArrays, name, arrays) for name in arrays["modality_names"]),
            arrays["policies"],
        ),
    )


def _encode(part: Any) -> dict[str, np.ndarray]:
    return {field.name: np.asarray(getattr(part, field.name)) for field in fields(part)}


def _decode(kind: type, array_of: Callable[[str], np.ndarray]) -> Any:
    hints = get_type_hints(kind)
    return kind(**{field.name: _value(hints[field.name], array_of(field.name)) for field in fields(kind)})


def _decode_named(kind: type, name: np.ndarray, arrays: Mapping[str, np.ndarray]) -> Any:
    return _decode(kind, lambda field: name if field == "name" else arrays[f"{field}_{name}"])


def _value(kind: Any, array: np.ndarray) -> Any:
    """A field's value from its array, by the field's type: arrays as stored, numbers and tuples as Python's."""
    if kind is np.ndarray:
        return array
    if kind == tuple[int, ...]:
        return tuple(int(x) for x in np.asarray(array).ravel())
    return kind(np.asarray(array).item())
