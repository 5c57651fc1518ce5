"""A structure file read: the TOML parsed and validated, its file names made absolute.

Every error is a ``StructureError`` of one line, ``FILE: KEY: what is wrong``, naming the
first problem pydantic found (a user fixes one key at a time; the next run names the next).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import ValidationError

from fmu_build.structure_file import SOURCE_KEYS, Structure, StructureError

FILE_KEYS = ("file", "stiffness", "mass", "dof_map", "node_sets")  # [model] keys that name files


def load_structure(path: str | Path) -> Structure:
    """Parse and validate the structure file at ``path``; the model's files become absolute paths that exist."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StructureError(f"{path}: no such structure file") from None
    except IsADirectoryError:
        raise StructureError(f"{path}: a directory, not a structure file") from None
    except UnicodeDecodeError as error:
        raise StructureError(f"{path}: not UTF-8 text (byte {error.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as error:
        raise StructureError(f"{path}: not valid TOML ({error})") from None
    try:
        structure = Structure.model_validate(raw)
    except ValidationError as error:
        raise StructureError(f"{path}: {first_problem(error)}") from None
    _resolve_files(structure, path)
    return structure


def first_problem(error: ValidationError) -> str:
    """``key: message`` for pydantic's first error, the key as written in TOML (``output[1].direction``).

    An unknown key comes first: a misspelt key is also reported missing under its right name.
    """
    problem = sorted(error.errors(), key=lambda p: p["type"] != "extra_forbidden")[0]
    key = ""
    for part in problem["loc"]:
        if isinstance(part, int):
            key += f"[{part}]"
        elif part not in ("str", "int", "float", "tuple[float, float, float]") and not str(part).startswith(
            ("function-", "literal[")
        ):
            key += f".{part}" if key else str(part)
    message = problem["msg"].removeprefix("Value error, ")
    if problem["type"] == "extra_forbidden":
        message = "unknown key"
    elif problem["type"] == "missing":
        message = "missing; this key is required"
    elif "input" in problem and not isinstance(problem["input"], dict | list):
        message += f" (got {problem['input']!r})"
    return f"{key or '(top level)'}: {message}"


def _resolve_files(structure: Structure, path: Path) -> None:
    model = structure.model
    for key in FILE_KEYS:
        value = getattr(model, key)
        if value is not None and key in SOURCE_KEYS[model.source]:
            setattr(model, key, str(_existing(path, f"model.{key}", value)))
    model.group_stiffness = {
        group: str(_existing(path, f"model.group_stiffness.{group}", value))
        for group, value in model.group_stiffness.items()
    }
    if model.source == "gmsh" and Path(model.file or "").suffix not in (".geo", ".msh"):
        raise StructureError(f"{path}: model.file: {model.file} is neither a .geo nor a .msh file")
    if model.source == "calculix" and Path(model.file or "").suffix.lower() != ".inp":
        raise StructureError(f"{path}: model.file: {model.file} is not an .inp deck")


def _existing(path: Path, key: str, value: str) -> Path:
    resolved = Path(value) if Path(value).is_absolute() else (path.parent / value).resolve()
    if not resolved.is_file():
        raise StructureError(f"{path}: {key}: no such file {resolved}")
    return resolved
