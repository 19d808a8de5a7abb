"""The report's figures from a results folder (matplotlib, PNG).

Each ``draw_*`` function returns the :class:`~matplotlib.figure.Figure` it drew (``None``
when the runs do not allow it), so that what is plotted can be read back from its axes;
:func:`write_figures` saves every figure the runs allow into the report folder.

* ``timeseries_acc.png``: speed (with the leader), gap to the leader (``d_min`` marked), jerk
  and fuel used over the time since the start of the cycle's window (paper Fig. 4C);
* ``timeseries_png.png``: speed, jerk and the fuel saved against CC at the same distance,
  with the planner's fuel model and with SUMO's (HBEFA4), over the distance driven (Fig. 3);
* ``timeseries_frenet.png``: speed, lateral offset (lanes labelled), jerk and fuel used over
  the distance driven, as fixed-distance runs end at different times (Fig. 5);
* ``bars_acc.png`` and ``bars_frenet.png`` (:mod:`emato_sumo.report.bars`, Fig. 6);
* ``elevation.png``: the elevation profiles of the roads the runs drove (Fig. 4B);
* ``highway_xy.png``: one highway run with its traffic: the whole road in x-y and a close-up
  in Frenet coordinates (s, d) with the lanes labelled (needs ``output.traffic``);
* the penetration section's (mixed traffic): ``penetration_fuel.png``
  (:mod:`emato_sumo.report.penetration`), ``followers_fuel.png`` (:mod:`emato_sumo.report.followers`),
  ``string_stability.png`` and ``throughput.png`` (:mod:`emato_sumo.report.against_share`).

Line styles (:func:`~emato_sumo.report.style.style`) keep runs that tie visible: CC is drawn wide and solid with
Quintic-E dashed on top; QF-X and EMATO-FX share a hue (light, dark) and the V, M, E
variants differ in line style, so QF-V under QF-M (and EMATO-FV under EMATO-FM) stay visible.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the file-only backend)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from emato_sumo.analysis import load_timeseries, select  # noqa: E402
from emato_sumo.metrics.records import sumo_fuel_used_g  # noqa: E402
from emato_sumo.report import bars  # noqa: E402
from emato_sumo.report.against_share import draw_string_stability, draw_throughput  # noqa: E402
from emato_sumo.report.followers import draw_followers  # noqa: E402
from emato_sumo.report.penetration import draw_penetration  # noqa: E402
from emato_sumo.report.style import DPI, style  # noqa: E402
from emato_sumo.report.tables import PNG_BASELINE, Table, row_keys  # noqa: E402
from emato_sumo.study.outputs import TIMESERIES_FILE  # noqa: E402
from emato_sumo.world import cycles, network, road, vehicles  # noqa: E402
from emato_sumo.world.geometry import RoadGeometry, body_corners  # noqa: E402

PAPER_CASE = {"vehicle": "truck", "slope": "rolling", "cycle": "HWFET"}  # the paper's case study, where present
PREFERRED_HIGHWAY_ALGORITHMS = ("EMATO-FM", "EMATO-FE", "EMATO-FV")
HIGHWAY_ROAD = "three_lane"
ZOOM_HALF_WINDOW_S = 6.0
ZOOM_MARGIN_M = 20.0  # road shown before and after the ego's path in the close-up
SNAPSHOTS = 4
SERIES_COLUMNS = ("time_s", "vehicle_id", "role", "algorithm", "cycle", "s_m", "d_m", "v_mps", "jerk_mps3", "fuel_ml",
                  "sumo_fuel_mgps", "gap_m")
DISTANCE_LABEL = "distance driven [m]"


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


def save(fig: plt.Figure, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` and close it."""
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def _series(results: pd.DataFrame, kind: str, selection: dict[str, str]) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """The chosen runs (:func:`choose_runs`) that recorded a timeseries, and their ego and
    leader rows of one cycle (the selection's where the runs drove it, else the paper's
    where present, else their first)."""
    runs = choose_runs(results, kind, selection)
    runs = runs[[(Path(d) / TIMESERIES_FILE).is_file() for d in runs["run_dir"]]]
    if runs.empty:
        return None
    rows = load_timeseries(runs, columns=SERIES_COLUMNS)
    rows = rows[rows["role"].isin(["ego", "leader"])]
    if rows.empty:  # runs without egos (a mixed stream's vehicles are automated or SUMO's drivers)
        return None
    cycle = _first_or_preferred(rows["cycle"], selection.get("cycle") if selection.get("cycle") in set(rows["cycle"]) else PAPER_CASE["cycle"])
    return runs, rows[rows["cycle"] == cycle]


