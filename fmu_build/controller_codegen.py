"""Generated C data of the cognitive controller FMU: one seed's pre-learned encoder and agent.

The input is plain data, a ``ControllerSpec``: the named arrays of one seed's fitted
controller (``agent/controller_state.py`` writes them; this module reads them by name and
imports no agent code), the names of the controller's sensor inputs and action outputs,
and the FMU value of every action level. The output is ``model_data.c`` for the shared
runtime and the controller kernel (``runtime/cognitive_controller.c``,
``runtime/active_inference.c``): the arrays as exact hexadecimal literals (the reservoir's
float32 weights are exact in double; W_r keeps its nonzeros only, by row), the variable
table and the slots, and a GUID that hashes all of it.

The variables (value reference = index), docs/controller_fmu.md:
sensor inputs; action outputs (level value, then level index); ``context_cluster``,
``signal_norm``, ``windows``, ``signal_energy``; beliefs per factor; EFE terms,
G and q(pi) per policy; the chosen policy's terms; the parameters; the Dirichlet counts
``pA_<modality>[o,s...]`` as locals.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from fmu_build.codegen import ModelData, _c_array, _c_double, _guid, _slot, _slots, _variable_table
from fmu_build.variables import ModelVariable

MAX_FACTORS = 8  # CM_MAX_FACTORS in runtime/active_inference.h
MAX_MODALITIES = 16  # the kernel's observation buffer (runtime/cognitive_controller.c)
SELECTIONS = ("sample", "argmax", "sample_policy")  # cm_selection's values, in order
EFE_OUTPUTS = (
    ("efe_utility", "utility E_q(o)[C] of policy p, nats"),
    ("efe_state_info_gain", "state information gain of policy p, nats"),
    ("efe_parameter_info_gain", "parameter information gain (novelty) of policy p, nats"),
    ("efe", "expected free energy G of policy p: minus the terms the agent uses, nats"),
    ("policy_posterior", "q(pi) of policy p = softmax(-gamma G)"),
)


@dataclass(frozen=True)
class ControllerSpec:
    """What the controller FMU is generated from.

    ``state``: one seed's arrays by name (agent/controller_state.py); ``sensor_inputs``: one
    input name per sensor channel, in the agent's channel order; ``action_outputs``: one
    output name per controlled factor (the structure input it drives);
    ``level_values``: per controlled factor the FMU value of each level; ``action_types``:
    per controlled factor "Real" or "Integer", the type of the structure input it drives
    (integer levels for an Integer);
    ``window_capacity``: the longest window (samples) the FMU can buffer.
    """

    model_identifier: str
    state: Mapping[str, np.ndarray]
    sensor_inputs: tuple[str, ...]
    action_outputs: tuple[str, ...]
    level_values: tuple[tuple[float, ...], ...]
    window_capacity: int
    description: str = ""
    action_types: tuple[str, ...] | None = None  # None: all Real

    def output_types(self) -> tuple[str, ...]:
        return self.action_types or ("Real",) * len(self.action_outputs)


def _text(state: Mapping[str, np.ndarray], key: str) -> str:
    return str(np.asarray(state[key]).item())


def _names(state: Mapping[str, np.ndarray], key: str) -> list[str]:
    return [str(x) for x in np.asarray(state[key]).ravel()]


def check_spec(spec: ControllerSpec) -> None:
    """Refuse what the controller cannot do, naming what is wrong and what would be right."""
    state = spec.state
    if not spec.model_identifier.isidentifier():
        raise ValueError(f"model identifier {spec.model_identifier!r} is not a C identifier")
    if bool(state["model_reduction"]) or bool(state["reduced"]):
        raise ValueError(
            "the run's settings schedule Bayesian model reduction (schedule.model_reduction), which the "
            "controller FMU does not do; export from a run without model_reduction"
        )
    n_sensors, action_levels = int(state["n_sensors"]), [int(n) for n in state["action_levels"]]
    if len(spec.sensor_inputs) != n_sensors:
        raise ValueError(f"expected {n_sensors} sensor input names (the agent's channels), got {spec.sensor_inputs}")
    if len(spec.action_outputs) != len(action_levels) or len(spec.level_values) != len(action_levels):
        raise ValueError(f"expected one action output and level list per controlled factor ({len(action_levels)})")
    for name, values, n, kind in zip(spec.action_outputs, spec.level_values, action_levels, spec.output_types()):
        if len(values) != n:
            raise ValueError(f"action output {name!r}: {len(values)} level values given, the agent has {n} levels")
        if kind not in ("Real", "Integer"):
            raise ValueError(f"action output {name!r}: type {kind!r}; the controller drives Real or Integer inputs")
        if kind == "Integer" and any(float(x) != int(x) for x in values):
            raise ValueError(
                f"action output {name!r} drives an Integer input; its levels {values} must be whole numbers"
            )
    if len(_names(state, "factor_names")) > MAX_FACTORS or len(_names(state, "modality_names")) > MAX_MODALITIES:
        raise ValueError(f"the controller runtime takes at most {MAX_FACTORS} factors and {MAX_MODALITIES} modalities")
    if spec.window_capacity < int(state["samples_per_window"]):
        raise ValueError(
            f"window_capacity {spec.window_capacity} is below the run's {int(state['samples_per_window'])}"
        )
    if _text(state, "action_selection") not in SELECTIONS:
        raise ValueError(f"action_selection {_text(state, 'action_selection')!r}: expected one of {SELECTIONS}")


def controller_variables(spec: ControllerSpec) -> tuple[ModelVariable, ...]:
    """The FMU's variables in value-reference order (one group per kernel slot role, contiguous)."""
    return (*_interface(spec), *_report(spec), *_parameters(spec), *_counts(spec))


