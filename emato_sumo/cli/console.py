"""The result table the command line prints after a run, and the notes under it.

The default table fits :data:`TABLE_WIDTH` columns: the labels of each row (the sweep's keys,
the algorithm, and the ego when a run has several) and the essential metrics of
:data:`ESSENTIAL` (each with one fixed number format, a header word and a unit line; the
guide docs/usage.md, "Console output", defines each). Metrics that do not apply to any row
(all missing, e.g. ``min_gap_m`` without a leader) are left out, ``mpg`` is left blank for a
run that drove no distance and the fallbacks for an ego SUMO drives (algorithm ``SUMO``, ``SUMO-IDM``...).
When the labels make the table too wide, the leading ones become group headings above the
rows they hold. ``wide=True`` prints every summary column under its CSV name instead.

Under the table a note explains collisions and frequent fallbacks where a run reports them,
names the runs that were truncated (ended by ``stop.time_s`` before their own end, the
summary's ``truncated``), and says when runs the table compares (the same labels but the
algorithm) end more than :data:`UNEQUAL` apart in distance or end speed: then their ``mpg``
compares different trips, and the table shows ``mpg_ke`` (the mpg at equal start and end
speed, header ``mpg``/``ke``) in its place.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from emato_sumo.kinds import KINDS

if TYPE_CHECKING:
    from emato_sumo.study.scenario import ScenarioFile

TABLE_WIDTH = 100
SEPARATOR = "  "
MISSING = "-"
MIN_MPG_DISTANCE_M = 1.0  # below this distance a run shows no mpg
MANY_FALLBACKS = 0.01  # share of a run's steps above which the fallbacks are explained
MAX_LISTED = 3  # runs a note names one by one; more are summed up per algorithm
UNEQUAL = 0.01  # relative spread of the distances or end speeds of compared runs above which the note and mpg_ke appear


@dataclass(frozen=True)
class Column:
    """A metric column: the summary column ``key``, its two header lines, its number format
    (a format spec such as ``.1f``) and the width reserved for its values."""

    key: str
    header: str
    unit: str
    number_format: str
    width: int

    def cell(self, row: Mapping[str, object]) -> str:
        """The formatted value of ``row`` (:data:`MISSING` when absent or NaN)."""
        value = row.get(self.key)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return MISSING
        if self.key in ("mpg", "mpg_ke", "sumo_mpg") and not float(row.get("distance_m", 0.0)) >= MIN_MPG_DISTANCE_M:
            return MISSING
        if self.key == "n_fallbacks" and not plans(row):
            return MISSING
        return format(int(value), "d") if self.number_format == "d" else format(float(value), self.number_format)


ESSENTIAL = (
    Column("distance_m", "distance", "m", ".1f", 7),
    Column("duration_s", "time", "s", ".1f", 6),
    Column("fuel_ml", "fuel", "mL", ".1f", 7),
    Column("sumo_fuel_ml", "fuel", "SUMO mL", ".1f", 7),
    Column("mpg", "mpg", "", ".2f", 6),
    Column("avg_speed_mps", "speed", "m/s", ".2f", 5),
    Column("rms_jerk", "RMS jerk", "m/s^3", ".3f", 6),
    Column("min_gap_m", "gap", "min m", ".1f", 5),
    Column("collisions", "collisions", "", "d", 4),
    Column("n_fallbacks", "fallbacks", "", "d", 5),
)
"""The default table's metrics, in order (docs/usage.md, "Console output", defines each)."""
EQUAL_END_STATE = Column("mpg_ke", "mpg", "ke", ".2f", 6)  # in place of mpg when compared runs end unequally

_WIDE_FORMATS = {
    "duration_s": ".1f", "distance_m": ".1f", "fuel_ml": ".2f", "mpg": ".2f", "l_per_100km": ".2f", "avg_speed_mps": ".3f",
    "mean_sq_jerk": ".4f", "rms_jerk": ".4f", "mean_abs_jerk": ".4f", "min_gap_m": ".2f", "closest_approach_m": ".2f",
    "lane_changes": "d", "overlap_steps": "d", "collisions": "d", "n_solves": "d", "n_fallbacks": "d", "solve_ms_median": ".3f",
    "solve_ms_p95": ".3f", "plan_ms_median": ".3f", "sumo_fuel_g": ".2f", "sumo_fuel_ml": ".2f", "sumo_mpg": ".2f",
    "fuel_density_gpl": ".1f", "wall_s": ".2f",
}


