"""``python -m emato_sumo report RESULTS_DIR``: the paper's tables and figures of a results folder.
Imports analysis, study's output names, kinds, metrics and world.

:func:`write_report` loads every finished run below the folder, writes each table the runs
allow as ``<name>.csv`` and ``<name>.md`` (see :mod:`emato_sumo.report.tables`), the figures
as PNG (:mod:`emato_sumo.report.figures`), the reproduction table (every number of the paper
beside ours, :mod:`emato_sumo.report.reproduction`) and ``report.md``, which shows them all, lists
under each table the rows it lacks runs for, and says which tables could not be made. Over
incomplete results (runs missing or failed, :func:`~emato_sumo.analysis.skipped_runs`) it says so at the top of
``report.md`` and beside every table of their scenarios, and the tables pool each compared
value over the same cycles and egos (:func:`~emato_sumo.report.tables.common_units`).
A ``--select`` that names no column of the results, or no value any run has, is an
:class:`~emato_sumo.errors.InputError` that lists what exists; nothing is written then.
"""

from __future__ import annotations

import difflib
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from emato_sumo import analysis
from emato_sumo.analysis import (
    RUN_LABELS,
    SKIPPED_ATTR,
    SWEEP_KEYS_ATTR,
    IncompleteResultsWarning,
    SkippedRun,
    load_results,
)
from emato_sumo.core.io import write_csv_atomic, write_text_atomic
from emato_sumo.errors import InputError
from emato_sumo.report import figures, reproduction
from emato_sumo.report.against_share import string_stability_table, throughput_table
from emato_sumo.report.followers import followers_table
from emato_sumo.report.penetration import penetration_table
from emato_sumo.report.tables import (
    COMPARISONS,
    SIGN_CONVENTION,
    Table,
    all_tables,
    column_format,
    has_savings,
    requirement,
)

REPORT_FOLDER = "report"
SELECT_SOURCE = "--select"
EXPECTED_TABLES = {
    "acc_improvement": requirement("acc", COMPARISONS["acc"]),
    "acc_metrics": requirement("acc", COMPARISONS["acc"]),
    "frenet_improvement": requirement("frenet", COMPARISONS["frenet"]),
    "frenet_metrics": requirement("frenet", COMPARISONS["frenet"]),
    "ablation": "kind-acc runs that sweep the weights",
    "png": requirement("png", COMPARISONS["png"]),
    "cross_model": "runs for any of the tables above",
}
TABLE_KINDS = {"acc_improvement": "acc", "acc_metrics": "acc", "frenet_improvement": "frenet", "frenet_metrics": "frenet",
               "ablation": "acc", "png": "png"}  # a table left out is noted where the runs hold its kind (cross_model: any)


def _cell(value: object, decimals: int | None) -> str:
    if isinstance(value, (float, np.floating)):
        if pd.isna(value):
            return ""
        return f"{value:.{decimals}f}" if decimals is not None else f"{value:g}"
    return str(value)


def markdown(frame: pd.DataFrame) -> str:
    """A GitHub Markdown table of ``frame``: headers with units in words, numbers to a fixed
    number of decimals per column (:func:`~emato_sumo.report.tables.column_format`), numeric
    columns aligned right; under it the sign convention where the table holds savings."""
    formats = [column_format(str(c)) for c in frame.columns]
    numeric = [pd.api.types.is_numeric_dtype(frame[c]) for c in frame.columns]
    lines = ["| " + " | ".join(f.header for f in formats) + " |", "|" + "".join("---:|" if n else "---|" for n in numeric)]
    lines += ["| " + " | ".join(_cell(v, f.decimals) for v, f in zip(row, formats, strict=True)) + " |" for row in frame.itertuples(index=False)]
    note = f"\n{SIGN_CONVENTION}\n" if has_savings(frame) else ""
    return "\n".join(lines) + "\n" + note


@dataclass
class Report:
    """What :func:`write_report` wrote: the tables, the figures, and the notes on the tables
    and figures it left out (each table lists the rows it lacks runs for)."""

    out: Path
    tables: list[Table] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # about the report as a whole
    table_notes: dict[str, list[str]] = field(default_factory=dict)  # table name -> its notes
    skipped: list[SkippedRun] = field(default_factory=list)  # runs missing or failed, left out
    reproduction: list[str] = field(default_factory=list)  # reproduction.md's summary: per paper table, numbers run and within tolerance

    def incomplete(self) -> str | None:
        """The statement that the results are incomplete, ``None`` when they are not."""
        if not self.skipped:
            return None
        return (f"Incomplete results: {len(self.skipped)} run(s) missing or failed are left out: "
                + "; ".join(map(str, self.skipped)))

    def text(self) -> str:
        """A short account for the terminal."""
        lines = [f"report: {self.out}/report.md"] + ([f"  {self.incomplete()}"] if self.skipped else [])
        lines += [f"  table {t.name}: {len(t.frame)} rows ({t.name}.csv, {t.name}.md)" for t in self.tables]
        lines += [f"  figure {p.name}" for p in self.figures]
        lines += [f"  {line}" for line in self.reproduction]
        lines += [f"  note: {n}" for n in self.notes]
        lines += [f"  note: {name}: {n}" for name, notes in self.table_notes.items() for n in notes]
        return "\n".join(lines)


def _is_value(value: Any, text: str) -> bool:
    """Whether ``text`` (from the command line) names ``value`` (a results cell): as written, or
    read as YAML (``30`` names 30.0, ``true`` names True)."""
    if str(value) == text:
        return True
    try:
        return not isinstance(value, str) and yaml.safe_load(text) == value
    except yaml.YAMLError:
        return False


