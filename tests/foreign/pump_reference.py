"""An independent numpy model of pump_station, written from its equations (not from its C)."""

from __future__ import annotations

import numpy as np

NOMINAL_FLOW = np.array([0.01, 0.02, 0.04])  # m^3/s, the FMU's defaults
ECO, BOOST = 1, 2


def flows_after(
    flows: np.ndarray,
    pumps_running: int,
    dt: float,
    mode: int = BOOST,
    emergency_stop: bool = False,
    time_constant: float = 0.5,
    eco_factor: float = 0.5,
    nominal_flow: np.ndarray = NOMINAL_FLOW,
) -> np.ndarray:
    """Exact pump flows after ``dt`` s with the inputs held: tau dq_i/dt = target_i - q_i.

    ``time_constant`` is the FMU's Float32 parameter: pass the value as the FMU holds it.
    """
    driven = 0 if emergency_stop else pumps_running
    factor = eco_factor if mode == ECO else 1.0
    target = np.where(np.arange(3) < driven, nominal_flow * factor, 0.0)
    return target + (flows - target) * np.exp(-dt / time_constant)