def _egos(runs: pd.DataFrame, rows: pd.DataFrame) -> Iterator[tuple[str, pd.DataFrame]]:
    """Per algorithm, the rows of the run's first ego, with ``distance_m`` (driven since its
    first row) and ``sumo_fuel_ml`` (SUMO's fuel used before each row) added."""
    for _, run in runs.iterrows():
        ego = rows[(rows["run_id"] == run["run_id"]) & (rows["role"] == "ego")]
        if ego.empty:  # a run that did not drive this cycle (missing or failed)
            continue
        ego = ego[ego["vehicle_id"] == ego["vehicle_id"].iloc[0]]
        sumo_g = sumo_fuel_used_g(ego["sumo_fuel_mgps"].to_numpy(), float(run["dt_s"]))
        yield str(run["algorithm"]), ego.assign(distance_m=ego["s_m"] - ego["s_m"].iloc[0],
                                                sumo_fuel_ml=vehicles.fuel_volume_ml(sumo_g, float(run["fuel_density_gpl"])))


def _label(axes: Sequence[plt.Axes], labels: Sequence[str], xlabel: str) -> None:
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=3, fontsize=8, loc="best")
    axes[-1].set_xlabel(xlabel)


def _case(runs: pd.DataFrame) -> str:
    first = runs.iloc[0]
    return f"{first['scenario']} ({first['kind']}): {first['vehicle']}, {first['slope']}"


def window_start(run: pd.Series, cycle: str) -> str:
    """Where ``t = 0`` of an ACC run's ``cycle`` lies on the cycle's own clock."""
    window = run.get("window")
    if window == "paper" and cycle in cycles.PAPER_WINDOWS_S:
        return f"second {cycles.PAPER_WINDOWS_S[cycle][0]:g} of {cycle}, the start of the paper's window"
    if window in (None, "full") or pd.isna(window):
        return f"the start of {cycle}"
    return f"second {float(yaml.safe_load(str(window))[0]):g} of {cycle}, the start of the scenario's window"


def draw_timeseries_acc(results: pd.DataFrame, selection: dict[str, str]) -> plt.Figure | None:
    """Speed (and the leader's), gap to the leader with ``d_min`` marked, jerk and fuel used of
    the chosen car-following runs over one cycle's time."""
    chosen = _series(results, "acc", selection)
    if chosen is None:
        return None
    runs, rows = chosen
    cycle = str(rows["cycle"].iloc[0])
    fig, axes = plt.subplots(4, 1, figsize=(8, 9.5), sharex=True)
    speed, gap, jerk, fuel = axes
    leader = rows[(rows["role"] == "leader") & (rows["run_id"] == runs["run_id"].iloc[0])]
    if len(leader):
        speed.plot(leader["time_s"], leader["v_mps"], color="0.55", ls=(0, (4, 2)), lw=1.2, label=f"leader ({cycle})")
    for algorithm, ego in _egos(runs, rows):
        line = style(algorithm)
        speed.plot(ego["time_s"], ego["v_mps"], label=algorithm, **line)
        gap.plot(ego["time_s"], ego["gap_m"], **line)
        jerk.plot(ego["time_s"], ego["jerk_mps3"], **{**line, "lw": 0.8})
        fuel.plot(ego["time_s"], ego["fuel_ml"], **line)
    d_min = float(runs["acc.d_min_m"].iloc[0])
    gap.axhline(d_min, color="k", ls=":", lw=1.0, label=f"d_min = {d_min:g} m")
    gap.legend(fontsize=8, loc="best")
    _label(axes, ("speed [m/s]", "gap to the leader [m]", "jerk [m/s³]", "fuel used [mL]"),
           f"time t [s]   (t = 0 is {window_start(runs.iloc[0], cycle)})")
    speed.set_title(f"{_case(runs)}, {cycle}")
    return fig


