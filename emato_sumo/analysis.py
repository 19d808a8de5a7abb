"""Results as pandas tables: one row per ego run, and the per-step rows of selected runs.

:func:`load_results` reads every finished run folder below a path (a folder holding
``scenario.yaml`` and a readable ``summary.csv``): the summary's columns, then every value of the run's
resolved scenario as a column named by its dotted key (``acc.d_min_m``, ``weights.w_f``,
``traffic.seed``; lists as YAML text), then the run's record (``sumo_version``,
``emission_class``, ``network``, ``seed``, ``scenario_hash``). The summary already holds one
column per sweep key. Text columns are categoricals whose categories keep the order in which
the runs list them (sweep order), so tables and figures follow the study's order.

:func:`load_timeseries` returns the ``timeseries.csv`` rows of the runs that match filters
on those columns (and on the timeseries' own columns), with the run-level labels attached.

A run folder below the path that is not finished is never skipped silently: a run that
failed (its folder holds ``error.txt``), one whose ``summary.csv`` or ``scenario.yaml`` is
missing or cannot be read, and one its sweep's summary lists but whose folder is gone are
:class:`SkippedRun` s (:func:`skipped_runs`). :func:`load_results` raises an
:class:`~emato_sumo.errors.InputError` listing them, unless ``allow_incomplete=True``: then
it warns (:class:`IncompleteResultsWarning`) and lists them in the frame's
``attrs["skipped_runs"]``, which the report states beside every table they affect.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from emato_sumo.errors import InputError
from emato_sumo.study.outputs import ERROR_FILE, SCENARIO_FILE, SUMMARY_FILE, TIMESERIES_FILE

RUN_RECORD_KEYS = ("sumo_version", "emission_class", "network", "seed", "scenario_hash")
RUN_DIR_COLUMN = "run_dir"
RUN_LABELS = ("scenario", "kind", "vehicle", "slope")  # attached to timeseries rows, with the sweep keys
SWEEP_KEYS_ATTR = "sweep_keys"
SAME_AS_SUMMARY = ("name", "kind", "algorithm", "sweep")  # the summary's scenario, kind, algorithm; the run's own sweep is empty
SKIPPED_ATTR = "skipped_runs"  # attrs key of the runs load_results(allow_incomplete=True) left out
REQUIRED_SUMMARY_COLUMNS = ("run_id", "scenario", "kind", "algorithm", "vehicle_id", "duration_s", "distance_m", "fuel_ml")


@dataclass(frozen=True)
class SkippedRun:
    """A run folder below a results path that :func:`load_results` could not load, and why
    (``failed: ...``, ``no summary.csv``, ``summary.csv unreadable: ...``, ``folder missing``)."""

    scenario: str  # the scenario folder's name
    run_id: str  # the run folder's name
    reason: str

    def __str__(self) -> str:
        return f"{self.scenario}/{self.run_id} ({self.reason})"


class IncompleteResultsWarning(UserWarning):
    """:func:`load_results` left out runs that are missing or failed (``allow_incomplete=True``)."""


def _sweep_order(folder: Path) -> dict[str, int]:
    """Run id -> position in the sweep summary of the scenario folder ``folder`` (if it has one)."""
    summary = folder / SUMMARY_FILE
    if (folder / SCENARIO_FILE).is_file() or not summary.is_file():
        return {}
    try:
        ids = pd.read_csv(summary, usecols=["run_id"])["run_id"]
    except (OSError, UnicodeDecodeError, ValueError):  # not a sweep's summary: no order
        return {}
    return {run_id: i for i, run_id in enumerate(dict.fromkeys(ids))}


def run_folders(path: str | Path) -> list[Path]:
    """The finished run folders at or below ``path``: by scenario folder, and within one in
    the order of its sweep summary (the sweep's order; runs it does not list after, by name)."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such results folder", source=path)
    found = sorted(p.parent for p in path.rglob(SUMMARY_FILE) if (p.parent / SCENARIO_FILE).is_file() and _run_state(p.parent) is None)
    orders = {parent: _sweep_order(parent) for parent in {f.parent for f in found}}
    return sorted(found, key=lambda f: (str(f.parent), orders[f.parent].get(f.name, len(orders[f.parent])), f.name))


def _last_line(path: Path) -> str:
    lines = [line for line in path.read_text(errors="replace").splitlines() if line.strip()]
    return lines[-1].strip() if lines else "no message"


def _read_summary(folder: Path) -> pd.DataFrame:
    """The rows of ``folder/summary.csv``; :class:`ValueError` saying why when it is not a run's summary."""
    try:
        summary = pd.read_csv(folder / SUMMARY_FILE)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ValueError(f"{SUMMARY_FILE} unreadable: {str(exc).strip() or type(exc).__name__}") from None
    lacking = [c for c in REQUIRED_SUMMARY_COLUMNS if c not in summary.columns]
    if lacking or summary.empty:
        raise ValueError(f"{SUMMARY_FILE} unreadable: " + (f"no column {', '.join(lacking)}" if lacking else "no rows"))
    return summary


def _run_state(folder: Path) -> str | None:
    """Why the run folder ``folder`` (it holds ``scenario.yaml`` or ``error.txt``) cannot be
    loaded, ``None`` when it can."""
    if (folder / SUMMARY_FILE).is_file() and (folder / SCENARIO_FILE).is_file():
        try:
            _read_summary(folder)
            yaml.safe_load((folder / SCENARIO_FILE).read_text())["run"]
        except ValueError as exc:
            return str(exc)
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError):
            return f"{SCENARIO_FILE} unreadable"
        return None
    if (folder / ERROR_FILE).is_file():
        return f"failed: {_last_line(folder / ERROR_FILE)}"
    return f"no {SUMMARY_FILE}" if (folder / SCENARIO_FILE).is_file() else f"no {SCENARIO_FILE}"


