"""A non-finite sensor sample as an ``FMUCallError`` (cosim/master/non_finite.py), as both window paths report it.

The error names the getter of the sensor's type, the time of the communication step after
which the sample was read, the sensor and its value; the first such sample counts
(earliest sample, then the first sensor in the experiment's order).
"""

from __future__ import annotations

import numpy as np
from experiment_files import DISPLACEMENTS, shortened

from cosim.master.connected_system import ConnectedSystem
from cosim.master.non_finite import non_finite_output
from cosim.master.prepare import prepare


def test_the_first_non_finite_sample_names_the_getter_the_time_and_the_sensor(tmp_path, beam_fmu):
    _, bindings = prepare(shortened(tmp_path, "pinball_beam_random.toml", beam_fmu, prelearning=1, active=1))
    system = ConnectedSystem(bindings, "seed0")
    try:
        samples = np.ones((4, 3))
        assert non_finite_output(samples, 10, bindings, system.instances) is None
        samples[3, 0] = np.nan
        samples[2, 2] = -np.inf  # earlier: sample 3 of 4, read after step 10 + 3
        error = non_finite_output(samples, 10, bindings, system.instances)
        assert error is not None
        assert error.call == "fmi2GetReal" and error.status == "a non-finite output"
        assert error.time == 13 * bindings.step
        assert error.detail == f"{DISPLACEMENTS[2]} = -inf"
        assert error.instance.endswith(".seed0")
    finally:
        system.close()
