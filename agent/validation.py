"""Pydantic validation errors as one line per problem, naming the key as written in TOML.

The experiment file (``cosim.experiment``) and the agent's settings (``agent.settings``)
are both validated by pydantic models; this turns pydantic's error list into lines like
``agent.context_slots: Input should be greater than 0 (got 0)`` or, for a misspelt key,
``schedule.activ: unknown key; expected one of: prelearning, active``.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import UnionType
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError


def problems(error: ValidationError, model: type[BaseModel], prefix: tuple[str, ...] = ()) -> list[str]:
    """One ``key: message`` line per problem; ``model`` is the validated model, ``prefix`` its own key."""
    lines = []
    for problem in error.errors():
        loc = tuple(prefix) + tuple(problem["loc"])
        message = problem["msg"].removeprefix("Value error, ")
        if problem["type"] == "extra_forbidden":
            allowed = allowed_keys(model, tuple(problem["loc"][:-1]))
            message = f"unknown key; expected one of: {', '.join(allowed)}" if allowed else "unknown key"
        elif problem["type"] == "missing":
            message = "missing; this key is required"
        elif "input" in problem and not isinstance(problem["input"], dict):
            message += f" (got {problem['input']!r})"
        lines.append(f"{key(loc) or '(top level)'}: {message}")
    return lines


def key(loc: tuple) -> str:
    """``("action", 0, "levels")`` -> ``action[0].levels``."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        elif part in ("bool", "int", "float", "str"):  # pydantic's union branch names, not keys
            continue
        else:
            text += f".{part}" if text else str(part)
    return text


def allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """The keys a table at ``loc`` inside ``model`` may hold (aliases where they are used)."""
    current: Any = model
    keyed = False  # the part before was a table of models (``dict[str, Model]``): this part is its key
    for part in loc:
        if keyed or isinstance(part, int) or not _is_model(current):
            keyed = False
            continue
        if part not in current.model_fields:
            return []
        annotation = current.model_fields[part].annotation
        keyed = _is_table(annotation)
        current = _inner_model(annotation)
    if _is_model(current):
        return [field.alias or name for name, field in current.model_fields.items()]
    return []


def _is_model(value: Any) -> bool:
    return isinstance(value, type) and issubclass(value, BaseModel)


def _is_table(annotation: Any) -> bool:
    if get_origin(annotation) in (dict, Mapping):
        return True
    return get_origin(annotation) in (Union, UnionType) and any(_is_table(a) for a in get_args(annotation))


def _inner_model(annotation: Any) -> Any:
    if _is_model(annotation):
        return annotation
    for argument in get_args(annotation):
        found = _inner_model(argument)
        if found is not None:
            return found
    return None
