"""Scripted runs: an experiment file read into its model, and a model or file run for some seeds."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterable
from functools import partial
from pathlib import Path

from cosim.api.run_result import RunResult
from cosim.experiment.loader import load_experiment, resolved_document
from cosim.experiment.schema import Experiment, ExperimentError
from cosim.master.run import PolicyFactory, run_experiment
from cosim.policy.registry import make_policy


def load(path: str | Path) -> Experiment:
    """The experiment file at ``path``, validated, its FMU and system paths made absolute."""
    experiment, _ = load_experiment(path)
    return experiment


def run(
    experiment: Experiment | str | Path,
    seeds: Iterable[int] = (0,),
    *,
    policy: str | None = None,
    out: str | Path | None = None,
    progress: bool = False,
    separate_processes: bool | None = None,
    policy_factory: PolicyFactory | None = None,
    check: bool = True,
) -> RunResult:
    """Run ``experiment`` (a file, or a model from :func:`load`, edited or not) for ``seeds``.

    ``policy`` overrides the experiment's; ``out`` is the run directory (default:
    ``runs/<experiment>-<UTC time>`` beside the file, or in the working directory for a
    model); ``policy_factory(name, spec, seeds)`` brings a decision maker of the script's
    own. A model is checked as its file would be: an ``ExperimentError`` names the key.
    With ``check`` (the default) a run that did not complete or lost a seed raises
    :class:`RunFailed`; without, look at ``result.ok`` and ``result.failures``.
    """
    factory = make_policy if policy_factory is None else policy_factory
    start = partial(run_experiment, progress=progress, separate_processes=separate_processes, policy_factory=factory)
    if isinstance(experiment, Experiment):
        run_dir = _run_model(experiment, list(seeds), policy, out, start)
    else:
        run_dir = start(experiment, list(seeds), policy, out)
    result = RunResult.open(run_dir)
    return result.raise_for_status() if check else result


def _run_model(
    experiment: Experiment, seeds: list[int], policy: str | None, out: str | Path | None, start: Callable[..., Path]
) -> Path:
    """The model written as the file it stands for (in a directory of its own), run from there."""
    if out is None:
        from datetime import UTC, datetime

        out = Path("runs") / f"experiment-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    experiment = experiment.model_copy(deep=True)
    for entry in experiment.fmu:  # a model made in code names its files relative to the working directory
        entry.path = str(Path(entry.path).resolve())
    if experiment.system is not None:
        experiment.system = str(Path(experiment.system).resolve())
    with tempfile.TemporaryDirectory(prefix="cogmech-experiment-") as directory:
        path = Path(directory) / "experiment.toml"
        path.write_text(resolved_document(experiment), encoding="utf-8")
        try:
            return start(path, seeds, policy, out)
        except ExperimentError as error:  # name the model, not the file it was written to
            raise ExperimentError(str(error).replace(str(path), "the experiment")) from None