def skipped_runs(path: str | Path) -> list[SkippedRun]:
    """The runs at or below ``path`` that :func:`run_folders` leaves out: folders holding a
    ``scenario.yaml`` or an ``error.txt`` (not hidden ones) that are not finished or cannot be
    read, and runs a sweep's summary lists whose folder is gone."""
    path = Path(path)
    folders = sorted({p.parent for name in (SCENARIO_FILE, ERROR_FILE) for p in path.rglob(name)
                      if not any(part.startswith(".") for part in p.relative_to(path).parts)})  # not a hidden scratch folder
    skipped = [SkippedRun(f.parent.name, f.name, reason) for f in folders if (reason := _run_state(f)) is not None]
    for table in sorted(path.rglob(SUMMARY_FILE)):
        folder = table.parent
        if (folder / SCENARIO_FILE).is_file():
            continue
        for run_id in _sweep_order(folder):
            if not (folder / run_id).is_dir():
                skipped.append(SkippedRun(folder.name, run_id, "folder missing; its sweep's summary lists it"))
    return skipped


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(_flatten(value, f"{name}."))
        elif isinstance(value, (list, tuple, dict)):
            flat[name] = yaml.safe_dump(value, default_flow_style=True, sort_keys=False).strip()
        else:
            flat[name] = value
    return flat


def _scenario_columns(folder: Path) -> tuple[dict[str, Any], list[str]]:
    """The run's scenario values by dotted key plus its record, and its sweep keys."""
    resolved = yaml.safe_load((folder / SCENARIO_FILE).read_text())
    record = resolved.pop("run", {}) or {}
    for key in SAME_AS_SUMMARY:
        resolved.pop(key, None)
    columns = _flatten(resolved)
    columns.update({key: record.get(key) for key in RUN_RECORD_KEYS})
    return columns, list(record.get("sweep_values") or {})


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    """Text columns as categoricals ordered by first appearance, columns without any value as
    float NaN, booleans as bool, numbers with gaps as float; numbers as they are."""
    for column in frame.columns:
        values = frame[column]
        if isinstance(values.dtype, pd.CategoricalDtype) or pd.api.types.is_numeric_dtype(values.dtype):
            continue
        present = values.dropna()
        if present.empty:
            frame[column] = values.astype(float)
        elif present.map(lambda v: isinstance(v, bool)).all() and len(present) == len(values):
            frame[column] = values.astype(bool)
        elif present.map(lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)).all():
            frame[column] = pd.to_numeric(values)  # numbers where some runs have none (NaN)
        elif present.map(lambda v: isinstance(v, str)).all():
            frame[column] = pd.Categorical(values, categories=list(dict.fromkeys(present)))
    return frame