def _output(name: str, kind: str, description: str, role: str, unit: str | None = None) -> ModelVariable:
    return ModelVariable(name, kind, "output", "discrete", description, unit=unit, role=role)


def _interface(spec: ControllerSpec) -> list[ModelVariable]:
    """The sensor inputs, the action outputs (the level's value, then its index) and the observations."""
    factors = _names(spec.state, "factor_names")
    v = [
        ModelVariable(
            name, "Real", "input", "continuous", f"sensor channel {i} of the window", start=0.0, role="sensor"
        )
        for i, name in enumerate(spec.sensor_inputs)
    ]
    for name, values, kind in zip(spec.action_outputs, spec.level_values, spec.output_types()):
        v.append(_output(name, kind, f"the chosen level's value ({', '.join(f'{x:g}' for x in values)})", "action"))
    for name, factor in zip(spec.action_outputs, factors):
        v.append(_output(f"{name}_level", "Integer", f"the chosen level of {factor}, 0-based", "action_level"))
    return v + [
        _output(
            "context_cluster",
            "Integer",
            "o_ctx: the window's k-means cluster, 0-based (-1 before the first window)",
            "context_cluster",
        ),
        _output(
            "signal_norm",
            "Integer",
            "o_E: the window's signal-norm level 1..N_g (0 before the first window)",
            "signal_norm",
        ),
        _output("windows", "Integer", "windows acted on so far", "windows"),
        _output(
            "signal_energy",
            "Real",
            "E(U) = ||U||_F^2 / (N_l N_s) of the last window, sensor units squared",
            "signal_energy",
        ),
    ]


def _report(spec: ControllerSpec) -> list[ModelVariable]:
    """The beliefs per factor, the EFE terms, G and q(pi) per policy, and the chosen policy's terms."""
    s = spec.state
    v = []
    for factor, n in zip(_names(s, "factor_names"), [int(n) for n in s["factor_states"]]):
        v += [_output(f"belief_{factor}[{k}]", "Real", f"q({factor} = {k}) after the last window", "belief", unit="1")
              for k in range(n)]  # fmt: skip
    for term, meaning in EFE_OUTPUTS:
        v += [_output(f"{term}[{p}]", "Real", meaning.replace("policy p", f"policy {p}"), term)
              for p in range(int(np.asarray(s["policies"]).shape[0]))]  # fmt: skip
    return v + [_output(f"chosen_{term}", "Real", meaning.replace("policy p", "the chosen policy"), "chosen")
                for term, meaning in EFE_OUTPUTS[:4]]  # fmt: skip


