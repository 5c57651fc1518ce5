"""A lumped thermal mass heated by a controllable heater: a foreign FMU made with pythonfmu.

C dT/dt = P - G (T - T_amb), with heat capacity C (J/K), conductance G (W/K), heater
power P (W) and ambient temperature T_amb (K). With the inputs constant over a step h the
solution is exact: T(t + h) = T_ss + (T(t) - T_ss) exp(-h G / C), T_ss = T_amb + P / G.
The String parameter ``heater`` ("on" or "off") switches the heater; "off" makes P = 0.
"""

import math

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String


class ThermalMass(Fmi2Slave):
    author = "cogmech tests"
    description = "Lumped thermal mass with a heater (exact exponential update per step)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.5)
        self.heat_capacity = 500.0  # J/K
        self.conductance = 10.0  # W/K
        self.heater_power = 0.0  # W
        self.ambient_temperature = 293.15  # K
        self.temperature = 293.15  # K
        self.heater = "on"
        self.register_variable(
            String(
                "heater",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                description='"on" or "off"',
            )
        )
        self.register_variable(
            Real(
                "heat_capacity",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                description="heat capacity, J/K",
            )
        )
        self.register_variable(
            Real(
                "conductance",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                description="thermal conductance to ambient, W/K",
            )
        )
        self.register_variable(Real("heater_power", causality=Fmi2Causality.input, description="heater power, W"))
        self.register_variable(
            Real("ambient_temperature", causality=Fmi2Causality.input, description="ambient temperature, K")
        )
        self.register_variable(Real("temperature", causality=Fmi2Causality.output, description="temperature, K"))

    def do_step(self, current_time, step_size):
        power = self.heater_power if self.heater == "on" else 0.0
        steady = self.ambient_temperature + power / self.conductance
        decay = math.exp(-step_size * self.conductance / self.heat_capacity)
        self.temperature = steady + (self.temperature - steady) * decay
        return True
