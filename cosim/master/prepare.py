"""An experiment file made ready to run: parsed, bound to its FMUs, its policy's settings checked.

Everything a user can get wrong in the file is found here, as an ``ExperimentError`` that
says what and where, before a run directory exists (``cogmech run`` and ``cogmech sweep``).
"""

from __future__ import annotations

import os
from pathlib import Path

from cosim.experiment.bindings import Bindings, bind
from cosim.experiment.loader import load_experiment
from cosim.experiment.schema import Experiment, ExperimentError
from cosim.fmi import archive
from cosim.fmi.loadable import FMULoadError, check_loadable
from cosim.policy.registry import POLICY_NAMES, PolicySettingsError, check_settings


def prepare(experiment_path: Path, policy: str | None = None, check: bool = True) -> tuple[Experiment, Bindings]:
    """The experiment file parsed and bound to its FMUs, for ``policy`` (default: the file's).

    With ``check``, the registered policy's settings are validated too: every mistake in the
    file is an ``ExperimentError`` here, before a run directory exists.
    """
    experiment, _ = load_experiment(experiment_path)
    bindings = bind(experiment, experiment_path)
    for i, fmu in enumerate(bindings.fmus):
        identifier, version = fmu.description.coSimulation.modelIdentifier, fmu.description.fmiVersion
        try:
            archive.check(fmu.path, identifier, version, fmu.unpack_limit)
            if not fmu.made_by_cogmech:  # a foreign binary is loaded once, in a throwaway process
                directory = archive.unzip_directory(fmu.path, fmu.unpack_limit)
                library = Path(directory) / archive.library_name(identifier, version)
                check_loadable(fmu.path, library, int(version.split(".")[0]))
        except (archive.FMUArchiveError, FMULoadError) as error:
            raise ExperimentError(f"{experiment_path}: fmu[{i}].path: {error}") from None
    experiment.window.step = bindings.step
    if policy:
        experiment.policy = policy
    if check:
        if experiment.policy not in POLICY_NAMES:
            raise ExperimentError(
                f"{experiment_path}: policy = {experiment.policy!r} is not a policy; expected one of "
                f"{', '.join(POLICY_NAMES)}"
            )
        levels = tuple(len(a.levels) for a in bindings.actions)
        try:
            check_settings(experiment.policy, experiment.policy_settings(), levels)
        except PolicySettingsError as error:
            listed = str(error).replace("\n", "\n  ")
            raise ExperimentError(
                f"{experiment_path}: the settings of policy {experiment.policy!r}:\n  {listed}"
            ) from None
    return experiment, bindings


def check_memory(experiment: Experiment, bindings: Bindings, experiment_path: Path, seeds: int = 1) -> None:
    """Refuse a schedule whose pre-learning windows could not be held in memory (float64, per seed)."""
    per_seed = experiment.schedule.prelearning * bindings.samples * len(bindings.sensors) * 8
    available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if per_seed * seeds > available:
        raise ExperimentError(
            f"{experiment_path}: schedule.prelearning = {experiment.schedule.prelearning} windows of "
            f"{bindings.samples} x {len(bindings.sensors)} samples need {per_seed * seeds / 2**30:.1f} GiB "
            f"for {seeds} seed(s); this machine has {available / 2**30:.1f} GiB"
        )
