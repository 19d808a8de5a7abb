"""``python -m emato_sumo report RESULTS_DIR``: the paper's tables and figures of a results folder.
Imports analysis, study's output names, kinds, metrics and world.

:func:`write_report` loads every finished run below the folder, writes each table the runs
allow as ``<name>.csv`` and ``<name>.md`` (see :mod:`emato_sumo.report.tables`), the figures
as PNG (:mod:`emato_sumo.report.figures`), the reproduction table (every number of the paper
beside ours, :mod:`emato_sumo.report.reproduction`) and ``report.md``, which shows them all and
says which runs each table lacks and which tables could not be made.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from emato_sumo.analysis import load_results
from emato_sumo.core.io import write_csv_atomic, write_text_atomic
from emato_sumo.errors import InputError
from emato_sumo.report import figures, reproduction
from emato_sumo.report.tables import ACC_BASELINE, ACC_EMATO, FRENET_PAIRS, PNG_ALGORITHMS, Table, all_tables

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


def _cell(value: object) -> str:
    if isinstance(value, float):
        return "" if pd.isna(value) else f"{value:.4g}"
    return str(value)


def markdown(frame: pd.DataFrame) -> str:
    """A GitHub Markdown table of ``frame`` (numbers to four significant digits)."""
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines) + "\n"


@dataclass
class Report:
    """What :func:`write_report` wrote: the tables, the figures, and the notes."""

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
    report.notes += [f"no table {name}: needs {needs}" for name, needs in EXPECTED_TABLES.items() if name not in made]
    for table in report.tables:
        write_csv_atomic(table.frame, out / f"{table.name}.csv")
        write_text_atomic(f"# {table.title}\n\n" + markdown(table.frame), out / f"{table.name}.md")
        report.notes += [f"{table.name}: {line}" for line in table.lacking]
    by_name = {t.name: t for t in report.tables}
    for kind in ("png", "acc", "frenet"):
        path = figures.timeseries_figure(results, kind, selection, out)
        if path is not None:
            report.figures.append(path)
    for kind in ("acc", "frenet"):
        if f"{kind}_metrics" in by_name:
            report.figures.append(figures.bars_figure(by_name[f"{kind}_metrics"], kind, out))
    report.figures.append(figures.elevation_figure(results, out))
    highway = figures.highway_figure(results, out)
    if highway is not None:
        report.figures.append(highway)
    elif (results["kind"] == "frenet").any():
        report.notes.append("no figure highway_xy.png: no highway run recorded its traffic (set output.traffic: true)")
    report.notes += reproduction.write(results, out)
    write_text_atomic(_index(report, results), out / "report.md")
    return report


def _index(report: Report, results: pd.DataFrame) -> str:
    parts = [f"# Report of {len(results['run_dir'].unique())} runs ({len(results)} egos)\n"]
    if report.notes:
        parts.append("## Notes\n\n" + "".join(f"- {n}\n" for n in report.notes))
    for table in report.tables:
        parts.append(f"## {table.title}\n\n`{table.name}.csv`\n\n" + markdown(table.frame))
    parts.append("## Figures\n\n" + "".join(f"![{p.stem}]({p.name})\n\n" for p in report.figures))
    return "\n".join(parts)
