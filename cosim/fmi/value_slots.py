"""FMU values as the master addresses them: a scalar, or one element of an array (FMI 3.0).

An FMI get or set call takes value references and moves *every* value behind each of
them, so an array is read whole and its element picked out, and written whole: the
instance keeps the array's values as last written (from its start values on) and
changes only the element named. Reads and writes are grouped into one call per type.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# reader_for(call type, value references, number of values) -> a function returning the flat values
ReaderFactory = Callable[[str, list[int], int], Callable[[], np.ndarray]]


@dataclass(frozen=True)
class ValueSlot:
    """Where one value lives in an FMU instance."""

    type: str  # of the get/set call: Real, Integer, Boolean (FMI 2.0); Float64, Int32, ... Boolean (FMI 3.0)
    value_reference: int
    size: int = 1  # values behind the value reference (an array's element count)
    element: int | None = None  # 0-based row-major position in the array; None for a scalar


def slot_reader(slots: Sequence[ValueSlot], reader_for: ReaderFactory) -> Callable[[], np.ndarray]:
    """A function that reads ``slots`` with one call per type, as floats in ``slots``' order.

    The array it returns is reused by the next call.
    """
    sizes: dict[str, dict[int, int]] = {}  # call type -> {value reference: size}, in first-seen order
    for slot in slots:
        sizes.setdefault(slot.type, {}).setdefault(slot.value_reference, slot.size)
    plans = []
    for kind, by_reference in sizes.items():
        offsets, total = {}, 0
        for vr, size in by_reference.items():
            offsets[vr] = total
            total += size
        positions = [i for i, slot in enumerate(slots) if slot.type == kind]
        flat = [offsets[slots[i].value_reference] + (slots[i].element or 0) for i in positions]
        plans.append((np.array(positions), np.array(flat), reader_for(kind, list(by_reference), total)))
    if len(plans) == 1 and next(iter(sizes)) in ("Real", "Float64"):
        in_order = np.arange(len(slots))
        if np.array_equal(plans[0][0], in_order) and np.array_equal(plans[0][1], in_order):
            return plans[0][2]  # float scalars, each read once, in order: the call's own values are the reading

    values = np.empty(len(slots))

    def read() -> np.ndarray:
        for positions, flat, read_flat in plans:
            values[positions] = read_flat()[flat]
        return values

    return read


def write_groups(
    slots: Sequence[ValueSlot], values: Sequence[Any], array_values: Callable[[ValueSlot], list]
) -> dict[str, tuple[list[int], list]]:
    """``{call type: (value references, flat values)}`` that write ``values`` to ``slots``.

    ``array_values(slot)`` is the instance's kept list of the values of ``slot``'s array;
    the element written is changed in it, and the whole list goes to the FMU.
    """
    by_type: dict[str, dict[int, list]] = {}
    for slot, value in zip(slots, values):
        if slot.element is None:
            by_type.setdefault(slot.type, {})[slot.value_reference] = [value]
        else:
            kept = array_values(slot)
            kept[slot.element] = value
            by_type.setdefault(slot.type, {})[slot.value_reference] = kept
    return {
        kind: (list(entries), [value for chunk in entries.values() for value in chunk])
        for kind, entries in by_type.items()
    }
