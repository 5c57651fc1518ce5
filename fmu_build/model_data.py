"""Writing a model's generated C data (``model_data.c``) for the shared runtime, whatever its kernel.

Every FMU's ``model_data.c`` is the kernel's data (arrays as exact C literals, a struct of
the kernel's type named ``kernel_data``), the variable table, and the ``cm_model
cm_model_definition`` that names the kernel's function table (runtime/cogmech_model.h).
The writers here are shared by the structure FMUs (``codegen.py``) and the controller FMU
(``controller_codegen.py``). The GUID is a hash of the data, so two FMUs with the same
GUID compute the same thing.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from fmu_build.variables import ModelVariable

MODEL_DATA_FILE = "model_data.c"

_CAUSALITY = {"parameter": "CM_PARAMETER", "input": "CM_INPUT", "output": "CM_OUTPUT", "local": "CM_LOCAL"}
_VARIABILITY = {
    "constant": "CM_CONSTANT",
    "fixed": "CM_FIXED",
    "tunable": "CM_TUNABLE",
    "discrete": "CM_DISCRETE",
    "continuous": "CM_CONTINUOUS",
}


@dataclass(frozen=True)
class ModelData:
    """The generated source of one model, its GUID and its variables (value reference = index)."""

    model_identifier: str
    guid: str
    source: str
    variables: tuple[ModelVariable, ...]


def c_double(value: float) -> str:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite value {value} into the model data")
    return value.hex()  # exact: C99 hexadecimal floating-point literal


def c_array(name: str, values: np.ndarray) -> str:
    """``static const double name[]``, the values exact, with their shape in a comment."""
    flat = np.ascontiguousarray(values, dtype=np.float64).ravel()
    shape = "x".join(map(str, np.shape(values))) or "scalar"
    lines = [", ".join(c_double(x) for x in flat[k : k + 4]) for k in range(0, flat.size, 4)]
    items = ",\n    ".join(lines)
    return f"/* {shape} */\nstatic const double {name}[{max(flat.size, 1)}] = {{\n    {items or '0.0'}\n}};\n"


def c_ints(name: str, values: Iterable[int] | np.ndarray) -> str:
    """``static const int name[]``; an empty one holds a single 0 (C has no empty arrays)."""
    flat = [int(x) for x in np.asarray(values).ravel()] or [0]
    lines = [", ".join(map(str, flat[k : k + 16])) for k in range(0, len(flat), 16)]
    return f"static const int {name}[{len(flat)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def value_slots(variables: tuple[ModelVariable, ...]) -> list[int]:
    """Index of each variable in the instance's real or integer values."""
    counters = {"Real": 0, "Integer": 0}
    out = []
    for v in variables:
        out.append(counters[v.type])
        counters[v.type] += 1
    return out


def slot(variables: tuple[ModelVariable, ...], slots: list[int], role: str) -> int:
    """Slot of the (first) variable with ``role``; the kernels expect same-role variables contiguous."""
    indices = [k for k, v in enumerate(variables) if v.role == role]
    if not indices:
        raise ValueError(f"no variable has the role {role!r}")
    if [slots[k] for k in indices] != list(range(slots[indices[0]], slots[indices[0]] + len(indices))):
        raise ValueError(f"variables with the role {role!r} are not contiguous")
    return slots[indices[0]]


def variable_table(variables: tuple[ModelVariable, ...], slots: list[int]) -> str:
    """The runtime's ``cm_variable variables[]``, in value-reference order."""
    rows = []
    for v, index in zip(variables, slots):
        start = 0.0 if v.start is None else v.start
        rows.append(
            f"    {{{c_string(v.name)}, {'CM_REAL' if v.type == 'Real' else 'CM_INTEGER'}, "
            f"{_CAUSALITY[v.causality]}, {_VARIABILITY[v.variability]}, {index}, {c_double(start)}, "
            f"{int(v.min is not None)}, {c_double(0.0 if v.min is None else v.min)}, "
            f"{int(v.max is not None)}, {c_double(0.0 if v.max is None else v.max)}}},"
        )
    return "static const cm_variable variables[] = {\n" + "\n".join(rows) + "\n};\n"


def guid(model_identifier: str, body: str) -> str:
    digest = hashlib.sha256((model_identifier + "\n" + body).encode()).hexdigest()
    return "{" + f"{digest[0:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"


def model_data(
    model_identifier: str,
    comment: tuple[str, str],
    header: str,
    kernel_data: str,
    variables: tuple[ModelVariable, ...],
    kernel_table: str,
) -> ModelData:
    """``model_data.c``: a two-line ``comment``, the kernel's ``header``, its data (C source defining
    ``kernel_data``), the variable table, and the model definition naming ``kernel_table``."""
    body = "\n".join([kernel_data, variable_table(variables, value_slots(variables))])
    identifier_guid = guid(model_identifier, body)
    n_reals = sum(v.type == "Real" for v in variables)
    source = "\n".join(
        [
            f"/* {comment[0]}",
            f" * {comment[1]} */",
            f'#include "{header}"',
            "",
            body,
            "const cm_model cm_model_definition = {",
            f'    .model_identifier = "{model_identifier}",',
            f'    .guid = "{identifier_guid}",',
            f"    .n_variables = {len(variables)},",
            "    .variables = variables,",
            f"    .n_reals = {n_reals},",
            f"    .n_integers = {len(variables) - n_reals},",
            f"    .kernel = &{kernel_table},",
            "    .kernel_data = &kernel_data,",
            "};",
            "",
        ]
    )
    return ModelData(model_identifier, identifier_guid, source, variables)