def _selection(select: Sequence[str], results: pd.DataFrame) -> dict[str, Any]:
    """``COLUMN=VALUE`` texts as column -> the value of ``results`` they name;
    :class:`InputError` naming the columns or values that exist when one names none, or when
    no run has them all."""
    selection: dict[str, Any] = {}
    for text in select:
        key, sep, value = (part.strip() for part in text.partition("="))
        if not sep or not key:
            raise InputError(f"expected COLUMN=VALUE, got {text!r}", source=SELECT_SOURCE)
        if key not in results.columns:
            labels = [c for c in dict.fromkeys([*RUN_LABELS, "algorithm", "cycle", *results.attrs.get(SWEEP_KEYS_ATTR, [])]) if c in results]
            close = difflib.get_close_matches(key, [str(c) for c in results.columns], n=3)
            raise InputError(f"no column {key!r} in the results; the runs' labels are {', '.join(labels)} (and every column of "
                             "load_results, e.g. acc.d_min_m)" + (f"; did you mean {', '.join(close)}?" if close else ""),
                             source=SELECT_SOURCE, key=key)
        values = list(dict.fromkeys(results[key].dropna()))
        named = [v for v in values if _is_value(v, value)]
        if not named:
            raise InputError(f"no run has {key}={value}; the runs have {', '.join(map(str, values)) or 'no value'}",
                             source=SELECT_SOURCE, key=key)
        selection[key] = named[0]
    if select and analysis.select(results, **selection).empty:
        raise InputError(f"no run has {' and '.join(f'{k}={v}' for k, v in selection.items())} at once", source=SELECT_SOURCE)
    return selection


def _table_notes(table: Table, skipped: Sequence[SkippedRun]) -> list[str]:
    """The notes beside ``table``: the runs of its scenarios that are missing or failed, and what its rows lack."""
    scenarios = set(table.frame["scenario"].astype(str)) if "scenario" in table.frame else set()
    own = [run for run in skipped if run.scenario in scenarios]
    incomplete = [f"incomplete: {len(own)} run(s) of its scenarios missing or failed, left out: {'; '.join(map(str, own))}"]
    return (incomplete if own else []) + list(table.lacking)


def section_tables(results: pd.DataFrame) -> list[Table]:
    """The penetration section's tables (none without mixed-traffic runs; each one its rule
    leaves out carries why): fleet fuel, the followers' fuel by place, string stability, throughput."""
    return [*penetration_table(results), *followers_table(results), *string_stability_table(results), *throughput_table(results)]


def write_report(results_dir: str | Path, out: str | Path | None = None, select: Sequence[str] = ()) -> Report:
    """Write the tables and figures of the runs below ``results_dir`` into ``out``
    (default ``results_dir/report``); ``select`` (``COLUMN=VALUE``) chooses the runs of the
    time-series figures. Runs missing or failed are left out and named (:class:`Report`)."""
    results_dir = Path(results_dir)
    out = Path(out) if out is not None else results_dir / REPORT_FOLDER
    with warnings.catch_warnings():  # the report states them itself
        warnings.simplefilter("ignore", IncompleteResultsWarning)
        results = load_results(results_dir, allow_incomplete=True)
    selection = _selection(select, results)
    report = Report(out, skipped=results.attrs[SKIPPED_ATTR])
    tables = [*all_tables(results), *section_tables(results)]
    report.tables = [t for t in tables if not t.frame.empty]
    out.mkdir(parents=True, exist_ok=True)
    made = {t.name for t in report.tables}
    kinds = set(results["kind"])
    why = {t.name: "; ".join(t.lacking) for t in tables if t.frame.empty}
    report.notes += [f"no table {name}: {why.get(name) or f'needs {needs}'}" for name, needs in EXPECTED_TABLES.items()
                     if name not in made and (name not in TABLE_KINDS or TABLE_KINDS[name] in kinds)]
    report.notes += [f"no table {t.name}: {why[t.name]}" for t in tables if t.frame.empty and t.name not in EXPECTED_TABLES]
    for table in report.tables:
        report.table_notes[table.name] = _table_notes(table, report.skipped)
        write_csv_atomic(table.frame, out / f"{table.name}.csv")
        write_text_atomic(f"# {table.title}\n\n" + _notes(report.table_notes[table.name]) + markdown(table.frame), out / f"{table.name}.md")
    paths, notes = figures.write_figures(results, report.tables, selection, out)
    report.figures += paths
    report.notes += notes
    report.reproduction = reproduction.write(results, out)
    write_text_atomic(_index(report, results), out / "report.md")
    return report


def _notes(notes: Sequence[str]) -> str:
    """``notes`` as a Markdown list followed by a blank line (nothing without notes)."""
    return "".join(f"- {n}\n" for n in notes) + "\n" if notes else ""


def _index(report: Report, results: pd.DataFrame) -> str:
    parts = [f"# Report of {len(results['run_dir'].unique())} runs ({len(results)} egos)\n"]
    if report.skipped:
        parts.append(f"**{report.incomplete()}.** Every table pools its compared values over "
                     "the same cycles and egos; each table names what it lacks.\n")
    if report.notes:
        parts.append("## Notes\n\n" + _notes(report.notes))
    for table in report.tables:
        parts.append(f"## {table.title}\n\n`{table.name}.csv`\n\n" + _notes(report.table_notes[table.name]) + markdown(table.frame))
    parts.append("## Reproduction\n\n[`reproduction.md`](reproduction.md): every number of the paper beside ours.\n\n" + _notes(report.reproduction))
    parts.append("## Figures\n\n" + "".join(f"![{p.stem}]({p.name})\n\n" for p in report.figures))
    return "\n".join(parts)
