"""The report's penetration section: fleet fuel against the automated share ``p`` (mixed platoons).

Runs with ``acc.penetration`` write one summary row, the fleet's (``vehicle_id`` ``fleet``,
docs/method.md section 8). A *cell* is one scenario's runs that share every label but ``p`` and
the replication: scenario, vehicle, slope, cycle, algorithm and any other swept key. Per run,
the change of the fleet's fuel per distance against the run at ``p = 0`` of the same cell and
the same replication (the same SUMO seed), under both fuel models::

    change = (fleet L/100 km at p / fleet L/100 km at p = 0 - 1) x 100 %   (negative: less fuel)

The ``penetration`` table gives per cell and ``p`` the number of replications, the mean fleet
fuel per distance and the mean change with its 95 % t-interval over the replications
(``mean ± t(0.975, n - 1) s / sqrt(n)``, ``s`` the sample standard deviation; none with one
replication) and whether that interval contains 0 (the change is then not told apart from
the seeds' noise). ``penetration_fuel.png`` draws the mean change against ``p`` with the
intervals, one panel per fuel model.

The section's other tables reuse this module's cells (:func:`fleet_runs`, :func:`cell_keys`),
its interval (:func:`t_interval`, :func:`interval_columns`) and its lines against ``p``
(:func:`draw_cells`): the followers' fuel by place (:mod:`emato_sumo.report.followers`),
string stability and throughput (:mod:`emato_sumo.report.against_share`).
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from emato_sumo.kinds import acc, frenet
from emato_sumo.metrics.fleet import FLEET_ID
from emato_sumo.report.style import style
from emato_sumo.report.tables import Table, row_keys, unit_suffix
from emato_sumo.study.scenario import REPLICATION_KEY

TABLE = "penetration"
CONFIDENCE = 0.95
FLEET_FUEL = {"planner": "fleet_l_per_100km", "sumo": "fleet_sumo_l_per_100km"}  # fuel model -> the fleet summary's column
MODEL_NAMES = {"planner": "the planner's fuel model", "sumo": "SUMO's HBEFA4"}


SHARE = "penetration_share"  # fleet_runs' column of p, from the key of the runs' kind
SHARE_KEYS = (acc.PENETRATION_SHARE, frenet.PENETRATION_SHARE)  # the kinds' dotted keys of p (a platoon's, a stream's)


def cell_keys(runs: pd.DataFrame) -> list[str]:
    """The labels of a cell: the tables' row keys (scenario, vehicle, slope, swept keys) but the
    replication, the drive cycle and the algorithm."""
    keys = [k for k in row_keys(runs, SHARE) if k != REPLICATION_KEY]
    return list(dict.fromkeys([*keys, "cycle", "algorithm"]))


def fleet_runs(results: pd.DataFrame) -> pd.DataFrame:
    """The fleet summary rows of the runs with a penetration share (one per run; empty without
    mixed traffic), their share ``p`` as column :data:`SHARE` (in place of the kind's key of
    :data:`SHARE_KEYS`: a platoon's and a stream's runs are the same table's cells), with a
    ``replication`` column (0 where the runs have no replications)."""
    present = [key for key in SHARE_KEYS if key in results.columns]
    if not present:
        return results.iloc[:0]
    share = results[present].bfill(axis=1).iloc[:, 0]  # a run has the key of its own kind only
    fleet = (results["vehicle_id"] == FLEET_ID) & share.notna()
    runs = results[fleet].drop(columns=present).copy()  # one block: the columns added below do not fragment it
    runs[SHARE] = share[fleet]
    runs.attrs = results.attrs
    runs[REPLICATION_KEY] = runs[REPLICATION_KEY] if REPLICATION_KEY in runs.columns else 0
    return runs


def t_interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and the two ends of its :data:`CONFIDENCE` t-interval of ``values`` (NaN ends below two values)."""
    mean = float(np.mean(values))
    if len(values) < 2:
        return mean, np.nan, np.nan
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values))
    return mean, mean - half, mean + half


def interval_columns(column: str, values: np.ndarray) -> dict[str, float]:
    """The mean of ``values`` as ``column`` and its :func:`t_interval` ends as ``column`` with
    ``_low`` and ``_high`` before its unit (``planner_change_pct``: ``planner_change_low_pct``,
    ``planner_change_high_pct``); all NaN without values."""
    unit = unit_suffix(column)
    stem = column[: len(column) - len(unit)]
    mean, low, high = t_interval(values) if len(values) else (np.nan, np.nan, np.nan)
    return {column: mean, f"{stem}_low{unit}": low, f"{stem}_high{unit}": high}


def contains_zero(low: float, high: float) -> str | float:
    """``yes`` when the interval from ``low`` to ``high`` contains 0, else ``no``; NaN without an interval."""
    return np.nan if np.isnan(low) else ("yes" if low <= 0 <= high else "no")


