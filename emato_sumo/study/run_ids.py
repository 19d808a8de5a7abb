"""Run ids of a sweep: unique and stable by construction, and the sweep's duplicate checks.

A run id joins one ``<key>-<label>`` part per sweep key (``slope-flat__algorithm-EMATO-R``;
``single`` without a sweep). A value's label depends on that value alone, so the same sweep
value always gives the same id whatever else the sweep lists, and it is injective:

* a plain name or number is its own label (``flat``, ``EMATO-R``, ``20``, ``0.5``);
* anything else (a file path, a mapping or list, text with other characters or that YAML
  reads as a number, a boolean or null) is a readable abbreviation plus ``~`` and eight hex
  digits of the SHA-1 of the value's canonical JSON: ``a/prof.csv`` -> ``prof~3c0e5d1a``.

Plain labels never contain ``~``, so the two forms cannot meet. Distinct values whose runs
nevertheless describe the same scenario (``[flat, flat]``, ``[1, 1.0]``, a file under two
spellings) are input errors: :func:`check_distinct_runs`.

:func:`scenario_hash` identifies what a run computes: a finished run whose folder records
the same hash is not run again.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from emato_sumo.core.io import file_sha256
from emato_sumo.errors import InputError

if TYPE_CHECKING:
    from emato_sumo.study.scenario import Scenario

NO_SWEEP_ID = "single"
PART_SEPARATOR = "__"
HASH_SEPARATOR = "~"
ABBREVIATION_CHARS = 24
_PLAIN = re.compile(r"^[A-Za-z0-9]+(?:[.-][A-Za-z0-9]+|_[A-Za-z0-9]+)*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9.-]+")
FILE_KEYS = ("vehicle", "slope", "cycle", "network")
NOT_HASHED = (("output", "dir"), ("solver", "compiled"))  # where results go; compiled and uncompiled NLPs solve alike


def canonical(value: Any) -> str:
    """The value's canonical JSON text (sorted keys, tuples as lists)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _is_plain(value: Any) -> bool:
    if isinstance(value, bool) or value is None:
        return False
    if isinstance(value, (int, float)):
        return _PLAIN.match(repr(value).removeprefix("-")) is not None
    return isinstance(value, str) and _PLAIN.match(value) is not None and yaml.safe_load(value) == value


def _abbreviation(value: Any) -> str:
    if isinstance(value, str) and ("/" in value or "\\" in value):
        text = Path(value.replace("\\", "/")).stem
    elif isinstance(value, dict):
        text = "_".join(f"{k}-{v}" for k, v in sorted(value.items()))
    elif isinstance(value, (list, tuple)):
        text = "_".join(str(v) for v in value)
    else:
        text = str(value)
    return _UNSAFE.sub("_", text).strip("_.-")[:ABBREVIATION_CHARS] or "value"


def value_label(value: Any) -> str:
    """The label of one sweep value in run ids (see the module docstring)."""
    if _is_plain(value):
        return repr(value) if isinstance(value, (int, float)) else value
    digest = hashlib.sha1(canonical(value).encode()).hexdigest()[:8]
    return f"{_abbreviation(value)}{HASH_SEPARATOR}{digest}"


def run_id(sweep_values: dict[str, Any]) -> str:
    """The run id of one combination of sweep values (``single`` without a sweep)."""
    if not sweep_values:
        return NO_SWEEP_ID
    return PART_SEPARATOR.join(f"{key.split('.')[-1]}-{value_label(value)}" for key, value in sweep_values.items())


def check_distinct_values(sweep: dict[str, Sequence[Any]], source: object) -> None:
    """Every sweep key lists each value once (compared by canonical JSON)."""
    for key, values in sweep.items():
        seen: set[str] = set()
        for value in values:
            text = canonical(value)
            if text in seen:
                raise InputError(f"the value {value!r} is listed more than once; each value of a sweep must be distinct",
                                 source=source, key=f"sweep.{key}")
            seen.add(text)


def check_distinct_runs(runs: Sequence[tuple[dict[str, Any], dict[str, Any]]], source: object) -> None:
    """No two runs describe the same scenario.

    ``runs``: ``(sweep values, fully resolved scenario)`` per run. Raises an input error
    naming both runs' sweep values when two resolved scenarios are equal.
    """
    first_with: dict[str, dict[str, Any]] = {}
    for values, resolved in runs:
        text = canonical(resolved)
        if text in first_with:
            def describe(v: dict[str, Any]) -> str:
                return ", ".join(f"{k}={x!r}" for k, x in v.items())
            raise InputError(f"the runs {describe(first_with[text])} and {describe(values)} describe the same scenario; "
                             "list each value once", source=source, key="sweep")
        first_with[text] = values


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 of what a run computes: the fully resolved scenario (less ``output.dir``,
    which says only where the results go, and ``solver.compiled``, since compiled and
    uncompiled NLP functions give identical results) and the content of every file it names
    by path (vehicle, slope profile, cycles, network), so that editing such a file reruns its runs.

    Named presets (the packaged vehicles; the paper's cycles by name, packaged or from ``$EMATO_CYCLES``) and
    the package's code are not part of it.
    """
    resolved = scenario.resolved()
    for section, key in NOT_HASHED:
        resolved[section] = {k: v for k, v in resolved[section].items() if k != key}
    files = {}
    for key in FILE_KEYS:
        value = resolved.get(key)
        for name in value if isinstance(value, list) else [value]:
            if isinstance(name, str) and Path(name).is_file():
                files[name] = file_sha256(name)
    return hashlib.sha256(canonical({"scenario": resolved, "files": files}).encode()).hexdigest()