def plans(row: Mapping[str, object]) -> bool:
    """Whether the ego of ``row`` is driven by a planner (not by SUMO's own driver, which has no fallbacks)."""
    algorithms = KINDS[str(row["kind"])].algorithms if row.get("kind") in KINDS else {}
    algorithm = algorithms.get(str(row.get("algorithm")))
    return algorithm is None or algorithm.planner is not None


def _label(value: object) -> str:
    return MISSING if value is None or (isinstance(value, float) and math.isnan(value)) else str(value)


def _line(cells: Sequence[str], widths: Sequence[int], left: int) -> str:
    """``cells`` joined by :data:`SEPARATOR`: the first ``left`` left-aligned, the rest right-aligned."""
    parts = [c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))]
    return SEPARATOR.join(parts).rstrip()


def _assignments(row: Mapping[str, object], keys: Sequence[str]) -> str:
    return SEPARATOR.join(f"{key}={_label(row[key])}" for key in keys)


def _render(rows: list[dict], labels: list[str], shared: list[str], grouped: list[str], columns: Sequence[Column]) -> list[str]:
    """The table's lines: the ``shared`` labels (the same in every row) on a line of their own,
    two header lines, then the rows, each group of equal ``grouped`` labels under its heading."""
    label_cells = [[_label(row[key]) for key in labels] for row in rows]
    metric_cells = [[column.cell(row) for column in columns] for row in rows]
    headers = ["ego" if key == "vehicle_id" else key for key in labels]
    widths = [max([len(h)] + [len(cells[i]) for cells in label_cells]) for i, h in enumerate(headers)]
    widths += [max([len(c.header), len(c.unit), c.width] + [len(cells[i]) for cells in metric_cells]) for i, c in enumerate(columns)]
    lines = [_assignments(rows[0], shared)] if shared else []
    lines += [_line(headers + [c.header for c in columns], widths, len(labels)),
              _line([""] * len(labels) + [c.unit for c in columns], widths, len(labels))]
    heading = None
    for row, labels_of_row, metrics in zip(rows, label_cells, metric_cells):
        if grouped and _assignments(row, grouped) != heading:
            heading = _assignments(row, grouped)
            lines.append(heading)
        lines.append(_line(labels_of_row + metrics, widths, len(labels)))
    return lines


def label_keys(summary: pd.DataFrame, sweep_keys: Sequence[str]) -> list[str]:
    """The columns that name a row: the sweep's keys (as the summary holds them), the algorithm,
    and the ego when some run has more than one."""
    keys = [k for k in sweep_keys if k in summary.columns and k != "algorithm"] + ["algorithm"]
    if summary.groupby("run_id")["vehicle_id"].nunique().max() > 1:
        keys.append("vehicle_id")
    return keys


def applicable(summary: pd.DataFrame, columns: Sequence[Column]) -> list[Column]:
    """The columns with at least one value (no column of only missing values)."""
    rows = summary.to_dict("records")
    return [c for c in columns if c.key in summary.columns and any(c.cell(row) != MISSING for row in rows)]


def unequal_groups(summary: pd.DataFrame, sweep_keys: Sequence[str]) -> list[tuple[str, pd.DataFrame]]:
    """The groups of rows the table compares (equal labels but the algorithm) whose distances,
    or end speeds, spread by more than :data:`UNEQUAL` of the largest distance (of the larger
    of the largest end and average speed): ``(labels, rows)`` each."""
    keys = [key for key in label_keys(summary, sweep_keys) if key != "algorithm"]
    groups = summary.groupby(keys, sort=False, dropna=False) if keys else [((), summary)]
    found = []
    for values, rows in groups:
        if len(rows) < 2:
            continue
        distance, end_speed = rows["distance_m"], rows["end_speed_mps"]
        speed_scale = max(end_speed.abs().max(), rows["avg_speed_mps"].max())
        if distance.max() - distance.min() > UNEQUAL * distance.abs().max() or end_speed.max() - end_speed.min() > UNEQUAL * speed_scale:
            values = values if isinstance(values, tuple) else (values,)
            found.append((SEPARATOR.join(f"{k}={_label(v)}" for k, v in zip(keys, values)), rows))
    return found


