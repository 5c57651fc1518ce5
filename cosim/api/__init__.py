"""cogmech from Python: load an experiment, edit it, run it, read what it made (docs/python.md).

A thin facade over the layers below, for scripts and notebooks:

- :func:`load` reads an experiment file into its validated model (``Experiment``, the
  pydantic model of ``cosim.experiment.schema``), with absolute FMU paths; edit it as any
  pydantic model (attributes, ``model_copy(update=...)``): :func:`run` validates it again,
  as the file it would be, and binds it to its FMUs before anything runs;
- :func:`run` runs an experiment (a file, or a model) for some seeds and returns a
  :class:`RunResult`; a run that did not complete, or in which a seed failed, raises
  :class:`RunFailed` with the run's reason unless ``check=False``;
- :class:`RunResult` reads the run directory: the summary, the step log (pandas, pyarrow),
  and per seed the samples in FMPy's shape, a structured array with ``time`` and every
  sensor by name, noise-free (the FMUs' values) or noisy (what the policy saw).
"""

from cosim.api.run_result import RunFailed, RunResult
from cosim.api.scripted_run import load, run
from cosim.experiment.schema import Experiment, ExperimentError

__all__ = ["Experiment", "ExperimentError", "RunFailed", "RunResult", "load", "run"]