def draw_timeseries_png(results: pd.DataFrame, selection: dict[str, str]) -> plt.Figure | None:
    """Speed, jerk and the fuel saved against the baseline (CC, else the first algorithm) at
    the same distance, with the planner's model and SUMO's, of the chosen PnG runs, up to the
    distance every run drove; the end of each plan segment is marked."""
    chosen = _series(results, "png", selection)
    if chosen is None:
        return None
    runs, rows = chosen
    egos = dict(_egos(runs, rows))
    baseline = PNG_BASELINE if PNG_BASELINE in egos else next(iter(egos))
    base = egos[baseline]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9.5), sharex=True)
    speed, jerk, planner, sumo = axes
    common = min(float(ego["distance_m"].iloc[-1]) for ego in egos.values())  # the distance every run drove
    at_end = {planner: [], sumo: []}
    for algorithm, ego in egos.items():
        line = style(algorithm)
        speed.plot(ego["distance_m"], ego["v_mps"], label=algorithm, **line)
        jerk.plot(ego["distance_m"], ego["jerk_mps3"], **line)
        x = np.append(ego["distance_m"][ego["distance_m"] < common].to_numpy(), common)
        for ax, column in ((planner, "fuel_ml"), (sumo, "sumo_fuel_ml")):
            used = np.interp(common, base["distance_m"], base[column])
            saved = np.interp(x, base["distance_m"], base[column]) - np.interp(x, ego["distance_m"], ego[column])
            ax.plot(x, saved, **line)
            if algorithm != baseline:
                at_end[ax].append(f"{algorithm}: {saved[-1]:+.3f} mL ({100.0 * saved[-1] / used:+.2f} %)")
    for ax, lines in at_end.items():
        ax.set_title(f"saved at {common:.1f} m: " + ", ".join(lines), fontsize=8, loc="right")
    segment = float(runs["png.segment_m"].iloc[0])
    for ax in axes:
        for end in np.arange(segment, float(base["distance_m"].iloc[-1]) + 1e-6, segment):
            ax.axvline(end, color="0.8", lw=0.8, zorder=0)
    saving = f"fuel saved vs {baseline} [mL]\n(+ = less fuel)"
    _label(axes, ("speed [m/s]", "jerk [m/s³]", f"{saving}\nplanner's fuel model", f"{saving}\nSUMO (HBEFA4)"),
           f"{DISTANCE_LABEL}   (grey lines: ends of the {segment:g} m plan segments)")
    speed.set_title(_case(runs))
    return fig


def _lane_labels(run: pd.Series) -> dict[int, str]:
    """Lane index -> label with the traffic's speed where the scenario names it."""
    lanes = yaml.safe_load(str(run.get("traffic.lanes"))) if pd.notna(run.get("traffic.lanes")) else None
    speeds = {int(lane["lane"]): lane.get("speed_kmh") for lane in lanes or [] if isinstance(lane, dict) and "lane" in lane}
    return {i: f"lane {i}" + (f" (traffic {speeds[i]:g} km/h)" if speeds.get(i) is not None else "") for i in speeds}


def _draw_lanes(ax: plt.Axes, geometry: RoadGeometry, labels: dict[int, str], start: float) -> None:
    """Lane edges (outer solid, inner dashed) as horizontal lines of a (distance, d) panel and
    each lane's label at its right-hand edge, at ``start`` along the road."""
    half = geometry.lane_width_m / 2
    edges = (min(geometry.lane_offsets_m) - half, *(o + half for o in geometry.lane_offsets_m))
    for d in edges:
        outer = d in (edges[0], edges[-1])
        ax.axhline(d, color="0.45" if outer else "0.7", lw=0.9 if outer else 0.7, ls="-" if outer else "--", zorder=0)
    for i, offset in enumerate(geometry.lane_offsets_m):
        ax.text(start, offset - half, " " + labels.get(i, f"lane {i}"), va="bottom", ha="left", fontsize=7, color="0.3",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 0.5}, zorder=5)
    ax.set_ylim(edges[0], edges[-1])