def contains_zero_note(frame: pd.DataFrame, keys: list[str], what: str) -> list[str]:
    """A note per fuel model naming the rows of ``frame`` (by ``keys``) whose ``<model>_interval_contains_0`` is yes."""
    notes = []
    for model in FLEET_FUEL:
        within = frame[frame[f"{model}_interval_contains_0"] == "yes"]
        if len(within):
            where = "; ".join(", ".join(f"{k}={row[k]}" for k in keys if k != "scenario") for _, row in within.iterrows())
            notes.append(f"under {MODEL_NAMES[model]} the interval contains 0 ({what} is not told apart from the seeds' noise) at: {where}")
    return notes


ONE_REPLICATION = "cells with one replication have no interval: set replications: N (N >= 2) to give each cell N seeds"


def penetration_table(results: pd.DataFrame) -> list[Table]:
    """The ``penetration`` table of the fleet rows in ``results`` (none without mixed platoons)."""
    runs = fleet_runs(results)
    if runs.empty:
        return []
    keys = cell_keys(runs)
    rows, notes = [], []
    for cell, group in runs.groupby(keys, observed=True, sort=False):
        labels = dict(zip(keys, cell))
        base = group[group[SHARE] == 0].set_index(REPLICATION_KEY)
        if base.empty:
            notes.append(f"{', '.join(f'{k}={v}' for k, v in labels.items())}: no run at p = 0, so no change")
        for share, at_p in group.groupby(SHARE, sort=True):
            row = {**labels, "share": share, "replications": len(at_p)}
            paired = at_p[at_p[REPLICATION_KEY].isin(base.index)]
            for model, column in FLEET_FUEL.items():
                row[f"{model}_l_per_100km"] = at_p[column].mean()
                change = (paired[column].to_numpy() / base.loc[paired[REPLICATION_KEY], column].to_numpy() - 1.0) * 100.0
                row |= interval_columns(f"{model}_change_pct", change)
                within = contains_zero(row[f"{model}_change_low_pct"], row[f"{model}_change_high_pct"])
                row[f"{model}_interval_contains_0"] = within if share != 0 else np.nan
            rows.append(row)
    frame = pd.DataFrame(rows)
    notes += contains_zero_note(frame, [*keys, "share"], "the change")
    if (frame["replications"] < 2).any():
        notes.append(ONE_REPLICATION)
    return [Table(TABLE, "Mixed traffic: fleet fuel per distance against the automated share p, and its change against p = 0 "
                  f"of the same cell and seed (negative: less fuel), mean and {CONFIDENCE:.0%} t-interval over the replications",
                  frame, notes)]


def line_keys(frame: pd.DataFrame, before: str = "share") -> list[str]:
    """The cell keys of a section table (its columns before ``before``) that vary among its rows
    and so name its lines (``algorithm`` when none varies); ``scenario`` only where it varies."""
    keys = [k for k in frame.columns[: frame.columns.get_loc(before)] if frame[k].nunique() > 1]
    return keys or ["algorithm"]


MARKERS = "osD^vP*X"
DASHES = ("-", "--", ":", "-.")


def draw_cells(ax: plt.Axes, frame: pd.DataFrame, column: str, keys: list[str], x: str = "share") -> None:
    """One line per cell (``keys``) of ``frame``: ``column`` (the mean) against ``x`` with error
    bars to the :func:`interval_columns` ends (none where NaN), in the colour of the cell's
    algorithm (:func:`~emato_sumo.report.style.style`); where its other keys vary (cycle,
    vehicle, ...), each of their combinations has its own marker and dashes."""
    unit = unit_suffix(column)
    stem = column[: len(column) - len(unit)]
    others = [k for k in keys if k != "algorithm"]
    combos = list(dict.fromkeys(map(tuple, frame[others].astype(str).to_numpy()))) if others else [()]
    for cell, rows in frame.groupby(keys, observed=True, sort=False):
        rows = rows.sort_values(x)
        mean = rows[column].to_numpy(dtype=float)
        below = mean - rows[f"{stem}_low{unit}"].to_numpy(dtype=float)
        above = rows[f"{stem}_high{unit}"].to_numpy(dtype=float) - mean
        look = style(str(rows["algorithm"].iloc[0]))
        combo = combos.index(tuple(rows[others].astype(str).iloc[0])) if others else 0
        label = ", ".join(map(str, cell if isinstance(cell, tuple) else (cell,)))
        ax.errorbar(rows[x].to_numpy(dtype=float), mean, yerr=np.nan_to_num(np.vstack([below, above])), capsize=3, label=label,
                    marker=MARKERS[combo % len(MARKERS)], color=look["color"], lw=look["lw"],
                    ls=DASHES[combo % len(DASHES)] if len(combos) > 1 else look["ls"])
    ax.grid(alpha=0.3)


def draw_penetration(tables: Mapping[str, Table]) -> plt.Figure | None:
    """``penetration_fuel.png``: the fleet's mean fuel change [%] against ``p`` with its
    intervals, one line per cell, in two panels (the planner's model, HBEFA4)."""
    table = tables.get(TABLE)
    if table is None or table.frame.empty:
        return None
    frame = table.frame
    keys = line_keys(frame)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    for ax, model in zip(axes, FLEET_FUEL, strict=True):
        draw_cells(ax, frame, f"{model}_change_pct", keys)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set(title=f"fleet fuel per distance under {MODEL_NAMES[model]}", xlabel="automated share p", ylabel="change against p = 0 [%]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