def _counts(spec: ControllerSpec) -> list[ModelVariable]:
    """A's Dirichlet counts as locals, outcome first (the FMU state holds them)."""
    v = []
    for modality in _names(spec.state, "modality_names"):
        shape = np.asarray(spec.state[f"pA_{modality}"]).shape
        v += [
            ModelVariable(f"pA_{modality}[{','.join(map(str, index))}]", "Real", "local", "discrete",
                          f"Dirichlet count of outcome {index[0]} of {modality} in states {index[1:]}", role="count")
            for index in itertools.product(*(range(n) for n in shape))
        ]  # fmt: skip
    return v


def _parameters(spec: ControllerSpec) -> list[ModelVariable]:
    s = spec.state
    selection = SELECTIONS.index(_text(s, "action_selection"))
    n_l = int(s["samples_per_window"])
    return [
        ModelVariable(
            "rng_seed",
            "Integer",
            "parameter",
            "fixed",
            "seed of the action selection's random draws",
            start=float(int(s["seed"])),
            role="rng_seed",
        ),
        ModelVariable(
            "learning",
            "Integer",
            "parameter",
            "tunable",
            "1: Dirichlet update of A after every window; 0: off",
            start=float(bool(s["learn"])),
            min=0.0,
            max=1.0,
            role="learning",
        ),
        ModelVariable(
            "action_selection",
            "Integer",
            "parameter",
            "tunable",
            "0: sample each factor from softmax(alpha ln p(u)); 1: argmax p(u); 2: a policy from "
            "softmax(alpha ln q(pi))",
            start=float(selection),
            min=0.0,
            max=2.0,
            role="action_selection",
        ),
        ModelVariable(
            "window_length",
            "Integer",
            "parameter",
            "fixed",
            f"N_l: samples (communication steps) per window; pre-learning used {n_l}",
            start=float(n_l),
            min=1.0,
            max=float(spec.window_capacity),
            role="window_length",
        ),
        ModelVariable(
            "action_precision",
            "Real",
            "parameter",
            "tunable",
            "alpha of the action selection",
            start=float(s["action_precision"]),
            min=0.0,
            role="action_precision",
        ),
    ]


def _c_ints(name: str, values) -> str:
    flat = [int(x) for x in np.asarray(values).ravel()] or [0]
    lines = [", ".join(map(str, flat[k : k + 16])) for k in range(0, len(flat), 16)]
    return f"static const int {name}[{len(flat)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def _offsets(sizes: list[int]) -> list[int]:
    return [0, *itertools.accumulate(sizes)]