def draw_timeseries_frenet(results: pd.DataFrame, selection: dict[str, str]) -> plt.Figure | None:
    """Speed, lateral offset d (lanes labelled), jerk and fuel used of the chosen highway runs
    over the distance driven."""
    chosen = _series(results, "frenet", selection)
    if chosen is None:
        return None
    runs, rows = chosen
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True, gridspec_kw={"height_ratios": [1, 1, 0.8, 1]})
    speed, lateral, jerk, fuel = axes
    for algorithm, ego in _egos(runs, rows):
        line = style(algorithm)
        speed.plot(ego["distance_m"], ego["v_mps"], label=algorithm, **line)
        lateral.plot(ego["distance_m"], ego["d_m"], **line)
        jerk.plot(ego["distance_m"], ego["jerk_mps3"], **{**line, "lw": 0.8 * line["lw"]})
        fuel.plot(ego["distance_m"], ego["fuel_ml"], **line)
    geometry = network.road_geometry(HIGHWAY_ROAD, road.load(str(runs["scenario.slope"].iloc[0])))
    _draw_lanes(lateral, geometry, _lane_labels(runs.iloc[0]), 0.0)
    start = float(rows.loc[rows["role"] == "ego", "s_m"].iloc[0])
    _label(axes, ("speed [m/s]", "lateral offset d [m]\n(+ = left of the middle lane)", "jerk [m/s³]", "fuel used [mL]"),
           f"{DISTANCE_LABEL} along the road from s = {start:.0f} m")
    speed.set_title(_case(runs))
    return fig


def draw_elevation(results: pd.DataFrame) -> plt.Figure:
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
    return fig


def _highway_run(results: pd.DataFrame) -> pd.DataFrame:
    traffic = results.get("output.traffic", pd.Series(False, index=results.index)).astype(bool)
    candidates = results[(results["kind"] == "frenet") & traffic]
    if candidates.empty:
        return candidates
    preferred = next((a for a in PREFERRED_HIGHWAY_ALGORITHMS if a in set(candidates["algorithm"])), None)
    return candidates[candidates["algorithm"] == _first_or_preferred(candidates["algorithm"], preferred)].iloc[[0]]


def draw_highway(results: pd.DataFrame) -> plt.Figure | None:
    """One highway run with its traffic: the whole road in x-y with the ego's path, and a
    close-up around the ego's first lane change in Frenet coordinates (s along the road, d
    across it; lanes labelled) with the vehicles' bodies at a few instants."""
    run = _highway_run(results)
    if run.empty:
        return None
    algorithm = str(run["algorithm"].iloc[0])
    rows = load_timeseries(run, columns=("time_s", "vehicle_id", "role", "x_m", "y_m", "s_m", "d_m", "lane_index"))
    ego = rows[rows["role"] == "ego"]
    ego = ego[ego["vehicle_id"] == ego["vehicle_id"].iloc[0]]
    geometry = network.road_geometry(HIGHWAY_ROAD, road.load(str(run["scenario.slope"].iloc[0])))
    changes = ego["time_s"][ego["lane_index"].diff().fillna(0) != 0]
    centre = float(changes.iloc[0]) if len(changes) else float(ego["time_s"].median())
    t0, t1 = max(centre - ZOOM_HALF_WINDOW_S, float(ego["time_s"].min())), min(centre + ZOOM_HALF_WINDOW_S, float(ego["time_s"].max()))
    near = ego[ego["time_s"].between(t0, t1)]
    s0, s1 = float(near["s_m"].min()) - ZOOM_MARGIN_M, float(near["s_m"].max()) + ZOOM_MARGIN_M
    window = rows[rows["time_s"].between(t0, t1)]

    s = np.linspace(0.0, geometry.length_m, 3000)
    x, y, _ = geometry.frenet_to_global(s, np.zeros_like(s))
    aspect = (np.ptp(y) + 100.0) / (np.ptp(x) + 100.0)
    fig, (overview, zoom) = plt.subplots(2, 1, figsize=(12, 12 * aspect + 4.2), gridspec_kw={"height_ratios": [12 * aspect, 4.2]})
    overview.plot(x, y, color="0.6", lw=3.0, solid_capstyle="butt")
    overview.plot(ego["x_m"], ego["y_m"], color="C3", lw=1.5, label=f"ego ({algorithm})")
    section = (s >= s0) & (s <= s1)
    overview.plot(x[section], y[section], color="k", lw=5.0, solid_capstyle="butt", label=f"close-up, s = {s0:.0f} to {s1:.0f} m")
    overview.set_aspect("equal")
    overview.set_xlabel("x [m]")
    overview.set_ylabel("y [m]")
    overview.legend(fontsize=8, loc="best")
    overview.set_title("whole road")

    _draw_lanes(zoom, geometry, _lane_labels(run.iloc[0]), s0)
    times = np.linspace(t0, t1, SNAPSHOTS)
    colours = plt.cm.viridis(np.linspace(0, 0.9, SNAPSHOTS))
    ego_model = vehicles.load(str(run["scenario.vehicle"].iloc[0]))
    traffic_size = (float(run["traffic.vehicle_length_m"].iloc[0]), float(run["traffic.vehicle_width_m"].iloc[0]))
    for _, path in window.groupby("vehicle_id", observed=True, sort=False):
        if not path["s_m"].between(s0 - traffic_size[0], s1 + traffic_size[0]).any():
            continue
        is_ego = (path["role"] == "ego").iloc[0]
        zoom.plot(path["s_m"], path["d_m"], color="C3" if is_ego else "C0", lw=1.6 if is_ego else 0.7, alpha=1.0 if is_ego else 0.5,
                  zorder=3 if is_ego else 1)
        length, width = (ego_model.sumo.length_m, ego_model.sumo.width_m) if is_ego else traffic_size
        for t, colour in zip(times, colours, strict=True):
            i = int(np.argmin(np.abs(path["time_s"].to_numpy() - t)))
            front = (float(path["s_m"].iloc[i]), float(path["d_m"].iloc[i]))  # (s, d) of the front bumper
            zoom.add_patch(plt.Polygon(body_corners(front, 0.0, length, width), facecolor=colour,
                                       edgecolor="C3" if is_ego else "k", lw=1.4 if is_ego else 0.5, alpha=0.85, zorder=4 if is_ego else 2))
    zoom.set_xlim(s0, s1)
    zoom.set_xlabel("distance along the road s [m]")
    zoom.set_ylabel("lateral offset d [m]\n(+ = left)")
    zoom.set_title(f"close-up in Frenet coordinates, t = {t0:.1f} to {t1:.1f} s (d stretched)")
    handles = [plt.Line2D([], [], color="C3", lw=1.6, label=f"ego ({algorithm})"), plt.Line2D([], [], color="C0", lw=0.7, alpha=0.5, label="traffic")]
    handles += [plt.Rectangle((0, 0), 1, 1, color=c, label=f"t = {t:.1f} s") for t, c in zip(times, colours, strict=True)]
    zoom.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.suptitle(f"{run['scenario'].iloc[0]}: {run['vehicle'].iloc[0]}, {run['slope'].iloc[0]}, {algorithm} among the traffic")
    fig.tight_layout()
    return fig


