"""An experiment file read: the TOML parsed and validated, its paths made absolute, its SSP
system's instances and connections added; and the resolved copy written back as TOML.

The sections themselves are ``cosim.experiment.schema``'s; an SSP is read by
``cosim.experiment.ssd`` and flattened by ``cosim.experiment.system``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from agent.validation import problems
from cosim.experiment.schema import Connection, Experiment, ExperimentError, FMUEntry
from cosim.experiment.ssd import read_system_structure
from cosim.experiment.system import check_against_models, flatten, system_models
from cosim.fmi.model_description import announce_validation


def load_experiment(path: str | Path) -> tuple[Experiment, Path]:
    """Parse and validate the experiment file; FMU paths become absolute.

    Returns the experiment and the file's directory.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ExperimentError(f"{path}: no such experiment file") from None
    except IsADirectoryError:
        raise ExperimentError(f"{path}: a directory, not an experiment file") from None
    except UnicodeDecodeError as error:
        raise ExperimentError(f"{path}: not UTF-8 text (byte {error.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as error:
        raise ExperimentError(f"{path}: not valid TOML ({error})") from None
    experiment = parse_experiment(raw, str(path))
    for entry in experiment.fmu:
        fmu_path = Path(entry.path)
        if not fmu_path.is_absolute():
            fmu_path = (path.parent / fmu_path).resolve()
        entry.path = str(fmu_path)
    return experiment, path.parent


def parse_experiment(raw: dict[str, Any], source: str) -> Experiment:
    """Validate ``raw``; a ``system`` (relative to ``source``'s directory) adds its instances and connections."""
    try:
        experiment = Experiment.model_validate(raw)
    except ValidationError as error:
        raise ExperimentError(_describe(error, source)) from None
    if experiment.system is not None:
        system = Path(experiment.system)
        experiment.system = str(system if system.is_absolute() else (Path(source).parent / system).resolve())
        add_system(experiment, source)
    return experiment


def _describe(error: ValidationError, source: str) -> str:
    lines = [f"{source}: {error.error_count()} problem(s) in the experiment file:"]
    lines += [f"  {line}" for line in problems(error, Experiment)]
    return "\n".join(lines)


def add_system(experiment: Experiment, source: str) -> None:
    """Put ``experiment.system``'s instances and connections before the file's own entries.

    The SSD is held to its FMUs first (``system.check_against_models``); the step it
    proposes, if any, goes to ``experiment.system_step``.
    """
    system = str(experiment.system or "")
    flat = flatten(read_system_structure(system))
    announce_validation([c.source for c in flat.components.values()])
    descriptions = system_models(flat)
    problems = check_against_models(flat, descriptions)
    if problems:
        raise ExperimentError("\n".join(problems))
    if flat.step_hint is not None:
        experiment.propose_step(flat.step_hint.step, flat.step_hint.where)
    entries = [
        FMUEntry.of_system(
            system,
            path=str(component.source),
            instance=instance,
            parameters=flat.parameters.get(instance, {}),
            timeout=60.0,
        )
        for instance, component in flat.components.items()
    ]
    clashes = sorted(set(flat.components) & {entry.instance for entry in experiment.fmu})
    if clashes:
        raise ExperimentError(f"{source}: [[fmu]] instances {clashes} are also components of {experiment.system}")
    links = [
        Connection.of_system(system, flat.written.get(target, ""), source=output, to=target)
        for output, target in flat.connections
    ]
    experiment.fmu = entries + experiment.fmu
    experiment.connection = links + experiment.connection


def resolved_document(experiment: Experiment) -> str:
    """The experiment as TOML with every default filled in and absolute FMU paths.

    What came from the ``system`` stays in it: reading the document again adds it again.
    """
    document = experiment.model_dump(by_alias=True, exclude_none=True)
    document["fmu"] = [dumped for entry, dumped in zip(experiment.fmu, document["fmu"]) if not entry.system_path]
    document["connection"] = [
        dumped for entry, dumped in zip(experiment.connection, document["connection"]) if not entry.system_path
    ]
    import tomli_w

    return tomli_w.dumps(document)
