"""A sensor sample that is not finite, as the ``FMUCallError`` of the FMU that gave it.

An FMU may return NaN or infinity without failing a call; the master treats such a sample
as a failure of that seed, named like a failed call (the getter, the time, the FMU's log),
whichever window path read it. When the communication step is larger than the FMU's own
DefaultExperiment stepSize, the message suggests that step: an explicit FMU that diverges
at a step too large for it is the common cause.
"""

from __future__ import annotations

import numpy as np

from cosim.experiment.bindings import Bindings
from cosim.fmi.fmu_instance import FMUCallError
from cosim.fmi.model_description import default_step_size
from cosim.fmi.slave import Slave


def non_finite_output(
    samples: np.ndarray, first_step: int, bindings: Bindings, instances: dict[str, Slave]
) -> FMUCallError | None:
    """The error of the first non-finite sample of ``samples`` ``(n, N_s)``, the sensors read
    after communication steps ``first_step + 1, ...``; None if all are finite."""
    finite = np.isfinite(samples)
    if finite.all():
        return None
    k, index = (int(i[0]) for i in np.nonzero(~finite))
    ref = bindings.sensors[index].output
    instance = instances[ref.instance]
    return FMUCallError(
        instance.path,
        instance.instance_name,
        instance.get_call(ref.type),
        (first_step + k + 1) * bindings.step,
        "a non-finite output",
        list(instance.log),
        f"{ref.name} = {float(samples[k, index])}" + _smaller_step_hint(bindings, ref.instance),
    )


def _smaller_step_hint(bindings: Bindings, instance: str) -> str:
    fmu = next((f for f in bindings.fmus if f.instance == instance), None)
    own = default_step_size(fmu.description) if fmu is not None else None
    if own is None or bindings.step <= own * (1 + 1e-9):
        return ""
    return (
        f"; the communication step, {bindings.step:g} s, is larger than the FMU's own DefaultExperiment "
        f"stepSize, {own:g} s: try [window] step = {own:g}"
    )