def table(summary: pd.DataFrame, sweep_keys: Sequence[str] = (), width: int = TABLE_WIDTH) -> str:
    """The default table of ``summary`` (one row per ego) within ``width`` characters where
    possible: while it is wider, a label column leaves the rows, first those with the same
    value in every row (they go on one line above the table), then the leading ones (they
    become group headings). ``mpg_ke`` takes the place of ``mpg`` when compared runs end
    unequally (:func:`unequal_groups`; the note under the table says so)."""
    labels = label_keys(summary, sweep_keys)
    unequal = "end_speed_mps" in summary.columns and unequal_groups(summary, sweep_keys)
    columns = applicable(summary, [EQUAL_END_STATE if unequal and c.key == "mpg" else c for c in ESSENTIAL])
    rows = summary.to_dict("records")
    constant = [key for key in labels if len({_label(row[key]) for row in rows}) == 1]
    candidates = constant + [key for key in labels if key not in constant]
    shared: list[str] = []
    grouped: list[str] = []
    lines = _render(rows, labels, shared, grouped, columns)
    while len(labels) > 1 and max(map(len, lines)) > width:
        key = candidates.pop(0)
        labels.remove(key)
        (shared if key in constant else grouped).append(key)
        lines = _render(rows, labels, shared, grouped, columns)
    return "\n".join(lines)


def wide_table(summary: pd.DataFrame) -> str:
    """Every summary column under its CSV name (``--wide``)."""
    columns = [Column(key, key, "", _WIDE_FORMATS.get(key, ""), 0) for key in summary.columns]
    rows = summary.to_dict("records")
    formatted = pd.DataFrame({c.key: [c.cell(row) if c.number_format else _label(row[c.key]) for row in rows] for c in columns})
    return formatted.to_string(index=False)


def _listed(items: list[tuple[str, str, str, float]], span: Callable[[float, float], str]) -> str:
    """The runs a note is about: ``(name, algorithm, text, value)`` each; up to
    :data:`MAX_LISTED` one by one (``name: text``), more summed up per algorithm (``algorithm:
    N runs, span(lowest, highest value)``; an algorithm with one such run as ``name: text``)."""
    if len(items) <= MAX_LISTED:
        return "; ".join(f"{name}: {text}" for name, _, text, _ in items)
    groups: dict[str, list[tuple[str, str, str, float]]] = {}
    for item in items:
        groups.setdefault(item[1], []).append(item)
    return "; ".join(f"{group[0][0]}: {group[0][2]}" if len(group) == 1 else
                     f"{algorithm}: {len(group)} runs, {span(min(i[3] for i in group), max(i[3] for i in group))}"
                     for algorithm, group in groups.items())


