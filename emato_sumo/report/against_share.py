"""The report's string-stability and throughput tables: fleet summary columns against the automated share ``p``.

Both are one rule (:func:`share_table`): per cell (:func:`~emato_sumo.report.penetration.cell_keys`)
and ``p``, the number of replications and, for each column, its mean over the replications
with the 95 % t-interval of :func:`~emato_sumo.report.penetration.interval_columns` (the
values themselves, not a change against ``p = 0``; none with one replication).

- ``string_stability`` (docs/method.md section 8): ``speed_std_ratio``, the last vehicle's
  speed standard deviation over the leader's, and ``peak_decel_ratio``, its peak deceleration
  over the leader's (above 1: the platoon amplifies the leader's disturbances);
  ``string_stability.png`` draws both against ``p``, one panel each, the line 1 marked.
- ``throughput``: the columns of :data:`THROUGHPUT_COLUMNS` that hold a number in any of the
  fleet rows (the highway stream's vehicles per hour past a point near the end, travel time,
  delay against free flow, the speed's spread over time at two points); a platoon has none,
  and the table is then left out with a note that says so. ``throughput.png`` draws each such
  column against ``p``, one panel each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import pandas as pd

from emato_sumo.report.penetration import (
    CONFIDENCE,
    ONE_REPLICATION,
    SHARE,
    cell_keys,
    draw_cells,
    fleet_runs,
    interval_columns,
    line_keys,
)
from emato_sumo.report.tables import Table, column_format

STRING_STABILITY = "string_stability"
THROUGHPUT = "throughput"
STRING_STABILITY_COLUMNS = ("speed_std_ratio", "peak_decel_ratio")
THROUGHPUT_COLUMNS = ("throughput_vph", "travel_time_s", "delay_s", "speed_spread_upstream_mps", "speed_spread_downstream_mps")
NO_THROUGHPUT = (f"no fleet row has a number in {', '.join(THROUGHPUT_COLUMNS)} (the highway stream's measurements; a platoon "
                 "behind a drive cycle has no inflow, so no throughput), so no table and no figure throughput.png")
STABLE_BELOW = 1.0  # a ratio below this: the last vehicle's disturbance is smaller than the leader's


def share_table(runs: pd.DataFrame, name: str, title: str, columns: Sequence[str]) -> Table:
    """Table ``name`` of the fleet rows ``runs`` (:func:`~emato_sumo.report.penetration.fleet_runs`):
    per cell and ``p`` the replications and the mean and interval of each of ``columns``."""
    keys = cell_keys(runs)
    rows = []
    for cell, group in runs.groupby(keys, observed=True, sort=False):
        for share, at_p in group.groupby(SHARE, sort=True):
            row = {**dict(zip(keys, cell)), "share": share, "replications": len(at_p)}
            for column in columns:
                row |= interval_columns(column, at_p[column].dropna().to_numpy(dtype=float))
            rows.append(row)
    frame = pd.DataFrame(rows)
    return Table(name, title, frame, [ONE_REPLICATION] if (frame["replications"] < 2).any() else [])


def _measured(runs: pd.DataFrame, columns: Sequence[str]) -> tuple[pd.DataFrame, list[str]]:
    """The rows of ``runs`` with a number in any of ``columns``, and those of ``columns`` that
    hold a number in any row (a platoon measures no throughput, a stream no string stability)."""
    numbers = runs[[c for c in columns if c in runs.columns]].apply(pd.to_numeric, errors="coerce")
    present = [c for c in numbers.columns if numbers[c].notna().any()]
    return runs[numbers[present].notna().any(axis=1)], present


def string_stability_table(results: pd.DataFrame) -> list[Table]:
    """The ``string_stability`` table of the mixed-platoon runs in ``results`` (none without them)."""
    runs, _ = _measured(fleet_runs(results), STRING_STABILITY_COLUMNS)
    if runs.empty:
        return []
    return [share_table(runs, STRING_STABILITY, "Mixed platoons: string stability against the automated share p, the last vehicle's "
                        f"speed standard deviation and peak deceleration over the leader's (below 1: damped), mean and {CONFIDENCE:.0%} "
                        "t-interval over the replications", STRING_STABILITY_COLUMNS)]


def throughput_table(results: pd.DataFrame) -> list[Table]:
    """The ``throughput`` table over the :data:`THROUGHPUT_COLUMNS` that hold numbers (none
    without mixed-traffic runs; left out, with why, when no column holds a number)."""
    runs = fleet_runs(results)
    if runs.empty:
        return []
    measured, present = _measured(runs, THROUGHPUT_COLUMNS)  # the runs that measure any of them (not a platoon beside them)
    if not present:
        return [Table(THROUGHPUT, "", pd.DataFrame(), [NO_THROUGHPUT])]
    return [share_table(measured, THROUGHPUT, "Mixed traffic: throughput, travel time, delay and speed spread against the automated "
                        f"share p, mean and {CONFIDENCE:.0%} t-interval over the replications", present)]


def draw_against_share(table: Table, columns: Sequence[str], reference: float | None = None, ylabel: str | None = None) -> plt.Figure:
    """A panel per column of ``columns`` in ``table``: its mean against ``p`` with its
    intervals, a line per cell (``reference``: a level marked in every panel; ``ylabel``:
    the panels' axis label, default each column's header)."""
    frame = table.frame
    keys = line_keys(frame)
    fig, axes = plt.subplots(1, len(columns), figsize=(5.5 * len(columns), 4.2), sharex=True, squeeze=False)
    for ax, column in zip(axes[0], columns, strict=True):
        draw_cells(ax, frame, column, keys)
        if reference is not None:
            ax.axhline(reference, color="0.5", lw=0.8)
        ax.set(title=column_format(column).header, xlabel="automated share p", ylabel=ylabel or column_format(column).header)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def draw_string_stability(tables: Mapping[str, Table]) -> plt.Figure | None:
    """``string_stability.png``: both ratios against ``p``, the level 1 marked (None without the table)."""
    table = tables.get(STRING_STABILITY)
    if table is None or table.frame.empty:
        return None
    return draw_against_share(table, STRING_STABILITY_COLUMNS, STABLE_BELOW, "ratio (below 1: the platoon damps the leader's)")


def draw_throughput(tables: Mapping[str, Table]) -> plt.Figure | None:
    """``throughput.png``: each of the table's :data:`THROUGHPUT_COLUMNS` against ``p`` (None without the table)."""
    table = tables.get(THROUGHPUT)
    if table is None or table.frame.empty:
        return None
    return draw_against_share(table, [c for c in THROUGHPUT_COLUMNS if c in table.frame.columns])