def _generative_model(s: Mapping[str, np.ndarray]) -> tuple[str, list[str]]:
    """The agent's arrays (C source) and the fields of ``.agent`` in the kernel data."""
    factors, modalities = _names(s, "factor_names"), _names(s, "modality_names")
    states = [int(n) for n in s["factor_states"]]
    controls = [int(np.asarray(s[f"B_{f}"]).shape[2]) for f in factors]
    deps = [[int(f) for f in np.asarray(s[f"dependencies_{m}"])] for m in modalities]
    padded = [d + [-1] * (MAX_FACTORS - len(d)) for d in deps]
    sizes = [int(np.asarray(s[f"A_{m}"]).size) for m in modalities]
    policies = np.asarray(s["policies"])
    gain = _text(s, "parameter_info_gain")
    arrays = [
        _c_ints("factor_states", states),
        _c_ints("factor_controls", controls),
        _c_ints("state_offset", _offsets(states)),
        _c_ints("modality_outcomes", [int(np.asarray(s[f"A_{m}"]).shape[0]) for m in modalities]),
        _c_ints("dependency_count", [len(d) for d in deps]),
        _c_ints("dependencies", padded),
        _c_ints("a_offset", _offsets(sizes)),
        _c_ints("c_offset", _offsets([int(np.asarray(s[f"C_{m}"]).size) for m in modalities])),
        _c_ints("b_offset", _offsets([int(np.asarray(s[f"B_{f}"]).size) for f in factors])),
        _c_array("transition_model", np.concatenate([np.asarray(s[f"B_{f}"], float).ravel() for f in factors])),
        _c_array("preferences", np.concatenate([np.asarray(s[f"C_{m}"], float).ravel() for m in modalities])),
        _c_array("initial_beliefs", np.concatenate([np.asarray(s[f"D_{f}"], float).ravel() for f in factors])),
        _c_ints("policies", policies),
        _c_array("observation_model", np.concatenate([np.asarray(s[f"A_{m}"], float).ravel() for m in modalities])),
        _c_array("observation_counts", np.concatenate([np.asarray(s[f"pA_{m}"], float).ravel() for m in modalities])),
    ]
    fields = [
        f"        .n_factors = {len(factors)}, .n_controlled = {policies.shape[1]}, .n_modalities = {len(modalities)},"
        f" .n_policies = {policies.shape[0]},",
        "        .factor_states = factor_states, .factor_controls = factor_controls, .state_offset = state_offset,",
        "        .modality_outcomes = modality_outcomes, .dependency_count = dependency_count,",
        "        .dependencies = dependencies, .a_offset = a_offset, .c_offset = c_offset, .b_offset = b_offset,",
        "        .B = transition_model, .C = preferences, .D = initial_beliefs, .policies = policies,",
        f"        .gamma = {_c_double(s['gamma'])}, .learning_rate = {_c_double(s['learning_rate'])},",
        f"        .inference_iterations = {int(s['inference_iterations'])},"
        f" .inference_tolerance = {_c_double(s.get('inference_tolerance', 0.0))},",
        f"        .exact_novelty = {int(gain == 'exact')},",
        f"        .use_utility = {int(bool(s['use_utility']))},"
        f" .use_state_info_gain = {int(bool(s['use_state_info_gain']))},",
        f"        .use_parameter_info_gain = {int(bool(s['use_parameter_info_gain']))},"
        f" .random_actions = {int(bool(s['random_actions']))},",
    ]
    return "\n".join(arrays), fields


def _encoder(s: Mapping[str, np.ndarray]) -> str:
    w_rec = np.asarray(s["reservoir_recurrent_weights"])
    rows, columns = np.nonzero(w_rec)  # row-major order: by row, columns ascending
    row_start = np.searchsorted(rows, np.arange(w_rec.shape[0] + 1))
    return "\n".join(
        [
            _c_array("standardizer_mean", np.asarray(s["standardizer_mean"], float)),
            _c_array("standardizer_scale", np.asarray(s["standardizer_scale"], float)),
            _c_array("input_weights", np.asarray(s["reservoir_input_weights"], float)),
            _c_ints("recurrent_row_start", row_start),
            _c_ints("recurrent_column", columns),
            _c_array("recurrent_value", w_rec[rows, columns].astype(float)),
            _c_array("centroids", np.asarray(s["cluster_centroids"], float)),
            _c_array("signal_lower", np.asarray(s["signal_lower"], float)),
            _c_array("signal_upper", np.asarray(s["signal_upper"], float)),
        ]
    )


_REAL_SLOTS = (
    ("first_sensor", "sensor"),
    ("signal_energy", "signal_energy"),
    ("first_belief", "belief"),
    ("first_utility", "efe_utility"),
    ("first_state_info_gain", "efe_state_info_gain"),
    ("first_parameter_info_gain", "efe_parameter_info_gain"),
    ("first_efe", "efe"),
    ("first_policy_posterior", "policy_posterior"),
    ("first_chosen", "chosen"),
    ("first_count", "count"),
    ("action_precision", "action_precision"),
)
_INTEGER_SLOTS = (
    ("first_action_level", "action_level"),
    ("context_cluster", "context_cluster"),
    ("signal_norm", "signal_norm"),
    ("windows", "windows"),
    ("rng_seed", "rng_seed"),
    ("learning", "learning"),
    ("action_selection", "action_selection"),
    ("window_length", "window_length"),
)


