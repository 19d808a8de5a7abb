"""The paper's figures from a results folder (matplotlib, PNG).

* ``timeseries_<kind>.png``: speed, jerk and cumulative fuel over time, one line per
  algorithm, of the chosen runs (paper Figs. 3, 4C and 5);
* ``bars_<kind>.png``: average speed, RMS jerk and mpg (highway: ``mpg_ke``, at equal start
  and end speed) per algorithm x slope x vehicle (paper Fig. 6);
* ``elevation.png``: the elevation profiles of the roads the runs drove (Fig. 4B);
* ``highway_xy.png``: one highway run in x-y with its traffic (needs ``output.traffic``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the file-only backend)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from emato_sumo.analysis import load_timeseries, select  # noqa: E402
from emato_sumo.report.tables import HIGHWAY_METRIC, ROW_KEYS, Table, row_keys  # noqa: E402
from emato_sumo.study.outputs import TIMESERIES_FILE  # noqa: E402
from emato_sumo.world import network, road, vehicles  # noqa: E402
from emato_sumo.world.geometry import body_corners  # noqa: E402

PAPER_CASE = {"vehicle": "truck", "slope": "rolling", "cycle": "HWFET"}  # the paper's case study, where present
PREFERRED_HIGHWAY_ALGORITHMS = ("EMATO-FM", "EMATO-FE", "EMATO-FV")
ZOOM_HALF_WINDOW_S = 6.0
SNAPSHOTS = 4
DPI = 130


def _first_or_preferred(values: Sequence, preferred: object) -> object:
    values = list(dict.fromkeys(v for v in values if pd.notna(v)))
    return preferred if preferred in values else values[0]


def choose_runs(results: pd.DataFrame, kind: str, selection: dict[str, str]) -> pd.DataFrame:
    """One run per algorithm of the ``kind`` scenario with the most algorithms: the
    ``selection`` (column -> value) where given, else the paper's case where present, else
    the first value of each swept key."""
    runs = results[results["kind"] == kind]
    runs = select(runs, **{k: v for k, v in selection.items() if k in runs.columns and k != "cycle"})
    if runs.empty:
        return runs
    counts = runs.groupby("scenario", observed=True, sort=False)["algorithm"].nunique()
    runs = runs[runs["scenario"] == counts.idxmax()]
    runs.attrs = results.attrs
    for key in row_keys(runs, "algorithm")[1:]:
        runs = runs[runs[key] == _first_or_preferred(runs[key], selection.get(key, PAPER_CASE.get(key)))]
    return runs.drop_duplicates("algorithm")


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def timeseries_figure(results: pd.DataFrame, kind: str, selection: dict[str, str], out: Path) -> Path | None:
    """Speed, jerk and cumulative fuel of the chosen runs; ``None`` without timeseries."""
    runs = choose_runs(results, kind, selection)
    runs = runs[[(Path(d) / TIMESERIES_FILE).is_file() for d in runs["run_dir"]]]
    if runs.empty:
        return None
    rows = load_timeseries(runs, columns=("time_s", "vehicle_id", "role", "algorithm", "cycle", "v_mps", "jerk_mps3", "fuel_ml"))
    rows = rows[rows["role"].isin(["ego", "leader"])]
    cycle = selection.get("cycle") or _first_or_preferred(rows["cycle"], PAPER_CASE["cycle"])
    rows = rows[rows["cycle"] == cycle]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    leader = rows[rows["role"] == "leader"]
    if len(leader):
        first = leader[leader["run_id"] == leader["run_id"].iloc[0]]
        axes[0].plot(first["time_s"], first["v_mps"], color="0.5", ls="--", lw=1.2, label=f"leader ({cycle})")
    egos = rows[rows["role"] == "ego"]
    for algorithm, ego in egos.groupby("algorithm", observed=True, sort=False):
        ego = ego[ego["vehicle_id"] == ego["vehicle_id"].iloc[0]]
        axes[0].plot(ego["time_s"], ego["v_mps"], lw=1.1, label=str(algorithm))
        axes[1].plot(ego["time_s"], ego["jerk_mps3"], lw=0.8, label=str(algorithm))
        axes[2].plot(ego["time_s"], ego["fuel_ml"], lw=1.1, label=str(algorithm))
    for ax, label in zip(axes, ("speed [m/s]", "jerk [m/s³]", "cumulative fuel [mL]")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=3, fontsize=8, loc="best")
    axes[2].set_xlabel("time [s]")
    first = runs.iloc[0]
    where = f"{first['vehicle']}, {first['slope']}" + (f", {cycle}" if kind == "acc" else "")
    axes[0].set_title(f"{first['scenario']} ({kind}): {where}")
    return _save(fig, out / f"timeseries_{kind}.png")


BAR_METRICS = (("avg_speed_mps", "average speed [m/s]"), ("rms_jerk_mps3", "RMS jerk [m/s³]"), ("mpg", "fuel economy [mpg]"))
HIGHWAY_BAR_METRICS = (*BAR_METRICS[:2], (HIGHWAY_METRIC, "fuel economy at equal\nstart and end speed [mpg_ke]"))


def bars_figure(metrics: Table, kind: str, out: Path) -> Path:
    """Average speed, RMS jerk and mpg (``frenet``: mpg_ke) per algorithm (bars) x slope (groups)
    x vehicle (columns) of the scenario with the most rows (the first value of any other swept key)."""
    bar_metrics = HIGHWAY_BAR_METRICS if kind == "frenet" else BAR_METRICS
    frame = metrics.frame
    frame = frame[frame["scenario"] == frame["scenario"].value_counts(sort=True).index[0]]  # the scenario with the most rows
    for key in [c for c in frame.columns[: frame.columns.get_loc("algorithm")] if c not in ("scenario", *ROW_KEYS)]:
        frame = frame[frame[key] == frame[key].iloc[0]]
    vehicle_names = list(dict.fromkeys(frame["vehicle"]))
    slopes = list(dict.fromkeys(frame["slope"]))
    algorithms = list(dict.fromkeys(frame["algorithm"]))
    fig, axes = plt.subplots(len(bar_metrics), len(vehicle_names), figsize=(4.2 * len(vehicle_names), 8), squeeze=False)
    width = 0.8 / len(algorithms)
    for col, vehicle in enumerate(vehicle_names):
        for row, (metric, label) in enumerate(bar_metrics):
            ax = axes[row][col]
            for i, algorithm in enumerate(algorithms):
                values = [frame[(frame["vehicle"] == vehicle) & (frame["slope"] == s) & (frame["algorithm"] == algorithm)][metric]
                          for s in slopes]
                heights = [v.iloc[0] if len(v) else np.nan for v in values]
                ax.bar(np.arange(len(slopes)) + (i - (len(algorithms) - 1) / 2) * width, heights, width, label=str(algorithm))
            ax.set_xticks(np.arange(len(slopes)), [str(s) for s in slopes])
            ax.set_ylabel(label)
            ax.grid(axis="y", alpha=0.3)
            if row == 0:
                ax.set_title(f"{vehicle}")
            if row == len(bar_metrics) - 1:
                ax.set_xlabel("road slope profile")
    handles, labels = axes[0][0].get_legend_handles_labels()  # one legend above the panels: none hides a bar
    fig.legend(handles, labels, loc="upper center", ncol=len(algorithms), fontsize=8, bbox_to_anchor=(0.5, 0.955), frameon=False)
    fig.suptitle(f"{frame['scenario'].iloc[0]} ({kind}): per algorithm, slope and vehicle")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return _save(fig, out / f"bars_{kind}.png")


def elevation_figure(results: pd.DataFrame, out: Path) -> Path:
    """The elevation profile of every road slope the runs used, over the longest distance driven."""
    column = "scenario.slope" if "scenario.slope" in results.columns else "slope"
    length = max(2000.0, float(np.ceil(results["distance_m"].max() / 1000.0) * 1000.0))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name in dict.fromkeys(results[column].astype(str)):
        profile = road.load(name)
        s = np.linspace(0.0, min(length, profile.length_m), 2000)
        ax.plot(s / 1000.0, profile.elevation_m(s), label=Path(name).stem)
    ax.set_xlabel("distance along the road s [km]")
    ax.set_ylabel("elevation [m]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Road elevation profiles")
    return _save(fig, out / "elevation.png")


def highway_figure(results: pd.DataFrame, out: Path) -> Path | None:
    """One highway run with its traffic in x-y: the whole road, and a close-up around the
    ego's first lane change with the vehicles drawn at a few instants."""
    candidates = results[(results["kind"] == "frenet") & results.get("output.traffic", pd.Series(False, index=results.index)).astype(bool)]
    if candidates.empty:
        return None
    algorithm = _first_or_preferred(candidates["algorithm"], next((a for a in PREFERRED_HIGHWAY_ALGORITHMS if a in set(candidates["algorithm"])), None))
    run = candidates[candidates["algorithm"] == algorithm].iloc[[0]]
    rows = load_timeseries(run, columns=("time_s", "vehicle_id", "role", "x_m", "y_m", "lane_index"))
    ego = rows[rows["role"] == "ego"]
    ego = ego[ego["vehicle_id"] == ego["vehicle_id"].iloc[0]]
    geometry = network.road_geometry("three_lane", road.load(str(run["scenario.slope"].iloc[0])))
    s = np.linspace(0.0, geometry.length_m, 3000)
    changes = ego["time_s"][ego["lane_index"].diff().fillna(0) != 0]
    centre = float(changes.iloc[0]) if len(changes) else float(ego["time_s"].median())
    t0, t1 = max(centre - ZOOM_HALF_WINDOW_S, float(ego["time_s"].min())), min(centre + ZOOM_HALF_WINDOW_S, float(ego["time_s"].max()))
    window = rows[(rows["time_s"] >= t0) & (rows["time_s"] <= t1)]
    near = ego[(ego["time_s"] >= t0) & (ego["time_s"] <= t1)]
    x0, x1, y0, y1 = near["x_m"].min() - 40, near["x_m"].max() + 40, near["y_m"].min() - 40, near["y_m"].max() + 40
    fig, (overview, zoom) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1, 1.4]})
    half = geometry.lane_width_m / 2
    edges = (min(geometry.lane_offsets_m) - half, *(o + half for o in geometry.lane_offsets_m))
    for ax in (overview, zoom):
        for d in edges:
            x, y, _ = geometry.frenet_to_global(s, np.full_like(s, d))
            outer = d in (edges[0], edges[-1])
            ax.plot(x, y, color="0.55" if outer else "0.75", lw=0.9 if outer else 0.7, ls="-" if outer else "--")
    overview.plot(ego["x_m"], ego["y_m"], color="C3", lw=1.5, label=f"ego ({algorithm})")
    overview.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="k", lw=1))
    times = np.linspace(t0, t1, SNAPSHOTS)
    colours = plt.cm.viridis(np.linspace(0, 0.9, SNAPSHOTS))
    ego_model = vehicles.load(str(run["scenario.vehicle"].iloc[0]))
    traffic_length, traffic_width = float(run["traffic.vehicle_length_m"].iloc[0]), float(run["traffic.vehicle_width_m"].iloc[0])
    for vid, path in window.groupby("vehicle_id", observed=True, sort=False):
        if not ((path["x_m"].between(x0, x1)) & (path["y_m"].between(y0, y1))).any():
            continue
        is_ego = (path["role"] == "ego").iloc[0]
        zoom.plot(path["x_m"], path["y_m"], color="C3" if is_ego else "C0", lw=1.6 if is_ego else 0.8, alpha=1.0 if is_ego else 0.6)
        heading = np.arctan2(np.gradient(path["y_m"].to_numpy()), np.gradient(path["x_m"].to_numpy()))
        for t, colour in zip(times, colours):
            i = int(np.argmin(np.abs(path["time_s"].to_numpy() - t)))
            length, width = (ego_model.sumo.length_m, ego_model.sumo.width_m) if is_ego else (traffic_length, traffic_width)
            zoom.add_patch(plt.Polygon(body_corners((path["x_m"].iloc[i], path["y_m"].iloc[i]), heading[i], length, width),
                                       facecolor=colour, edgecolor="C3" if is_ego else "k", lw=1.2 if is_ego else 0.5, alpha=0.85))
    zoom.set_xlim(x0, x1)
    zoom.set_ylim(y0, y1)
    for ax, title in ((overview, "whole road"), (zoom, f"close-up, t = {t0:.0f} to {t1:.0f} s")):
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title)
    handles = [plt.Line2D([], [], color="C3", lw=1.6, label=f"ego ({algorithm})"), plt.Line2D([], [], color="C0", lw=0.8, alpha=0.6, label="traffic")]
    handles += [plt.Rectangle((0, 0), 1, 1, color=c, label=f"t = {t:.1f} s") for t, c in zip(times, colours)]
    zoom.legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(f"{run['scenario'].iloc[0]}: {run['vehicle'].iloc[0]}, {run['slope'].iloc[0]}, {algorithm} among the traffic")
    fig.tight_layout()
    return _save(fig, out / "highway_xy.png")
