"""Reading YAML configuration into validated, typed objects.

One place turns a YAML file (or a dict built from one) into a pydantic model and turns
pydantic's validation errors into :class:`~emato_sumo.errors.InputError` messages that name
the file, the key path and what is allowed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from emato_sumo.errors import InputError

ModelT = TypeVar("ModelT", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration object: unknown keys are errors, objects are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; errors name the file and what was expected."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", source=path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML: {exc}", source=path) from exc
    if not isinstance(data, dict):
        raise InputError(
            f"expected a mapping of keys to values at the top level, found {type(data).__name__}",
            source=path,
        )
    return data


class KeyedValueError(ValueError):
    """A validation failure of a whole model that belongs to one key (``key`` dotted path)."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


def key_path(loc: tuple[Any, ...]) -> str:
    """Dotted key path of a pydantic error location (list indices as ``[i]``)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _describe(error: dict[str, Any]) -> str:
    kind = error["type"]
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    message = error["msg"]
    if kind not in ("value_error", "assertion_error") and "input" in error:
        message += f" (got {error['input']!r})"
    return message.removeprefix("Value error, ")


def validation_error(exc: ValidationError, source: object, prefix: str = "") -> InputError:
    """Turn a pydantic ``ValidationError`` into an :class:`InputError` naming every bad key."""
    lines = []
    first_key = None
    for error in exc.errors():
        loc = key_path(tuple(part for part in error["loc"] if not str(part).startswith("function-")))
        cause = error.get("ctx", {}).get("error")
        if isinstance(cause, KeyedValueError):
            loc = ".".join(p for p in (loc, cause.key) if p)
        key = ".".join(p for p in (prefix, loc) if p) or "<top level>"
        first_key = first_key or key
        lines.append(f"{key}: {_describe(error)}")
    message = lines[0].split(": ", 1)[1] if len(lines) == 1 else "\n  " + "\n  ".join(lines)
    return InputError(message, source=source, key=first_key if len(lines) == 1 else None)


def parse(model: type[ModelT], data: Any, source: object, prefix: str = "") -> ModelT:
    """Validate ``data`` into ``model``; raise :class:`InputError` naming ``source`` and keys."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, source, prefix) from None
