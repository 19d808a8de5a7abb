"""Reading YAML configuration into validated, typed objects.

One place turns a YAML file (or a dict built from one) into a pydantic model and turns
pydantic's validation errors into :class:`~emato_sumo.errors.InputError` messages that name
the file, the key path and what is allowed there. What is allowed is read from the model's
JSON schema (types, ranges, choices, the keys of a block), so the constraints written in the
annotations are the ones the messages state.

YAML is read strictly: a key given twice in one mapping is an error (YAML's last-wins rule
would silently drop the first value), and so is a file that is not UTF-8 text.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, TypeAdapter, ValidationError

from emato_sumo.errors import InputError

ModelT = TypeVar("ModelT", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration object: unknown keys are errors, numbers must be finite,
    objects are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _StrictLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key that appears twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, (str, int, float, bool)):
                continue
            line = key_node.start_mark.line + 1
            if key in seen:
                raise InputError(f"appears twice in one mapping (lines {seen[key]} and {line}); keep one", key=str(key))
            seen[key] = line
        return super().construct_mapping(node, deep)


def load_yaml_text(text: str, source: object) -> Any:
    """Parse YAML ``text`` (duplicate keys refused); errors name ``source``."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except InputError as exc:
        raise InputError(exc.reason, source=source, key=exc.key) from None
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML: {exc}", source=source) from None


def read_text_file(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of ``path``; errors say when it is missing, a folder or not text."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"is a folder, not a {what}", source=path)
    if not path.is_file():
        raise InputError(f"{what} not found", source=path)
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file (byte {exc.start} is not UTF-8): expected a YAML {what}", source=path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", source=path) from None


def read_yaml(path: str | Path, what: str = "file") -> dict[str, Any]:
    """Read a YAML mapping from ``path``; errors name the file and what was expected."""
    data = load_yaml_text(read_text_file(path, what), source=path)
    if not isinstance(data, dict):
        found = "nothing (an empty file)" if data is None else f"a {type(data).__name__}"
        raise InputError(f"expected a mapping of keys to values at the top level, found {found}", source=path)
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


# -- what the schema allows --------------------------------------------------------------------


@lru_cache(maxsize=32)
def json_schema(model: Any) -> dict[str, Any]:
    """The JSON schema of a model or dataclass type (cached)."""
    return TypeAdapter(model).json_schema()


def schema_root(model: Any) -> SchemaNode:
    """The root node of ``model``'s JSON schema."""
    schema = json_schema(model)
    return SchemaNode(schema, schema.get("$defs", {}))


class SchemaNode:
    """A node of a JSON schema with its ``$defs`` at hand."""

    def __init__(self, node: dict[str, Any], defs: dict[str, Any]):
        while "$ref" in node:
            node = {**defs[node["$ref"].rsplit("/", 1)[-1]], **{k: v for k, v in node.items() if k != "$ref"}}
        self.node, self.defs = node, defs

    def options(self) -> list[SchemaNode]:
        """The alternatives of a union (``anyOf``), else the node itself."""
        if "anyOf" in self.node:
            return [option for choice in self.node["anyOf"] for option in SchemaNode(choice, self.defs).options()]
        return [self]

    def child(self, part: str | int) -> SchemaNode | None:
        """The node of key ``part`` (a property, or a list index), looked for in every alternative."""
        for option in self.options():
            node = option.node
            if isinstance(part, int) and node.get("type") == "array":
                prefix = node.get("prefixItems", [])
                item = prefix[part] if part < len(prefix) else node.get("items")
                if item:
                    return SchemaNode(item, self.defs)
            elif isinstance(part, str) and part in node.get("properties", {}):
                return SchemaNode(node["properties"][part], self.defs)
            elif isinstance(part, str) and isinstance(node.get("additionalProperties"), dict):
                return SchemaNode(node["additionalProperties"], self.defs)
        return None

    def keys(self) -> list[str]:
        """The keys a mapping node accepts."""
        return [key for option in self.options() for key in option.node.get("properties", {})]

    @property
    def default(self) -> Any:
        """The node's default value (plain data), or :data:`NO_DEFAULT`."""
        return self.node.get("default", NO_DEFAULT)

    def allowed(self) -> str:
        """What the node accepts, in words: ``a finite number in (0, 60]``, ``'paper' or 'full'``."""
        texts = list(dict.fromkeys(_allowed_one(option) for option in self.options()))
        return texts[0] if len(texts) == 1 else ", ".join(texts[:-1]) + " or " + texts[-1]


NO_DEFAULT = object()


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{value:g}"


def _range(node: dict[str, Any]) -> str:
    low = ("(", node["exclusiveMinimum"]) if "exclusiveMinimum" in node else ("[", node.get("minimum"))
    high = (")", node["exclusiveMaximum"]) if "exclusiveMaximum" in node else ("]", node.get("maximum"))
    if low[1] is None and high[1] is None:
        return ""
    if high[1] is None:
        return f" {'>' if low[0] == '(' else '>='} {_number(low[1])}"
    if low[1] is None:
        return f" {'<' if high[0] == ')' else '<='} {_number(high[1])}"
    return f" in {low[0]}{_number(low[1])}, {_number(high[1])}{high[0]}"


