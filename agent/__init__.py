"""The cognitive half of cogmech: reservoir encoder, contextual observations, AIF agent, metrics.

The master constructs ``ActiveInferencePolicy(action_levels, n_sensors, samples_per_window,
settings, variant, seeds)`` with ``variant`` in ``VARIANTS``. The agent sees arrays only.
Heavy modules (scikit-learn, JAX, pymdp) load on first use of the policy; the pyplot that
pymdp imports loads only if something draws (``agent/deferred_pyplot.py``).
"""

from agent import deferred_pyplot
from agent.variants import VARIANTS

deferred_pyplot.install()

__all__ = ["VARIANTS", "ActiveInferencePolicy"]


def __getattr__(name):
    if name == "ActiveInferencePolicy":
        from agent.policy import ActiveInferencePolicy

        return ActiveInferencePolicy
    raise AttributeError(f"module 'agent' has no attribute {name!r}")
