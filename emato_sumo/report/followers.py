"""The report's followers table: the SUMO drivers' fuel by their place behind an automated vehicle.

From each mixed-platoon run's ``fleet.csv`` (docs/method.md section 8). A SUMO driver's
*place* ``k`` is its ``behind_automated``: how many places behind the nearest automated vehicle
in front of it it drives (1: directly behind, 2: one SUMO driver between them, ...). SUMO
drivers with no automated vehicle in front (those ahead of the first) have no place and are
not in the table, nor are the automated vehicles (place 0). Per run at ``0 < p < 1`` and place
``k``, with ``P`` the platoon positions of its SUMO drivers at ``k`` (over every automated
vehicle: at ``p = 0.2`` of 10, vehicles 3 and 8 are at place 1) and the run at ``p = 0`` of the
same cell and replication (the same SUMO seed, every vehicle a SUMO driver) as the baseline,
under each fuel model::

    fuel per distance at k   = 100 sum_P fuel / sum_P distance           [L/100 km]
    the same at p = 0        = the same sums over the same positions P of the p = 0 run
    change                   = (fuel per distance at k / the same at p = 0 - 1) x 100 %

(fuel and distance summed over the run's cycles). The ``followers`` table gives per cell
(:func:`~emato_sumo.report.penetration.cell_keys`), ``p`` and ``k`` the number of drivers at
``k`` per run, the number of replications, both fuels per distance (means over the
replications) and the mean change with its 95 % t-interval over the replications and whether it
contains 0, as the ``penetration`` table does. ``followers_fuel.png`` draws the change against
``k``: a row of panels per cycle, vehicle and other cell key, a column per fuel model, one
line per algorithm and ``p``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from emato_sumo.analysis import RUN_DIR_COLUMN
from emato_sumo.report.penetration import (
    CONFIDENCE,
    FLEET_FUEL,
    MARKERS,
    MODEL_NAMES,
    ONE_REPLICATION,
    SHARE,
    cell_keys,
    contains_zero,
    contains_zero_note,
    fleet_runs,
    interval_columns,
)
from emato_sumo.report.style import style
from emato_sumo.report.tables import Table
from emato_sumo.study.outputs import FLEET_FILE
from emato_sumo.study.scenario import REPLICATION_KEY

TABLE = "followers"
FUEL = {"planner": "fuel_ml", "sumo": "sumo_fuel_ml"}  # fuel model -> fleet.csv's column
DODGE = 0.05  # the lines of one panel are drawn this far apart along k, so that their error bars do not hide each other


def _fleet_rows(runs: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Every run's ``fleet.csv`` summed over its cycles, one row per run and platoon position,
    with the run's cell labels, share and replication; and the runs that have no ``fleet.csv``."""
    frames, missing = [], []
    labels = [*cell_keys(runs), SHARE, REPLICATION_KEY]
    for _, run in runs.iterrows():
        file = Path(run[RUN_DIR_COLUMN]) / FLEET_FILE
        if not file.is_file():
            missing.append(str(run["run_id"]))
            continue
        fleet = pd.read_csv(file)
        per_vehicle = fleet.groupby("position", sort=True).agg(automated=("automated", "first"), behind=("behind_automated", "first"),
                                                               distance_m=("distance_m", "sum"), **{c: (c, "sum") for c in FUEL.values()})
        frames.append(per_vehicle.reset_index().assign(**{k: run[k] for k in labels}))
    return (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()), missing


def _l_per_100km(vehicles: pd.DataFrame, fuel: str) -> float:
    return 100.0 * float(vehicles[fuel].sum()) / float(vehicles["distance_m"].sum())


