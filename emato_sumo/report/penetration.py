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
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from emato_sumo.kinds.acc import PENETRATION_SHARE
from emato_sumo.metrics.fleet import FLEET_ID
from emato_sumo.report.style import style
from emato_sumo.report.tables import Table, row_keys
from emato_sumo.study.scenario import REPLICATION_KEY

TABLE = "penetration"
CONFIDENCE = 0.95
FLEET_FUEL = {"planner": "fleet_l_per_100km", "sumo": "fleet_sumo_l_per_100km"}  # fuel model -> the fleet summary's column
MODEL_NAMES = {"planner": "the planner's fuel model", "sumo": "SUMO's HBEFA4"}


def _cell_keys(runs: pd.DataFrame) -> list[str]:
    """The labels of a cell: the tables' row keys (scenario, vehicle, slope, swept keys) but the
    replication, the drive cycle and the algorithm."""
    keys = [k for k in row_keys(runs, PENETRATION_SHARE) if k != REPLICATION_KEY]
    return list(dict.fromkeys([*keys, "cycle", "algorithm"]))


def t_interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and the two ends of its :data:`CONFIDENCE` t-interval of ``values`` (NaN ends below two values)."""
    mean = float(np.mean(values))
    if len(values) < 2:
        return mean, np.nan, np.nan
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values))
    return mean, mean - half, mean + half


def penetration_table(results: pd.DataFrame) -> list[Table]:
    """The ``penetration`` table of the fleet rows in ``results`` (none without mixed platoons)."""
    if PENETRATION_SHARE not in results.columns:
        return []
    runs = results[(results["vehicle_id"] == FLEET_ID) & results[PENETRATION_SHARE].notna()].copy()
    if runs.empty:
        return []
    runs.attrs = results.attrs
    runs[REPLICATION_KEY] = runs[REPLICATION_KEY] if REPLICATION_KEY in runs.columns else 0
    keys = _cell_keys(runs)
    rows, notes = [], []
    for cell, group in runs.groupby(keys, observed=True, sort=False):
        labels = dict(zip(keys, cell))
        base = group[group[PENETRATION_SHARE] == 0].set_index(REPLICATION_KEY)
        if base.empty:
            notes.append(f"{', '.join(f'{k}={v}' for k, v in labels.items())}: no run at p = 0, so no change")
        for share, at_p in group.groupby(PENETRATION_SHARE, sort=True):
            row = {**labels, "share": share, "replications": len(at_p)}
            paired = at_p[at_p[REPLICATION_KEY].isin(base.index)]
            for model, column in FLEET_FUEL.items():
                row[f"{model}_l_per_100km"] = at_p[column].mean()
                change = (paired[column].to_numpy() / base.loc[paired[REPLICATION_KEY], column].to_numpy() - 1.0) * 100.0
                mean, low, high = t_interval(change) if len(change) else (np.nan, np.nan, np.nan)
                row |= {f"{model}_change_pct": mean, f"{model}_change_low_pct": low, f"{model}_change_high_pct": high,
                        f"{model}_interval_contains_0": ("yes" if low <= 0 <= high else "no") if share != 0 and not np.isnan(low) else np.nan}
            rows.append(row)
    frame = pd.DataFrame(rows)
    for model in FLEET_FUEL:
        within = frame[frame[f"{model}_interval_contains_0"] == "yes"]
        if len(within):
            where = "; ".join(", ".join(f"{k}={row[k]}" for k in (*keys, "share") if k != "scenario") for _, row in within.iterrows())
            notes.append(f"under {MODEL_NAMES[model]} the interval contains 0 (the change is not told apart from the seeds' noise) at: {where}")
    if (frame["replications"] < 2).any():
        notes.append("cells with one replication have no interval: set replications: N (N >= 2) to give each cell N seeds")
    return [Table(TABLE, "Mixed platoons: fleet fuel per distance against the automated share p, and its change against p = 0 "
                  f"of the same cell and seed (negative: less fuel), mean and {CONFIDENCE:.0%} t-interval over the replications",
                  frame, notes)]


def draw_penetration(tables: Mapping[str, Table]) -> plt.Figure | None:
    """``penetration_fuel.png``: the fleet's mean fuel change [%] against ``p`` with its
    intervals, one line per cell, in two panels (the planner's model, HBEFA4)."""
    table = tables.get(TABLE)
    if table is None or table.frame.empty:
        return None
    frame = table.frame
    keys = [k for k in frame.columns[: frame.columns.get_loc("share")] if k != "scenario" and frame[k].nunique() > 1] or ["algorithm"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    for ax, model in zip(axes, FLEET_FUEL, strict=True):
        for cell, rows in frame.groupby([*dict.fromkeys(["scenario", *keys])], observed=True, sort=False):
            rows = rows.sort_values("share")
            mean = rows[f"{model}_change_pct"].to_numpy(dtype=float)
            below = mean - rows[f"{model}_change_low_pct"].to_numpy(dtype=float)
            above = rows[f"{model}_change_high_pct"].to_numpy(dtype=float) - mean
            look = style(str(rows["algorithm"].iloc[0]))
            label = ", ".join(str(v) for k, v in zip(["scenario", *keys], cell if isinstance(cell, tuple) else (cell,)) if k in keys)
            ax.errorbar(rows["share"], mean, yerr=np.nan_to_num(np.vstack([below, above])), marker="o", capsize=3, label=label,
                        color=look["color"], ls=look["ls"], lw=look["lw"])
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set(title=f"fleet fuel per distance under {MODEL_NAMES[model]}", xlabel="automated share p", ylabel="change against p = 0 [%]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
