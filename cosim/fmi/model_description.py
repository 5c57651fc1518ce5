"""An FMU's modelDescription.xml, read with fmpy and checked for what the master needs.

The master drives FMI 2.0 and FMI 3.0 Co-Simulation FMUs. Anything else (FMI 1.0, an FMU
with ModelExchange or ScheduledExecution only) is refused with an error naming the file
and the interfaces it has, as the standard names them. fmpy's validation problems become
warnings: third-party FMUs often fail it and still run. A validation that will take long
(a large FMU, or several FMUs, not validated before) is announced on stderr.

FMI 3.0 variables may be arrays; the experiment file names one element as
``name[i]`` (``name[i,j]`` for more dimensions), 1-based as in FMI's structured names.
An array of more than ``MAX_ARRAY_ELEMENTS`` values, or whose start values are not
numbers, is refused before anything is allocated for it (``checked_array``).
"""

from __future__ import annotations

import difflib
import re
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from fmpy.model_description import ModelDescription, ModelVariable

from cosim.fmi.archive import shown
from cosim.fmi.validation_cache import is_cached, validation_problems

# the variable types the master reads and sets, by FMI major version
SUPPORTED_TYPES = {
    2: ("Real", "Integer", "Boolean", "Enumeration"),
    3: (
        "Float64",
        "Float32",
        "Int8",
        "UInt8",
        "Int16",
        "UInt16",
        "Int32",
        "UInt32",
        "Int64",
        "UInt64",
        "Boolean",
        "Enumeration",
    ),
}
_KINDS = {
    "Real": "float",
    "Float64": "float",
    "Float32": "float",
    "Boolean": "boolean",
    "String": "string",
}  # the rest: integers
_warned: dict = {}  # the warning registry: each FMU's validation warning is shown once per process
# the interface elements of a model description, as the standard names them, and fmpy's attributes
INTERFACES = {
    "CoSimulation": "coSimulation",
    "ModelExchange": "modelExchange",
    "ScheduledExecution": "scheduledExecution",
}
MAX_ARRAY_ELEMENTS = 2**24  # values of one array variable the master reads or writes (128 MiB of Float64)
LONG_VALIDATION_BYTES = 8 * 2**20  # an FMU this large takes fmpy seconds to validate
_ELEMENT = re.compile(r"^(?P<name>.+)\[(?P<indices>\s*\d+\s*(,\s*\d+\s*)*)\]$")


class FMUDescriptionError(ValueError):
    """The FMU cannot be driven by this master (wrong version, kind, or unreadable)."""


class FMUValidationWarning(UserWarning):
    """fmpy's validation found problems in an FMU's model description."""