def load_results(path: str | Path, allow_incomplete: bool = False) -> pd.DataFrame:
    """One row per ego and run of every finished run below ``path``.

    Columns: the summary's (``SUMMARY_COLUMNS`` and the sweep keys), every resolved scenario
    value by its dotted key where the summary has no column of that name (the summary's
    ``vehicle`` and ``slope`` are names; the scenario's, e.g. a file path, are under
    ``scenario.vehicle`` and ``scenario.slope``), the run record and ``run_dir``.

    When runs below ``path`` are missing or failed (:func:`skipped_runs`) it raises an
    :class:`~emato_sumo.errors.InputError` that lists them; with ``allow_incomplete=True`` it
    loads the others, warns (:class:`IncompleteResultsWarning`) and lists them in
    ``attrs["skipped_runs"]`` (:class:`SkippedRun` s; empty when nothing was left out).
    """
    folders = run_folders(path)
    skipped = skipped_runs(path)
    if skipped:
        listed = "; ".join(map(str, skipped))
        if not allow_incomplete:
            raise InputError(f"{len(skipped)} run(s) missing or failed: {listed}. Rerun them (the sweep resumes), or pass "
                             "allow_incomplete=True to load the others", source=path)
        warnings.warn(f"{path}: left out {len(skipped)} run(s) missing or failed: {listed}", IncompleteResultsWarning, stacklevel=2)
    frames, sweep_keys = [], {}
    for folder in folders:
        summary = _read_summary(folder)
        values, keys = _scenario_columns(folder)
        sweep_keys.update(dict.fromkeys(keys))
        added = {}
        for key, value in values.items():
            column = key if key not in summary.columns else f"scenario.{key}"
            if column not in summary.columns:
                added[column] = [value] * len(summary)
        added[RUN_DIR_COLUMN] = [str(folder)] * len(summary)
        frames.append(pd.concat([summary, pd.DataFrame(added, index=summary.index)], axis=1))  # at once: a frame of one block
    if not frames:
        raise InputError(f"holds no finished run (a folder with {SCENARIO_FILE} and {SUMMARY_FILE})", source=path)
    results = _typed(pd.concat(frames, ignore_index=True))
    results.attrs[SWEEP_KEYS_ATTR] = list(sweep_keys)
    results.attrs[SKIPPED_ATTR] = skipped
    return results


def _matches(column: pd.Series, wanted: Any) -> pd.Series:
    values = wanted if isinstance(wanted, (list, tuple, set)) else [wanted]
    return column.isin(values)


def select(frame: pd.DataFrame, **filters: Any) -> pd.DataFrame:
    """The rows whose columns equal the filters' values (a value, or a list of allowed values)."""
    unknown = sorted(set(filters) - set(frame.columns))
    if unknown:
        raise InputError(f"no such column {unknown[0]!r}; columns: {', '.join(map(str, frame.columns))}", source="filter", key=unknown[0])
    keep = pd.Series(True, index=frame.index)
    for key, wanted in filters.items():
        keep &= _matches(frame[key], wanted)
    return frame[keep]


def load_timeseries(path: str | Path | pd.DataFrame, columns: Iterable[str] | None = None, allow_incomplete: bool = False,
                    **filters: Any) -> pd.DataFrame:
    """The per-step rows of the runs below ``path`` (or of the rows of a :func:`load_results`
    frame) that match ``filters``.

    A filter on a results column (``algorithm="EMATO-R"``, ``slope=["flat", "steep"]``,
    ``weights="holistic"``) selects runs; one on a timeseries-only column (``role="ego"``,
    ``cycle="HWFET"``, ``vehicle_id="ego"``) selects rows. ``columns`` limits the
    timeseries columns read. Each row also carries ``scenario, kind, vehicle, slope`` and
    the run's sweep keys. ``allow_incomplete`` as in :func:`load_results`.
    """
    results = path if isinstance(path, pd.DataFrame) else load_results(path, allow_incomplete)
    run_filters = {k: v for k, v in filters.items() if k in results.columns and k not in ("vehicle_id", "cycle")}
    row_filters = {k: v for k, v in filters.items() if k not in run_filters}
    runs = select(results, **run_filters).drop_duplicates(RUN_DIR_COLUMN)
    labels = list(dict.fromkeys([*RUN_LABELS, *results.attrs.get(SWEEP_KEYS_ATTR, [])]))
    wanted = None if columns is None else set(columns) | set(row_filters) | {"run_id"}
    frames = []
    for _, run in runs.iterrows():
        file = Path(run[RUN_DIR_COLUMN]) / TIMESERIES_FILE
        if not file.is_file():
            continue
        rows = pd.read_csv(file, usecols=None if wanted is None else wanted.__contains__)
        rows = select(rows, **row_filters) if row_filters else rows
        for label in labels:
            if label not in rows.columns:
                rows[label] = run[label]
        frames.append(rows)
    if not frames:
        raise InputError(f"no timeseries of runs matching {filters}", source="results" if isinstance(path, pd.DataFrame) else path)
    return _typed(pd.concat(frames, ignore_index=True))
