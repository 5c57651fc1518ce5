"""Gymnasium environments over any experiment file (docs/gym.md).

``ExperimentEnv(path)`` is one seed's episode of the schedule, ``ExperimentVectorEnv(path,
num_envs)`` the lockstep batch; both are registered as ``cogmech/Experiment-v0`` for
``gymnasium.make`` and ``gymnasium.make_vec`` (``experiment=path``).
"""

import gymnasium

from cosim.gym.env import ExperimentEnv
from cosim.gym.vector_env import ExperimentVectorEnv

__all__ = ["ENV_ID", "ExperimentEnv", "ExperimentVectorEnv"]

ENV_ID = "cogmech/Experiment-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="cosim.gym.env:ExperimentEnv",
        vector_entry_point="cosim.gym.vector_env:ExperimentVectorEnv",
    )
