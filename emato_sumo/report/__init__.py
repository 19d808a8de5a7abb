"""``python -m emato_sumo report RESULTS_DIR``: the paper's tables and figures of a results folder.
Imports analysis, study's output names, kinds, metrics and world.

:func:`write_report` loads every finished run below the folder, writes each table the runs
allow as ``<name>.csv`` and ``<name>.md`` (see :mod:`emato_sumo.report.tables`), the figures
as PNG (:mod:`emato_sumo.report.figures`) and ``report.md``, which shows them all, lists
under each table the rows it lacks runs for and, in its notes, the tables and figures it
could not make.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from emato_sumo.analysis import load_results
from emato_sumo.core.io import write_csv_atomic, write_text_atomic
from emato_sumo.errors import InputError
from emato_sumo.report import figures
from emato_sumo.report.tables import (ACC_BASELINE, ACC_EMATO, FRENET_PAIRS, PNG_ALGORITHMS, SIGN_CONVENTION, Table, all_tables,
                                     column_format, has_savings)

REPORT_FOLDER = "report"
_ACC_RUNS = f"kind-acc runs of {ACC_BASELINE} and {', '.join(ACC_EMATO)} in one scenario"
_FRENET_RUNS = f"kind-frenet runs of {', '.join(FRENET_PAIRS.values())} and {', '.join(FRENET_PAIRS)} in one scenario"
EXPECTED_TABLES = {
    "acc_improvement": _ACC_RUNS,
    "acc_metrics": _ACC_RUNS,
    "frenet_improvement": _FRENET_RUNS,
    "frenet_metrics": _FRENET_RUNS,
    "ablation": "kind-acc runs that sweep the weights",
    "png": f"kind-png runs of {', '.join(PNG_ALGORITHMS)} in one scenario",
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
    notes: list[str] = field(default_factory=list)

    def text(self) -> str:
        """A short account for the terminal."""
        lines = [f"report: {self.out}/report.md"]
        lines += [f"  table {t.name}: {len(t.frame)} rows ({t.name}.csv, {t.name}.md)" for t in self.tables]
        lines += [f"  figure {p.name}" for p in self.figures]
        lines += [f"  note: {n}" for n in self.notes]
        lines += [f"  note: {t.name}: {line}" for t in self.tables for line in t.lacking]
        return "\n".join(lines)


def _parse_selection(select: Sequence[str]) -> dict[str, str]:
    selection = {}
    for text in select:
        key, sep, value = text.partition("=")
        if not sep or not key.strip():
            raise InputError(f"expected COLUMN=VALUE, got {text!r}", source="--select")
        selection[key.strip()] = value.strip()
    return selection


def write_report(results_dir: str | Path, out: str | Path | None = None, select: Sequence[str] = ()) -> Report:
    """Write the tables and figures of the runs below ``results_dir`` into ``out``
    (default ``results_dir/report``); ``select`` (``COLUMN=VALUE``) chooses the runs of the
    time-series figures."""
    results_dir = Path(results_dir)
    out = Path(out) if out is not None else results_dir / REPORT_FOLDER
    selection = _parse_selection(select)
    results = load_results(results_dir)
    report = Report(out)
    report.tables = all_tables(results)
    out.mkdir(parents=True, exist_ok=True)
    made = {t.name for t in report.tables}
    kinds = set(results["kind"])
    report.notes += [f"no table {name}: needs {needs}" for name, needs in EXPECTED_TABLES.items()
                     if name not in made and (name not in TABLE_KINDS or TABLE_KINDS[name] in kinds)]
    for table in report.tables:
        write_csv_atomic(table.frame, out / f"{table.name}.csv")
        write_text_atomic(f"# {table.title}\n\n" + markdown(table.frame), out / f"{table.name}.md")
    paths, notes = figures.write_figures(results, report.tables, selection, out)
    report.figures += paths
    report.notes += notes
    write_text_atomic(_index(report, results), out / "report.md")
    return report


def _index(report: Report, results: pd.DataFrame) -> str:
    parts = [f"# Report of {len(results['run_dir'].unique())} runs ({len(results)} egos)\n"]
    if report.notes:
        parts.append("## Notes\n\n" + "".join(f"- {n}\n" for n in report.notes))
    for table in report.tables:
        lacking = "".join(f"- {line}\n" for line in table.lacking)
        parts.append(f"## {table.title}\n\n`{table.name}.csv`\n\n" + markdown(table.frame) + (f"\nRows that lack runs:\n\n{lacking}" if lacking else ""))
    parts.append("## Figures\n\n" + "".join(f"![{p.stem}]({p.name})\n\n" for p in report.figures))
    return "\n".join(parts)