def write_figures(results: pd.DataFrame, tables: Sequence[Table], selection: dict[str, str], out: Path) -> tuple[list[Path], list[str]]:
    """Save every figure the runs allow into ``out``; returns their paths and notes on the
    figures that could not be made."""
    by_name = {t.name: t for t in tables}
    drawers: dict[str, Callable[[], Any]] = {
        "timeseries_png": lambda: draw_timeseries_png(results, selection),
        "timeseries_acc": lambda: draw_timeseries_acc(results, selection),
        "timeseries_frenet": lambda: draw_timeseries_frenet(results, selection),
        "bars_acc": lambda: bars.draw_bars_acc(by_name),
        "bars_frenet": lambda: bars.draw_bars_frenet(by_name),
        "elevation": lambda: draw_elevation(results),
        "highway_xy": lambda: draw_highway(results),
        "penetration_fuel": lambda: draw_penetration(by_name),
        "followers_fuel": lambda: draw_followers(by_name),
        "string_stability": lambda: draw_string_stability(by_name),
        "throughput": lambda: draw_throughput(by_name),
    }
    paths, notes = [], []
    for name, draw in drawers.items():
        fig = draw()
        if fig is not None:
            paths.append(save(fig, out / f"{name}.png"))
    for kind in ("png", "acc", "frenet"):
        if selection and out / f"timeseries_{kind}.png" not in paths and (results["kind"] == kind).any():
            notes.append(f"no figure timeseries_{kind}.png: no kind-{kind} run with a timeseries has "
                         + ", ".join(f"{k}={v}" for k, v in selection.items()))
    if (results["kind"] == "frenet").any() and out / "highway_xy.png" not in paths:
        notes.append("no figure highway_xy.png: no highway run recorded its traffic (set output.traffic: true)")
    return paths, notes
