"""The structures' material: isotropic linear elasticity, and the paper's aluminium.

Both case studies of the paper (Torzoni et al., Results: the Pinball beam and the portal
frame) use aluminium with E = 70 GPa, nu = 0.33 and rho = 2700 kg/m^3; docs/fmu_build.md
describes the models built with it. This module imports no DOLFINx, so that the FMU
exporter (variables.py) reads the same constants as the full-order models (fem.py).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material."""

    young_modulus: float  # Pa
    poisson_ratio: float  # 1
    density: float  # kg/m^3

    @property
    def lame_mu(self) -> float:
        """Shear modulus, Pa."""
        return self.young_modulus / (2 * (1 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """First Lame parameter, Pa."""
        E, nu = self.young_modulus, self.poisson_ratio
        return E * nu / ((1 + nu) * (1 - 2 * nu))


ALUMINIUM = Material(young_modulus=70e9, poisson_ratio=0.33, density=2700.0)