class UnknownVariableError(KeyError):
    """A variable name the FMU does not have; the message lists the closest names it has."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def read_model_description(
    path: str | Path, use_validation_cache: bool = True, co_simulation: bool = True
) -> ModelDescription:
    """Read and check the model description of the FMU at ``path``.

    Raises ``FMUDescriptionError`` unless it is FMI 2.0 or 3.0 with Co-Simulation (without
    ``co_simulation``, any interface: ``cogmech inspect`` describes what it cannot drive);
    warns (``FMUValidationWarning``) with the problems fmpy's validation reports, once per
    process for a given FMU, pointing at its model description rather than at Python code.
    fmpy's validation runs once per FMU content (``validation_cache``).
    """
    import fmpy

    path = Path(path)
    if not path.exists():
        raise FMUDescriptionError(f"{shown(path)}: no such FMU")
    version = _declared_version(path)
    if version != "2.0" and not version.startswith("3."):
        raise FMUDescriptionError(
            f"{shown(path)}: an FMI {version} FMU; this master drives FMI 2.0 and 3.0 Co-Simulation FMUs only "
            "(re-export it as FMI 2.0 or 3.0)"
        )
    try:
        description = fmpy.read_model_description(str(path), validate=False)
    except Exception as error:  # XML errors: fmpy raises several kinds
        raise FMUDescriptionError(f"{shown(path)}: its modelDescription.xml cannot be read ({error!r})") from error
    if co_simulation and description.coSimulation is None:
        has = " and ".join(interfaces(description)) or "no interface element"
        raise FMUDescriptionError(
            f"{shown(path)}: an FMI {version} FMU with {has}; this master drives CoSimulation only "
            "(re-export it with a CoSimulation interface)"
        )
    announce_validation([path], use_validation_cache)
    problems = validation_problems(path, use_cache=use_validation_cache)
    if problems:
        _warn_once(path, problems)
    return description


def interfaces(description: ModelDescription) -> list[str]:
    """The interfaces the FMU declares, as the standard names them (CoSimulation, ModelExchange, ...)."""
    return [name for name, attribute in INTERFACES.items() if getattr(description, attribute, None) is not None]


_announced: set[str] = set()


def announce_validation(paths: list[Path], use_cache: bool = True) -> None:
    """One line on stderr before fmpy validates a large FMU, or several, for the first time."""
    present = [Path(p) for p in paths if Path(p).exists()]  # a missing one is reported when it is read
    waiting = [p for p in present if str(p) not in _announced and not (use_cache and is_cached(p))]
    if not waiting:
        return
    size = sum(p.stat().st_size for p in waiting if p.is_file())
    if len(waiting) > 1 or size > LONG_VALIDATION_BYTES:
        named = shown(waiting[0]) if len(waiting) == 1 else f"{len(waiting)} FMUs"
        megabytes = f" ({size / 2**20:.0f} MiB)" if size >= 2**20 else ""
        print(
            f"cogmech: validating {named}{megabytes} with fmpy; this takes a while once, the result is cached",
            file=sys.stderr,
            flush=True,
        )
    _announced.update(str(p) for p in waiting)


def _warn_once(path: Path, problems: list[str]) -> None:
    """One warning per FMU and process, located in the FMU (no Python source line is shown)."""
    listed = "\n  ".join(problems)
    line = re.search(r"line (\d+)", problems[0])
    warnings.warn_explicit(
        f"fmpy validation reports {len(problems)} problem(s):\n  {listed}",
        FMUValidationWarning,
        filename=f"{shown(path)}!modelDescription.xml",
        lineno=int(line.group(1)) if line else 1,
        registry=_warned,
    )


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
            f"{shown(path)}: not a readable FMU (expected a zip archive with a modelDescription.xml; {error})"
        ) from None
    return root.get("fmiVersion", "(no fmiVersion attribute)")


def fmi_major(description: ModelDescription) -> int:
    return int(description.fmiVersion.split(".")[0])


def call_type(variable: ModelVariable, major: int) -> str:
    """The type of the get/set call for ``variable``: Enumerations go as Integer (2.0) or Int64 (3.0)."""
    if variable.type == "Enumeration":
        return "Integer" if major == 2 else "Int64"
    return variable.type


def value_kind(type_name: str) -> str:
    """``float``, ``integer``, ``boolean`` or ``string``: what values of an FMI type are, whatever their width."""
    return _KINDS.get(type_name, "integer")


def variables_by_name(description: ModelDescription) -> dict[str, ModelVariable]:
    return {variable.name: variable for variable in description.modelVariables}


def find_variable(description: ModelDescription, name: str, where: str) -> ModelVariable:
    """The variable called ``name``; ``where`` says who asked (file, key) for the error."""
    variables = variables_by_name(description)
    if name in variables:
        return variables[name]
    close = closest_names(name, list(variables))
    hint = f"closest names: {', '.join(close)}" if close else f"it has: {', '.join(sorted(variables)[:20])}"
    raise UnknownVariableError(f"{where}: FMU {description.modelName!r} has no variable {name!r} ({hint})")


def closest_names(name: str, names: list[str]) -> list[str]:
    """Up to four of ``names`` that look like ``name``, closest first (for "did you mean")."""
    return difflib.get_close_matches(name, names, n=4, cutoff=0.4)


def declared_unit(variable: ModelVariable) -> str | None:
    """The variable's unit, its own or its declared type's; None when it has none (an empty unit is none)."""
    declared = getattr(variable.declaredType, "unit", None) if variable.declaredType is not None else None
    return variable.unit or declared or None


def find_element(description: ModelDescription, text: str, where: str) -> tuple[ModelVariable, int | None]:
    """The variable ``text`` names and, for ``name[i]`` of an array, the element's 0-based flat index.

    A variable whose own name has brackets (FMI 2.0 flattens arrays that way) is found by
    that name first.
    """
    variables = variables_by_name(description)
    match = _ELEMENT.match(text)
    if text in variables or match is None or match["name"] not in variables:
        return find_variable(description, text, where), None
    variable = variables[match["name"]]
    shape = tuple(variable.shape or ())
    indices = [int(i) for i in match["indices"].split(",")]
    if len(indices) != len(shape) or any(not 1 <= i <= n for i, n in zip(indices, shape)):
        expected = f"shape {list(shape)}, indices from 1" if shape else "a scalar, without an index"
        raise UnknownVariableError(
            f"{where}: {text!r} is not an element of {variable.name!r} in FMU {description.modelName!r} ({expected})"
        )
    flat = 0
    for index, extent in zip(indices, shape):  # row-major, as FMI 3.0 orders array values
        flat = flat * extent + (index - 1)
    return variable, flat


def element_names(variable: ModelVariable) -> list[str]:
    """``name[1]``, ``name[2]``, ... for every element of an array variable, in row-major order."""
    import itertools

    shape = tuple(variable.shape or ())
    return [
        f"{variable.name}[{','.join(str(i + 1) for i in index)}]"
        for index in itertools.product(*(range(n) for n in shape))
    ]


def size(variable: ModelVariable) -> int:
    """Values behind the variable's value reference (1 for a scalar)."""
    count = 1
    for extent in variable.shape or ():
        count *= int(extent)
    return count