def _kernel_data(spec: ControllerSpec, variables: tuple[ModelVariable, ...], slots: list[int]) -> str:
    """The arrays and the ``cm_controller kernel_data`` struct (runtime/cognitive_controller.h)."""
    s = spec.state
    model_arrays, agent_fields = _generative_model(s)
    modalities, factors = _names(s, "modality_names"), _names(s, "factor_names")
    identity = [-1 if bool(learned) else factors.index(m) for m, learned in zip(modalities, s["modality_learned"])]
    level_values = [float(x) for values in spec.level_values for x in values]
    centroids = np.asarray(s["cluster_centroids"])
    return "\n".join(
        [
            model_arrays,
            _encoder(s),
            _c_ints("identity_factor", identity),
            _c_ints("initial_levels", s["initial_levels"]),
            _c_ints("level_offset", _offsets([len(v) for v in spec.level_values])),
            _c_array("level_values", np.asarray(level_values)),
            _c_ints("action_is_integer", [int(kind == "Integer") for kind in spec.output_types()]),
            _c_ints("action_slot", [slots[k] for k, v in enumerate(variables) if v.role == "action"]),
            "static const cm_controller kernel_data = {",
            "    .agent = {",
            *agent_fields,
            "    },",
            f"    .n_sensors = {int(s['n_sensors'])}, .window_capacity = {spec.window_capacity},"
            f" .n_neurons = {centroids.shape[1]}, .n_clusters = {centroids.shape[0]},"
            f" .n_levels = {int(s['signal_levels'])},",
            "    .standardizer_mean = standardizer_mean, .standardizer_scale = standardizer_scale,",
            "    .input_weights = input_weights, .recurrent_row_start = recurrent_row_start,",
            "    .recurrent_column = recurrent_column, .recurrent_value = recurrent_value, .centroids = centroids,",
            "    .signal_lower = signal_lower, .signal_upper = signal_upper,",
            "    .A = observation_model, .pA = observation_counts, .identity_factor = identity_factor,",
            "    .initial_levels = initial_levels, .level_offset = level_offset, .level_values = level_values,",
            "    .action_is_integer = action_is_integer, .action_slot = action_slot,",
            *[f"    .slot_{field} = {_slot(variables, slots, role)}," for field, role in _REAL_SLOTS + _INTEGER_SLOTS],
            "};",
            "",
        ]
    )


def generate_controller_data(spec: ControllerSpec) -> ModelData:
    """``model_data.c`` of the controller FMU, its GUID and variables."""
    check_spec(spec)
    variables = controller_variables(spec)
    slots = _slots(variables)
    n_reals = sum(v.type == "Real" for v in variables)
    body = "\n".join([_kernel_data(spec, variables, slots), _variable_table(variables, slots)])
    guid = _guid(spec.model_identifier, body)
    source = "\n".join(
        [
            f"/* Model data of the cognitive controller FMU '{spec.model_identifier}', generated by cogmech",
            " * (fmu_build/controller_codegen.py) from a pre-learned run. Do not edit: export it again instead. */",
            '#include "cognitive_controller.h"',
            "",
            body,
            "const cm_model cm_model_definition = {",
            f'    .model_identifier = "{spec.model_identifier}",',
            f'    .guid = "{guid}",',
            f"    .n_variables = {len(variables)},",
            "    .variables = variables,",
            f"    .n_reals = {n_reals},",
            f"    .n_integers = {len(variables) - n_reals},",
            "    .kernel = &cm_cognitive_controller_kernel,",
            "    .kernel_data = &kernel_data,",
            "};",
            "",
        ]
    )
    return ModelData(spec.model_identifier, guid, source, variables)
