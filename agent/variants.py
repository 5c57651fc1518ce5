"""The four agents compared in the paper: the full AIF agent and three ablations.

- ``aif``: EFE = utility + state information gain + parameter information gain; A learned.
- ``utility_learning``: utility only (no epistemic terms); A learned.
- ``random_learning``: uniformly random actions over the factor's current levels; A learned.
- ``utility_only``: utility only; A stays at its prior (no learning).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Variant:
    name: str
    label: str  # as figures and tables name it
    use_utility: bool
    use_states_info_gain: bool
    use_param_info_gain: bool
    learn: bool
    random_actions: bool


_ALL = (
    Variant("aif", "AIF", True, True, True, learn=True, random_actions=False),
    Variant("utility_learning", "utility + learning", True, False, False, learn=True, random_actions=False),
    # its EFE terms are still computed and reported, so its beliefs can be compared
    Variant("random_learning", "random + learning", True, True, True, learn=True, random_actions=True),
    Variant("utility_only", "utility only", True, False, False, learn=False, random_actions=False),
)

VARIANTS: tuple[str, ...] = tuple(v.name for v in _ALL)


def variant(name: str) -> Variant:
    for v in _ALL:
        if v.name == name:
            return v
    raise ValueError(f"agent variant {name!r} is unknown; expected one of {list(VARIANTS)}")
