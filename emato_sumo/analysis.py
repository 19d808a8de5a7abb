"""Results as pandas tables: one row per ego run, and the per-step rows of selected runs.

:func:`load_results` reads every finished run folder below a path (a folder holding
``scenario.yaml`` and ``summary.csv``): the summary's columns, then every value of the run's
resolved scenario as a column named by its dotted key (``acc.d_min_m``, ``weights.w_f``,
``traffic.seed``; lists as YAML text), then the run's record (``sumo_version``,
``emission_class``, ``network``, ``seed``, ``scenario_hash``). The summary already holds one
column per sweep key. Text columns are categoricals whose categories keep the order in which
the runs list them (sweep order), so tables and figures follow the study's order.

:func:`load_timeseries` returns the ``timeseries.csv`` rows of the runs that match filters
on those columns (and on the timeseries' own columns), with the run-level labels attached.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from emato_sumo.errors import InputError
from emato_sumo.study.outputs import SCENARIO_FILE, SUMMARY_FILE, TIMESERIES_FILE

RUN_RECORD_KEYS = ("sumo_version", "emission_class", "network", "seed", "scenario_hash")
RUN_DIR_COLUMN = "run_dir"
RUN_LABELS = ("scenario", "kind", "vehicle", "slope")  # attached to timeseries rows, with the sweep keys
SWEEP_KEYS_ATTR = "sweep_keys"
SAME_AS_SUMMARY = ("name", "kind", "algorithm", "sweep")  # the summary's scenario, kind, algorithm; the run's own sweep is empty


def _sweep_order(folder: Path) -> dict[str, int]:
    """Run id -> position in the sweep summary of the scenario folder ``folder`` (if it has one)."""
    summary = folder / SUMMARY_FILE
    if (folder / SCENARIO_FILE).is_file() or not summary.is_file():
        return {}
    ids = pd.read_csv(summary, usecols=["run_id"])["run_id"]
    return {run_id: i for i, run_id in enumerate(dict.fromkeys(ids))}


def run_folders(path: str | Path) -> list[Path]:
    """The finished run folders at or below ``path``: by scenario folder, and within one in
    the order of its sweep summary (the sweep's order; runs it does not list after, by name)."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such results folder", source=path)
    found = sorted(p.parent for p in path.rglob(SUMMARY_FILE) if (p.parent / SCENARIO_FILE).is_file())
    orders = {parent: _sweep_order(parent) for parent in {f.parent for f in found}}
    return sorted(found, key=lambda f: (str(f.parent), orders[f.parent].get(f.name, len(orders[f.parent])), f.name))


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


def load_results(path: str | Path) -> pd.DataFrame:
    """One row per ego and run of every finished run below ``path``.

    Columns: the summary's (``SUMMARY_COLUMNS`` and the sweep keys), every resolved scenario
    value by its dotted key where the summary has no column of that name (the summary's
    ``vehicle`` and ``slope`` are names; the scenario's, e.g. a file path, are under
    ``scenario.vehicle`` and ``scenario.slope``), the run record and ``run_dir``.
    """
    frames, sweep_keys = [], {}
    for folder in run_folders(path):
        summary = pd.read_csv(folder / SUMMARY_FILE)
        values, keys = _scenario_columns(folder)
        sweep_keys.update(dict.fromkeys(keys))
        for key, value in values.items():
            column = key if key not in summary.columns else f"scenario.{key}"
            if column not in summary.columns:
                summary[column] = [value] * len(summary)
        summary[RUN_DIR_COLUMN] = str(folder)
        frames.append(summary)
    if not frames:
        raise InputError(f"holds no finished run (a folder with {SCENARIO_FILE} and {SUMMARY_FILE})", source=path)
    results = _typed(pd.concat(frames, ignore_index=True))
    results.attrs[SWEEP_KEYS_ATTR] = list(sweep_keys)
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


def load_timeseries(path: str | Path | pd.DataFrame, columns: Iterable[str] | None = None, **filters: Any) -> pd.DataFrame:
    """The per-step rows of the runs below ``path`` (or of the rows of a :func:`load_results`
    frame) that match ``filters``.

    A filter on a results column (``algorithm="EMATO-R"``, ``slope=["flat", "steep"]``,
    ``weights="holistic"``) selects runs; one on a timeseries-only column (``role="ego"``,
    ``cycle="HWFET"``, ``vehicle_id="ego"``) selects rows. ``columns`` limits the
    timeseries columns read. Each row also carries ``scenario, kind, vehicle, slope`` and
    the run's sweep keys.
    """
    results = path if isinstance(path, pd.DataFrame) else load_results(path)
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