def _allowed_one(option: SchemaNode) -> str:
    node = option.node
    if "const" in node:
        return repr(node["const"]) if node["const"] is not None else "null"
    if "enum" in node:
        return " or ".join(repr(value) for value in node["enum"])
    kind = node.get("type")
    if kind == "number":
        return "a finite number" + _range(node)
    if kind == "integer":
        return "a whole number" + _range(node)
    if kind == "boolean":
        return "true or false"
    if kind == "null":
        return "null"
    if kind == "string":
        return f"a text matching {node['pattern']}" if "pattern" in node else "a text"
    if kind == "array":
        prefix = node.get("prefixItems")
        if prefix:
            items = [SchemaNode(item, option.defs).allowed() for item in prefix]
            each = f"[{', '.join(items)}]" if len(set(items)) > 1 else f"each {items[0]}"
            return f"a list of {len(items)} values ({each})"
        what = {0: "a list", 1: "a non-empty list"}.get(node.get("minItems", 0), f"a list of at least {node.get('minItems')} values")
        return f"{what} (each {SchemaNode(node['items'], option.defs).allowed()})" if node.get("items") else what
    if kind == "object":
        keys = option.keys()
        return f"a mapping of {', '.join(keys)}" if keys else "a mapping"
    return "a value"


def schema_location(model: Any, loc: tuple[Any, ...], unknown_last: bool = False) -> tuple[tuple[Any, ...], SchemaNode | None, int | None]:
    """Where a pydantic error location points: its key path without the labels of union
    branches (``float``, ``literal['paper']``, ``function-after[...]``), the schema node there
    (``None`` at an unknown key, the last part of ``loc`` when ``unknown_last``) and, when the
    location passes a union's branch label, the length of the path up to that union."""
    node: SchemaNode | None = schema_root(model)
    path: list[Any] = []
    union_at = None
    for index, part in enumerate(loc):
        if isinstance(part, str) and part.startswith("function-"):
            continue
        child = node.child(part) if node is not None else None
        if child is None and node is not None and not (unknown_last and index == len(loc) - 1):
            union_at = len(path) if union_at is None else union_at
            continue  # the label of a union's branch
        path.append(part)
        node = child
    return tuple(path), node, union_at


def _got(value: Any) -> str:
    if isinstance(value, float) and math.isnan(value):
        return ".nan"
    if isinstance(value, float) and math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


_UNKNOWN_KEY = ("extra_forbidden", "unexpected_keyword_argument")


def _describe(error: dict[str, Any], node: SchemaNode | None, parent: SchemaNode | None) -> str:
    kind = error["type"]
    if kind in _UNKNOWN_KEY:
        keys = parent.keys() if parent is not None else []
        return "unknown key" + (f"; allowed here: {', '.join(keys)}" if keys else "")
    if kind in ("missing", "missing_argument"):
        return "required key is missing" + (f": give {node.allowed()}" if node is not None else "")
    if kind in ("value_error", "assertion_error"):
        return error["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    got = f" (got {_got(error['input'])})" if "input" in error else ""
    if node is not None:
        return f"must be {node.allowed()}{got}"
    return f"{error['msg']}{got}"


def _problems(exc: ValidationError, model: Any) -> dict[tuple[Any, ...], str]:
    """One message per bad key path: an error inside a union's branch is reported at the
    union (what any branch allows), and an error at a key with errors below it is left out
    (the deeper one says more)."""
    found: dict[tuple[Any, ...], str] = {}
    whole_value: set[tuple[Any, ...]] = set()  # union keys reported with the value given there
    for error in exc.errors():
        loc = tuple(error["loc"])
        path, node, union_at = schema_location(model, loc, unknown_last=error["type"] in _UNKNOWN_KEY)
        cause = error.get("ctx", {}).get("error")
        if isinstance(cause, KeyedValueError):
            found[(*path, *cause.key.split("."))] = _describe(error, node, None)
            continue
        if union_at is not None and error["type"] not in ("value_error", "assertion_error"):
            at_union = len(path) == union_at  # else the error is inside a branch: its input is a part of the value
            path = path[:union_at]
            node = schema_location(model, path)[1]
            if path in found and (path in whole_value or not at_union):
                continue
            if at_union:
                whole_value.add(path)
            else:
                error = {k: v for k, v in error.items() if k != "input"}
        parent = schema_location(model, path[:-1])[1] if path else None
        found[path] = _describe(error, node, parent)
    return {path: message for path, message in found.items()
            if not any(other[: len(path)] == path and len(other) > len(path) for other in found)}


def validation_error(exc: ValidationError, source: object, model: Any) -> InputError:
    """Turn a pydantic ``ValidationError`` of ``model`` into an :class:`InputError` naming
    every bad key once, with what is allowed there."""
    lines = {key_path(path) or "<top level>": message for path, message in _problems(exc, model).items()}
    if len(lines) == 1:
        (key, message), = lines.items()
        return InputError(message, source=source, key=key)
    return InputError("\n  " + "\n  ".join(f"{key}: {message}" for key, message in lines.items()), source=source)


def nested_validation_error(exc: ValidationError, prefix: tuple[Any, ...]) -> ValidationError:
    """``exc`` (the errors of a block validated on its own) with every location moved under
    ``prefix``, to be raised from the enclosing model's validator."""
    return ValidationError.from_exception_data(exc.title, [
        {"type": e["type"], "loc": (*prefix, *e["loc"]), "input": e["input"], **({"ctx": e["ctx"]} if "ctx" in e else {})}
        for e in exc.errors()
    ])


def parse(model: type[ModelT], data: Any, source: object) -> ModelT:
    """Validate ``data`` into ``model``; raise :class:`InputError` naming ``source`` and keys."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, source, model) from None
