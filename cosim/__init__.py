"""The master: FMI co-simulation of structures driven by a decision maker.

Layers, each a sub-package; imports run one way, from the top of this list down
(tests/system/test_architecture.py enforces it):

- ``cli``        the ``cogmech`` commands, one module each
- ``api``        the same application for scripts: load, run, read a run (docs/python.md)
- ``study``      results of runs and sweeps: reading, sweeps on Dask, metrics, reports, figures
- ``master``     the run loop: seed batch, connected FMU system, scenario, recorder, step log
- ``experiment`` the experiment file: schema, and its names bound to FMU variables
- ``policy``     the seam to decision makers: protocol, registry, the random policy
- ``fmi``        FMI 2.0 Co-Simulation: model descriptions, instances, fmpy's internals

``experiment`` may use ``fmi`` (names are looked up in model descriptions); ``fmi`` and
``policy`` use no other layer. ``agent`` (arrays only) may be used by any layer and
never imports ``cosim``. See docs/architecture.md.

For scripts, ``cosim.load``, ``cosim.run``, ``cosim.RunResult`` and ``cosim.RunFailed`` are
``cosim.api``'s (docs/python.md), imported when first used so that ``import cosim.fmi``
and the like stay light.
"""

from __future__ import annotations

from typing import Any

API_NAMES = ("load", "run", "RunResult", "RunFailed", "Experiment", "ExperimentError")


def __getattr__(name: str) -> Any:
    if name in API_NAMES:
        import cosim.api

        return getattr(cosim.api, name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *API_NAMES])