def notes(summary: pd.DataFrame, sweep_keys: Sequence[str], dt_s: Mapping[str, float], width: int = TABLE_WIDTH) -> list[str]:
    """What the collisions, frequent fallbacks, truncated runs and unequal end states in
    ``summary`` mean (a paragraph each, wrapped to ``width``; none without them). ``dt_s``
    maps each run id to its step [s]."""
    labels = label_keys(summary, sweep_keys)

    def name(row: Mapping[str, object]) -> str:
        return " ".join(_label(row[key]) for key in labels)

    paragraphs = []
    collided = summary[summary["collisions"] > 0]
    if len(collided):
        where = _listed([(name(r), str(r["algorithm"]), str(int(r["collisions"])), float(r["collisions"]))
                         for r in collided.to_dict("records")], lambda low, high: f"{low:.0f} to {high:.0f} reports each")
        highway = collided[collided["kind"] == "frenet"]
        if len(highway):
            overlaps = int(highway["overlap_steps"].sum())
            reality = ("none of them is a real overlap: every report is SUMO's alone" if overlaps == 0 else
                       f"the bodies really overlapped in {overlaps} steps (overlap_steps, see --wide)")
            paragraphs.append(f"collisions ({where}) are SUMO's reports. On the highway's bends SUMO compares positions on different "
                              f"lanes, which are up to about 5 m off, so it can report a collision where the bodies are metres apart; "
                              f"in the true geometry {reality}. See docs/planners.md, 'The highway'.")
        if len(highway) < len(collided):
            paragraphs.append(f"collisions ({where}): SUMO reported the ego's body overlapping another vehicle's (in car following: "
                              "the gap, front to front, fell below the leader's length).")
    many = []
    for r in summary.to_dict("records"):
        steps = r["duration_s"] / dt_s[r["run_id"]]
        if steps > 0 and r["n_fallbacks"] > MANY_FALLBACKS * steps:
            share = 100 * r["n_fallbacks"] / steps
            many.append((name(r), str(r["algorithm"]), f"{int(r['n_fallbacks'])} of {steps:.0f} steps, {share:.1f} %", share))
    if many:
        where = _listed(many, lambda low, high: f"{low:.1f} to {high:.1f} % of their steps")
        paragraphs.append(f"fallbacks ({where}) are steps that executed a fallback instead of the planner's choice (no solver "
                          "succeeded: the previous plan shifted, or a braking roll-out; on the highway also a re-timed plan that failed "
                          "the re-check (safety radius or body footprint), or no feasible candidate). See docs/planners.md, "
                          "'Planners and solver'.")
    paragraphs += _comparison_notes(summary, sweep_keys, name)
    return [textwrap.fill(p, width, initial_indent="note: ", subsequent_indent="  ") for p in paragraphs]


def _comparison_notes(summary: pd.DataFrame, sweep_keys: Sequence[str], name: Callable[[Mapping[str, object]], str]) -> list[str]:
    """The notes on truncated runs and on compared runs that end unequally (``name`` labels a row)."""
    if "truncated" not in summary.columns:
        return []
    paragraphs = []
    cut = summary[summary["truncated"].eq(True)]  # runs finished before the column existed have none: not known to be cut
    if len(cut):
        where = _listed([(name(r), str(r["algorithm"]), f"{r['distance_m']:.1f} m in {r['duration_s']:.1f} s", float(r["distance_m"]))
                         for r in cut.to_dict("records")], lambda low, high: f"{low:.1f} to {high:.1f} m")
        per_cycle = " (in car following it applies to each drive cycle)" if (cut["kind"] == "acc").any() else ""
        paragraphs.append(f"truncated runs ({where}): stop.time_s{per_cycle}, or the highway's step limit, ended them before "
                          "their drive cycles or their stop.distance_m did, so they cover only part of the trip (summary column "
                          "truncated).")
    unequal = unequal_groups(summary, sweep_keys)
    if unequal:
        shown = [f"{label + ': ' if label else ''}{rows['distance_m'].min():.1f} to {rows['distance_m'].max():.1f} m, end speed "
                 f"{rows['end_speed_mps'].min():.2f} to {rows['end_speed_mps'].max():.2f} m/s" for label, rows in unequal[:MAX_LISTED]]
        more = f"; and {len(unequal) - MAX_LISTED} more groups" if len(unequal) > MAX_LISTED else ""
        paragraphs.append(f"unequal end states ({'; '.join(shown)}{more}): the runs compared here end more than {100 * UNEQUAL:g} % "
                          "apart in distance or speed, so their fuel and mpg price different trips: the table shows mpg_ke instead "
                          "of mpg (mpg/ke: the fuel less what the model charges for the change from start to end speed, per "
                          "distance driven; mpg is in summary.csv and --wide). See docs/usage.md, 'Console output'.")
    return paragraphs


def print_results(summary: pd.DataFrame, loaded: ScenarioFile, results_dir: Path, wide: bool = False) -> None:
    """Print the table of a scenario file's summary (wide or default), the notes under it and
    where the results are (``results_dir``). Its labels are the sweep keys, and ``replication``
    with ``replications: N`` (N > 1)."""
    sweep_keys = list(dict.fromkeys(key for run in loaded.runs for key in run.sweep_values))
    print(wide_table(summary) if wide else table(summary, sweep_keys))
    for paragraph in notes(summary, sweep_keys, {run.run_id: run.scenario.dt_s for run in loaded.runs}):
        print(paragraph)
    print(f"results: {results_dir}/")
