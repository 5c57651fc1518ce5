"""A sensor sample that is not finite, as the ``FMUCallError`` of the FMU that gave it.

An FMU may return NaN or infinity without failing a call; the master treats such a sample
as a failure of that seed, named like a failed call (the getter, the time, the FMU's log),
whichever window path read it.
"""

from __future__ import annotations

import numpy as np

from cosim.experiment.bindings import Bindings
from cosim.fmi.fmu_instance import FMUCallError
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
        f"{ref.name} = {samples[k, index]}",
    )
