"""A value an experiment file (or an SSP's parameter set) gives an FMU variable, checked against it.

The value is converted to the variable's kind and checked against its type's range (every
FMI 3.0 type: Float32's, Int8's ... UInt64's), its declared ``min``/``max`` and, for an
Enumeration, its items. Messages say what was expected, then what was given, with
numbers printed plainly (``0.95``, whatever produced them: TOML, numpy, a script).
"""

from __future__ import annotations

import math
from typing import Protocol

from cosim.experiment.schema import ExperimentError

FLOAT32_MAX = 3.4028234663852886e38  # the largest finite IEEE 754 single

# the range of each integer type (FMI 2.0's Integer is 32-bit)
INTEGER_BITS = {"Integer": (32, True), "Int64": (64, True), "UInt64": (64, False)}
INTEGER_BITS |= {f"{sign}Int{bits}": (bits, sign == "") for bits in (8, 16, 32) for sign in ("", "U")}


class Variable(Protocol):
    """What a conversion needs to know of a variable (``bindings.VariableRef`` has it)."""

    @property
    def qualified(self) -> str: ...
    @property
    def type(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def items(self) -> tuple[tuple[str, int], ...]: ...
    @property
    def limits(self) -> tuple[float | None, float | None]: ...


def plain(value: object) -> str:
    """``value`` as a person writes it: 0.95, 3, true, 'eco' (never np.float64(0.95))."""
    if hasattr(value, "item") and callable(value.item):  # a numpy scalar
        value = value.item()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | int):
        return repr(value)
    return repr(value) if isinstance(value, str) else str(value)


def convert(ref: Variable, value: object, where: str):
    """``value`` as the variable's kind; an Enumeration also takes an item's name. ``where`` is
    the file and key, for the message."""
    if hasattr(value, "item") and callable(value.item):  # numpy scalars from a script
        value = value.item()
    items = dict(ref.items)
    if ref.kind == "string":
        if isinstance(value, str):
            return value
        raise ExperimentError(f"{where}: {ref.qualified}: expected a String (in quotes); got {plain(value)}")
    if isinstance(value, str):
        if value in items:
            return items[value]
        expected = f"one of its items {list(items)}" if items else f"a {ref.type} value (a number or true/false)"
        raise ExperimentError(f"{where}: {ref.qualified}: expected {expected}; got the text {value!r}")
    if ref.kind == "boolean":
        if isinstance(value, bool):
            return value
        raise ExperimentError(f"{where}: {ref.qualified}: expected a Boolean (true or false); got {plain(value)}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ExperimentError(f"{where}: {ref.qualified}: expected a {ref.type} number; got {plain(value)}")
    if not math.isfinite(value):
        raise ExperimentError(f"{where}: {ref.qualified}: expected a finite {ref.type}; got {plain(value)}")
    if ref.kind == "float":
        if ref.type == "Float32" and abs(value) > FLOAT32_MAX:
            raise ExperimentError(
                f"{where}: {ref.qualified}: expected a Float32 (magnitude up to {FLOAT32_MAX:.7g}); got {plain(value)}"
            )
        return within_limits(ref, float(value), where)
    if float(value) != int(value):
        raise ExperimentError(f"{where}: {ref.qualified}: expected a whole number ({ref.type}); got {plain(value)}")
    return within_limits(ref, in_range(ref, int(value), where), where)


def within_limits(ref: Variable, value: float | int, where: str) -> float | int:
    low, high = ref.limits
    if (low is not None and value < low) or (high is not None and value > high):
        declared = f"[{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
        raise ExperimentError(f"{where}: {ref.qualified} = {value:g} is outside its declared range {declared}")
    return value


def in_range(ref: Variable, value: int, where: str) -> int:
    bits, signed = INTEGER_BITS.get(ref.type, (64, True))
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
    items = dict(ref.items)
    if items and value not in items.values():
        raise ExperimentError(f"{where}: {ref.qualified}: expected one of the Enumeration's items {items}; got {value}")
    if not low <= value <= high:
        raise ExperimentError(f"{where}: {ref.qualified}: expected a {ref.type} ({low}..{high}); got {value}")
    return value


def declared_limits(variable) -> tuple[float | None, float | None]:
    """The variable's min and max, its own or else its declared type's (fmpy keeps them as text)."""

    def number(owner, name: str) -> float | None:
        try:
            return float(getattr(owner, name))
        except (AttributeError, TypeError, ValueError):  # not declared
            return None

    declared = variable.declaredType
    low, high = number(variable, "min"), number(variable, "max")
    if low is None and declared is not None:
        low = number(declared, "min")
    if high is None and declared is not None:
        high = number(declared, "max")
    return low, high