def followers_table(results: pd.DataFrame) -> list[Table]:
    """The ``followers`` table of the mixed-platoon runs in ``results`` (none without them; left
    out, with why, when no run has SUMO drivers behind an automated vehicle)."""
    runs = fleet_runs(results)
    if runs.empty:
        return []
    keys = cell_keys(runs)
    vehicles, missing = _fleet_rows(runs)
    notes = [f"runs without {FLEET_FILE} left out: {', '.join(missing)}"] if missing else []
    rows = []
    for cell, group in (vehicles.groupby(keys, observed=True, sort=False) if len(vehicles) else ()):
        labels = dict(zip(keys, cell))
        base = group[group[SHARE] == 0].set_index([REPLICATION_KEY, "position"])
        followers = group[(group[SHARE] > 0) & ~group["automated"].astype(bool) & (group["behind"] >= 1)]
        if base.empty and len(followers):
            notes.append(f"{', '.join(f'{k}={v}' for k, v in labels.items())}: no run at p = 0, so no change")
        for (share, behind), at_k in followers.groupby([SHARE, "behind"], sort=True):
            per_run = {model: [] for model in FUEL} | {f"{model}_p0": [] for model in FUEL}
            drivers = []
            for replication, own in at_k.groupby(REPLICATION_KEY, sort=True):
                drivers.append(len(own))
                same = [(replication, position) for position in own["position"]]
                for model, fuel in FUEL.items():
                    per_run[model].append(_l_per_100km(own, fuel))
                    per_run[f"{model}_p0"].append(_l_per_100km(base.loc[same], fuel) if all(i in base.index for i in same) else np.nan)
            row = {**labels, "share": share, "behind": int(behind), "drivers": float(np.mean(drivers)), "replications": len(drivers)}
            for model in FUEL:
                at, p0 = np.array(per_run[model]), np.array(per_run[f"{model}_p0"])
                paired = ~np.isnan(p0)
                row |= {f"{model}_l_per_100km": at.mean(), f"{model}_p0_l_per_100km": p0[paired].mean() if paired.any() else np.nan}
                row |= interval_columns(f"{model}_change_pct", (at[paired] / p0[paired] - 1.0) * 100.0)
                row[f"{model}_interval_contains_0"] = contains_zero(row[f"{model}_change_low_pct"], row[f"{model}_change_high_pct"])
            rows.append(row)
    if not rows:
        return [Table(TABLE, "", pd.DataFrame(), [*notes, "no run has a SUMO driver behind an automated vehicle (needs runs at 0 < p < 1)"])]
    frame = pd.DataFrame(rows)
    notes += contains_zero_note(frame, [*keys, "share", "behind"], "the change")
    if (frame["replications"] < 2).any():
        notes.append(ONE_REPLICATION)
    return [Table(TABLE, "Mixed platoons: the SUMO drivers' fuel per distance by their place behind the nearest automated vehicle "
                  "(1: directly behind), against the same platoon positions at p = 0 of the same cell and seed (negative: less fuel), "
                  f"mean and {CONFIDENCE:.0%} t-interval over the replications", frame, notes)]


def _shade(color: str, rank: int, count: int) -> tuple[float, float, float]:
    """``color`` darker for the higher shares: rank 0 of ``count`` light, the last the colour itself."""
    rgb = np.array(plt.matplotlib.colors.to_rgb(color))
    light = 0.45 * (count - 1 - rank) / max(count - 1, 1)
    return tuple(rgb + (1.0 - rgb) * light)


def draw_followers(tables: Mapping[str, Table]) -> plt.Figure | None:
    """``followers_fuel.png``: the SUMO drivers' mean fuel change [%] against their place behind
    the nearest automated vehicle, with its intervals: a row of panels per cell without its
    algorithm, a column per fuel model, a line per algorithm and ``p`` (the algorithm's colour,
    lighter for smaller ``p``; lines :data:`DODGE` apart along the place)."""
    table = tables.get(TABLE)
    if table is None or table.frame.empty:
        return None
    frame = table.frame
    cells = [k for k in frame.columns[: frame.columns.get_loc("share")] if k != "algorithm" and frame[k].nunique() > 1]
    groups = list(frame.groupby(cells, observed=True, sort=False)) if cells else [((), frame)]
    shares = sorted(frame["share"].unique())
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.4 * len(groups) + 0.6), sharex=True, squeeze=False)
    for (cell, rows), row_axes in zip(groups, axes, strict=True):
        lines = list(rows.groupby(["algorithm", "share"], observed=True, sort=False))
        for ax, model in zip(row_axes, FLEET_FUEL, strict=True):
            for index, ((algorithm, share), line) in enumerate(lines):
                line = line.sort_values("behind")
                mean = line[f"{model}_change_pct"].to_numpy(dtype=float)
                error = np.vstack([mean - line[f"{model}_change_low_pct"].to_numpy(dtype=float),
                                   line[f"{model}_change_high_pct"].to_numpy(dtype=float) - mean])
                look = style(str(algorithm))
                rank = shares.index(share)
                x = line["behind"].to_numpy(dtype=float) + DODGE * (index - (len(lines) - 1) / 2)
                ax.errorbar(x, mean, yerr=np.nan_to_num(error), capsize=3, marker=MARKERS[rank % len(MARKERS)],
                            color=_shade(look["color"], rank, len(shares)), ls=look["ls"], lw=look["lw"], label=f"{algorithm}, p = {share:g}")
            ax.axhline(0.0, color="0.5", lw=0.8)
            where = ", ".join(map(str, cell if isinstance(cell, tuple) else (cell,)))
            ax.set(title=f"{where + ': ' if where else ''}SUMO drivers under {MODEL_NAMES[model]}", ylabel="change against p = 0 [%]")
            ax.grid(alpha=0.3)
        row_axes[0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set(xlabel="place behind the nearest automated vehicle (1: directly behind)")
        ax.xaxis.get_major_locator().set_params(integer=True)
    fig.tight_layout()
    return fig
