"""An FMU's modelDescription.xml, read with fmpy and checked for what the master needs.

The master drives FMI 2.0 Co-Simulation FMUs only. Anything else is refused with an
error naming the file and what it is. fmpy's validation problems become warnings:
third-party FMUs often fail it and still run.
"""

from __future__ import annotations

import difflib
import warnings
from pathlib import Path

from fmpy.model_description import ModelDescription, ScalarVariable

SUPPORTED_TYPES = ("Real", "Integer", "Boolean", "Enumeration")


class FMUDescriptionError(ValueError):
    """The FMU cannot be driven by this master (wrong version, kind, or unreadable)."""


class FMUValidationWarning(UserWarning):
    """fmpy's validation found problems in an FMU's model description."""


class UnknownVariableError(KeyError):
    """A variable name the FMU does not have; the message lists the closest names it has."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def read_model_description(path: str | Path) -> ModelDescription:
    """Read and check the model description of the FMU at ``path``.

    Raises ``FMUDescriptionError`` unless it is FMI 2.0 with Co-Simulation; warns
    (``FMUValidationWarning``) with the problems fmpy's validation reports.
    """
    import fmpy
    from fmpy.validation import validate_fmu

    path = Path(path)
    if not path.exists():
        raise FMUDescriptionError(f"{path}: no such FMU")
    version = _declared_version(path)
    if version != "2.0":
        raise FMUDescriptionError(f"{path}: an FMI {version} FMU; this master drives FMI 2.0 Co-Simulation FMUs only")
    try:
        description = fmpy.read_model_description(str(path), validate=False)
    except Exception as error:  # XML errors: fmpy raises several kinds
        raise FMUDescriptionError(f"{path}: its modelDescription.xml cannot be read ({error!r})") from error
    if description.coSimulation is None:
        kinds = "Model Exchange" if description.modelExchange is not None else "no interface"
        raise FMUDescriptionError(
            f"{path}: an FMI 2.0 {kinds} FMU; this master needs Co-Simulation "
            "(re-export it with a Co-Simulation interface)"
        )
    problems = validate_fmu(str(path))
    if problems:
        listed = "\n  ".join(problems)
        warnings.warn(
            f"{path}: fmpy validation reports {len(problems)} problem(s):\n  {listed}",
            FMUValidationWarning,
            stacklevel=2,
        )
    return description


def _declared_version(path: Path) -> str:
    """The fmiVersion attribute, read before parsing the rest (whose layout depends on it)."""
    import xml.etree.ElementTree as ElementTree
    import zipfile

    try:
        if path.is_dir():
            root = ElementTree.parse(path / "modelDescription.xml").getroot()
        else:
            with zipfile.ZipFile(path) as archive:
                root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError, OSError, ElementTree.ParseError) as error:
        raise FMUDescriptionError(
            f"{path}: not a readable FMU (expected a zip archive with a modelDescription.xml; {error})"
        ) from None
    return root.get("fmiVersion", "(no fmiVersion attribute)")


def variables_by_name(description: ModelDescription) -> dict[str, ScalarVariable]:
    return {variable.name: variable for variable in description.modelVariables}


def find_variable(description: ModelDescription, name: str, where: str) -> ScalarVariable:
    """The variable called ``name``; ``where`` says who asked (file, key) for the error."""
    variables = variables_by_name(description)
    if name in variables:
        return variables[name]
    close = difflib.get_close_matches(name, list(variables), n=4, cutoff=0.4)
    hint = f"closest names: {', '.join(close)}" if close else f"it has: {', '.join(sorted(variables)[:20])}"
    raise UnknownVariableError(f"{where}: FMU {description.modelName!r} has no variable {name!r} ({hint})")


def capabilities(description: ModelDescription) -> dict[str, bool | str]:
    """The Co-Simulation capability flags, under their FMI names."""
    cs = description.coSimulation
    return {
        "modelIdentifier": cs.modelIdentifier,
        "canHandleVariableCommunicationStepSize": bool(cs.canHandleVariableCommunicationStepSize),
        "canBeInstantiatedOnlyOncePerProcess": bool(cs.canBeInstantiatedOnlyOncePerProcess),
        "canGetAndSetFMUstate": bool(cs.canGetAndSetFMUstate),
        "canSerializeFMUstate": bool(cs.canSerializeFMUstate),
        "canInterpolateInputs": bool(cs.canInterpolateInputs),
        "needsExecutionTool": bool(cs.needsExecutionTool),
    }


def default_step_size(description: ModelDescription) -> float | None:
    """The DefaultExperiment's stepSize in s, if the FMU declares one."""
    experiment = description.defaultExperiment
    if experiment is None or experiment.stepSize is None:
        return None
    return float(experiment.stepSize)
