"""An independent numpy model of drain_tank, written from its equations (not from its C)."""

from __future__ import annotations

import math


def level_after(
    level: float,
    inflow: float,
    pump_on: bool,
    valve_setting: int,
    dt: float,
    area: float = 0.5,
    valve_coefficient: float = 0.1,
) -> float:
    """Exact level after ``dt`` s with the inputs held: area dh/dt = q - c s h."""
    q = inflow if pump_on else 0.0
    conductance = valve_coefficient * valve_setting
    if conductance == 0:
        return level + q * dt / area
    equilibrium = q / conductance
    return equilibrium + (level - equilibrium) * math.exp(-conductance * dt / area)