def checked_array(variable: ModelVariable, where: str) -> None:
    """Refuse an array the master could not hold (``MAX_ARRAY_ELEMENTS``) or whose start values
    are not of its type, before anything is allocated for it; ``where`` names the FMU."""
    count = size(variable)
    if count > MAX_ARRAY_ELEMENTS:
        raise FMUDescriptionError(
            f"{where}: array {variable.name!r} has shape {list(variable.shape)} ({count} values); the master "
            f"reads and writes arrays of up to {MAX_ARRAY_ELEMENTS} values"
        )
    try:
        start_values(variable)
    except (ValueError, OverflowError):
        raise FMUDescriptionError(
            f"{where}: array {variable.name!r} has start {str(variable.start)[:60]!r}, which is not "
            f"{count} {variable.type} value(s) separated by spaces"
        ) from None


def start_values(variable: ModelVariable) -> list:
    """One start value per element (FMI 3.0 lists an array's in row-major order; one value fills all).

    Without a declared start, zeros (false): the value the master assumes until it writes one.
    """
    kind = value_kind(variable.type)
    words = str(variable.start).split() if variable.start is not None else []
    converters: dict[str, Callable[[str], object]] = {
        "float": float,
        "integer": lambda word: int(float(word)),
        "boolean": _boolean,
    }
    convert = converters[kind]
    values = [convert(word) for word in words] or [convert("0")]
    count = size(variable)
    return values * count if len(values) == 1 else values[:count] + [convert("0")] * (count - len(values))


def _boolean(word: str) -> bool:
    if word not in ("true", "false", "1", "0"):
        raise ValueError(word)
    return word in ("true", "1")


def enumeration_items(variable: ModelVariable) -> dict[str, int]:
    """An Enumeration variable's items, name -> value (empty for other types)."""
    declared = variable.declaredType
    if variable.type != "Enumeration" or declared is None:
        return {}
    return {item.name: int(item.value) for item in declared.items}


def capabilities(description: ModelDescription) -> dict[str, bool | str]:
    """The Co-Simulation capability flags, under their FMI names (which differ between 2.0 and 3.0)."""
    cs = description.coSimulation
    state = "FMUState" if fmi_major(description) == 3 else "FMUstate"
    flags: dict[str, bool | str] = {
        "modelIdentifier": cs.modelIdentifier,
        "canHandleVariableCommunicationStepSize": bool(cs.canHandleVariableCommunicationStepSize),
        "canBeInstantiatedOnlyOncePerProcess": bool(cs.canBeInstantiatedOnlyOncePerProcess),
        f"canGetAndSet{state}": bool(cs.canGetAndSetFMUstate),
        f"canSerialize{state}": bool(cs.canSerializeFMUstate),
    }
    if fmi_major(description) == 3:
        flags["hasEventMode"] = bool(cs.hasEventMode)
        flags["providesIntermediateUpdate"] = bool(cs.providesIntermediateUpdate)
        flags["mightReturnEarlyFromDoStep"] = bool(cs.mightReturnEarlyFromDoStep)
    else:
        flags["canInterpolateInputs"] = bool(cs.canInterpolateInputs)
    flags["needsExecutionTool"] = bool(cs.needsExecutionTool)
    return flags


def default_step_size(description: ModelDescription) -> float | None:
    """The DefaultExperiment's stepSize in s, if the FMU declares one."""
    experiment = description.defaultExperiment
    if experiment is None or experiment.stepSize is None:
        return None
    return float(experiment.stepSize)
