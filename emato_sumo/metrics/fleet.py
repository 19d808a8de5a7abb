"""What a mixed platoon or a highway stream did: ``fleet.csv`` (one row per vehicle and cycle) and the fleet's figures.

Computed from the recorded observations only (the run's timeseries rows, the collisions SUMO
reported), each vehicle by the same :func:`~emato_sumo.metrics.records.ego_summary` as an ego:
distance, time, fuel by the planner's polynomial model of its recorded motion (world/vehicles.py)
and by SUMO's HBEFA, RMS jerk, smallest gap. Besides (docs/method.md section 8, "Mixed platoons"):

- ``hard_brakes``: the times the acceleration falls below :data:`HARD_BRAKE_MPS2` (one per
  episode, however many steps it lasts);
- ``min_time_gap_s``: the smallest bumper gap (front-to-front gap less the vehicle ahead's
  length) over the own speed, over the steps at or above :data:`MOVING_MPS`;
- ``min_ttc_s``: the smallest time to collision, bumper gap over the closing speed, over the
  steps the vehicle is faster than the one ahead (``inf``: it never closes in).

The fleet (:func:`fleet_summary`) is the platoon behind the leader, not the leader (the drive
cycle, the same in every run), or every vehicle of a stream: fuel per distance ``100 fuel /
distance`` [L/100 km] under both models for all of it, its automated vehicles and its SUMO
drivers (NaN where there are none); a platoon's string stability as the ratios of the last
vehicle's speed standard deviation and peak deceleration to the leader's (the largest over the
cycles of the run); safety as the smallest time gap and TTC and the collisions (each vehicle's
count summed; SUMO's reports whose bodies overlap, and those that do not, apart).

A stream (:class:`StreamSection`; a highway stream's gaps are bumper gaps already) adds, from
the recorded positions as an induction loop would count them (each vehicle's crossing of a
point interpolated linearly between its two records around it):

- ``throughput_vph``: vehicles past the downstream point per hour, counted over the inflow's
  duration from the first one's crossing (or up to the run's end, if sooner);
- ``travel_time_s`` and ``delay_s``: a vehicle's time from its entry (first record) to the
  downstream point, and that less the time at the free speed over the same distance (means
  over the vehicles that got there; each vehicle's in ``fleet.csv``);
- ``speed_spread_upstream_mps`` / ``_downstream_mps``: the standard deviation of the speeds at
  which the vehicles pass the upstream / downstream point over the run (a growing spread:
  disturbances grow along the stream).

Figures that do not apply (a platoon's stream figures, a stream's string-stability ratios) are NaN.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from emato_sumo.metrics.records import ego_summary, l_per_100km, mpg
from emato_sumo.world.vehicles import VehicleModel, fuel_mass_g

HARD_BRAKE_MPS2 = -3.0  # an acceleration below this is a hard-braking event [m/s^2]
MOVING_MPS = 1.0  # the time gap counts from this speed on [m/s] (a stopped vehicle has none)
FLEET_ID = "fleet"  # the summary row's vehicle_id of a mixed platoon or a stream
FLEET_CSV_COLUMNS = (
    "run_id", "cycle", "vehicle_id", "role", "algorithm", "automated", "position", "behind_automated", "distance_m", "duration_s", "fuel_ml",
    "fuel_ke_ml", "end_speed_mps", "sumo_fuel_ml", "l_per_100km", "sumo_l_per_100km", "rms_jerk", "hard_brakes", "min_gap_m", "min_time_gap_s", "min_ttc_s",
    "collisions", "n_fallbacks", "lane_changes", "sumo_only_collisions", "travel_time_s", "delay_s",
)
STREAM_COLUMNS = ("throughput_vph", "travel_time_s", "delay_s", "speed_spread_upstream_mps", "speed_spread_downstream_mps")
"""The fleet row's figures of a highway stream (:func:`stream_figures`; NaN for a platoon)."""
FLEET_SUMMARY_COLUMNS = (
    "fleet_vehicles", "fleet_automated", "fleet_share", "fleet_l_per_100km", "fleet_sumo_l_per_100km", "automated_l_per_100km",
    "automated_sumo_l_per_100km", "human_l_per_100km", "human_sumo_l_per_100km", "speed_std_ratio", "peak_decel_ratio",
    "min_time_gap_s", "min_ttc_s", "hard_brakes", "automated_collisions", "automated_sumo_only_collisions", "automated_overlap_steps",
    *STREAM_COLUMNS,
)


@dataclass(frozen=True)
class StreamSection:
    """Where a stream is measured: the upstream and downstream points along the road [m], the
    free speed [m/s] a delay is measured against and the inflow's duration [s] (the throughput's
    counting window)."""

    upstream_m: float
    downstream_m: float
    free_speed_mps: float
    inflow_s: float


def _hard_brakes(a_mps2: np.ndarray) -> int:
    """Episodes of ``a < HARD_BRAKE_MPS2`` (NaN: no step)."""
    hard = np.nan_to_num(a_mps2, nan=0.0) < HARD_BRAKE_MPS2
    return int(np.count_nonzero(hard & ~np.concatenate(([False], hard[:-1]))))


def _with_ahead_speed(timeseries: pd.DataFrame) -> pd.DataFrame:
    """``timeseries`` with ``v_ahead_mps``, the speed of the row's ``leader_id`` at the same time."""
    ahead = timeseries[["cycle", "time_s", "vehicle_id", "v_mps"]].rename(columns={"vehicle_id": "leader_id", "v_mps": "v_ahead_mps"})
    return timeseries.merge(ahead, on=["cycle", "time_s", "leader_id"], how="left")


def _vehicle_row(rows: pd.DataFrame, vehicle: VehicleModel, dt_s: float, ahead_length_m: float) -> dict[str, float]:
    """One vehicle's figures over one cycle's rows (those of :data:`FLEET_CSV_COLUMNS` from distance
    on); ``ahead_length_m``: what the recorded ``gap_m`` less gives the bumper gap [m]."""
    scored = ego_summary(rows, vehicle, dt_s)
    v, gap = rows["v_mps"].to_numpy(), rows["gap_m"].to_numpy() - ahead_length_m
    moving = v >= MOVING_MPS
    closing = v - rows["v_ahead_mps"].to_numpy()
    closing = np.where(np.isnan(closing), 0.0, closing)
    ttc = gap[closing > 0] / closing[closing > 0]
    time_gap = gap[moving] / v[moving]  # NaN where no vehicle is ahead
    return {
        "distance_m": scored["distance_m"], "duration_s": scored["duration_s"], "fuel_ml": scored["fuel_ml"],
        "fuel_ke_ml": scored["fuel_ke_ml"], "end_speed_mps": scored["end_speed_mps"], "sumo_fuel_ml": scored["sumo_fuel_ml"], "l_per_100km": scored["l_per_100km"],
        "sumo_l_per_100km": l_per_100km(scored["distance_m"], scored["sumo_fuel_ml"]), "rms_jerk": scored["rms_jerk"],
        "hard_brakes": _hard_brakes(rows["a_mps2"].to_numpy()), "min_gap_m": scored["min_gap_m"],
        "min_time_gap_s": float(np.nanmin(time_gap)) if np.isfinite(time_gap).any() else float("nan"),
        "min_ttc_s": float(np.nanmin(ttc)) if len(ttc) else float("inf"), "n_fallbacks": scored["n_fallbacks"],
        "lane_changes": scored["lane_changes"],
    }


def crossings(timeseries: pd.DataFrame, point_m: float) -> pd.DataFrame:
    """When and how fast each vehicle of ``timeseries`` passes ``point_m`` along the road: one row
    per vehicle that does (``vehicle_id``, ``time_s``, ``v_mps``; linear between its two records
    around the point), in the order of the vehicles' first rows."""
    found = []
    for vehicle_id, rows in timeseries.groupby("vehicle_id", sort=False):
        s, t, v = (rows[c].to_numpy() for c in ("s_m", "time_s", "v_mps"))
        passing = np.flatnonzero((s[:-1] < point_m) & (s[1:] >= point_m))
        if len(passing):
            i = passing[0]
            f = (point_m - s[i]) / (s[i + 1] - s[i])
            found.append((vehicle_id, t[i] + f * (t[i + 1] - t[i]), v[i] + f * (v[i + 1] - v[i])))
    return pd.DataFrame(found, columns=["vehicle_id", "time_s", "v_mps"])


def _travel(timeseries: pd.DataFrame, section: StreamSection) -> pd.DataFrame:
    """Each vehicle's ``travel_time_s`` from its first record to the downstream point and
    ``delay_s`` against the free speed (the vehicles that get there)."""
    passing = crossings(timeseries, section.downstream_m).set_index("vehicle_id")
    first = timeseries.groupby("vehicle_id", sort=False)[["time_s", "s_m"]].first().loc[passing.index]
    travel = passing["time_s"] - first["time_s"]
    return pd.DataFrame({"travel_time_s": travel, "delay_s": travel - (section.downstream_m - first["s_m"]) / section.free_speed_mps})


def stream_figures(timeseries: pd.DataFrame, fleet: pd.DataFrame, section: StreamSection) -> dict[str, float]:
    """The stream's summary figures (see the module doc) of its vehicles' rows."""
    own = timeseries[timeseries["vehicle_id"].isin(fleet["vehicle_id"])]
    downstream, upstream = crossings(own, section.downstream_m), crossings(own, section.upstream_m)
    throughput = float("nan")
    if len(downstream):
        start = float(downstream["time_s"].min())
        end = min(start + section.inflow_s, float(own["time_s"].max()))
        if end > start:
            throughput = float(((downstream["time_s"] >= start) & (downstream["time_s"] < end)).sum()) / (end - start) * 3600.0
    return {"throughput_vph": throughput, "travel_time_s": float(fleet["travel_time_s"].mean()), "delay_s": float(fleet["delay_s"].mean()),
            "speed_spread_upstream_mps": _spread(upstream["v_mps"]), "speed_spread_downstream_mps": _spread(downstream["v_mps"])}


def _spread(speeds: pd.Series) -> float:
    """Standard deviation (population) of ``speeds`` [m/s]; NaN below two."""
    return float(speeds.std(ddof=0)) if len(speeds) >= 2 else float("nan")


def platoon_order(timeseries: pd.DataFrame) -> list[str]:
    """The platoon's vehicle ids, first behind the leader first, as recorded: each vehicle's
    ``leader_id`` is the one in front of it, the first's the role ``leader``."""
    ahead = dict(zip(timeseries["leader_id"].fillna(""), timeseries["vehicle_id"]))  # the vehicle behind each
    order, current = [], timeseries.loc[timeseries["role"] == "leader", "vehicle_id"].iloc[0]
    while current in ahead:
        current = ahead[current]
        order.append(current)
    return order


def _behind_automated(automated: list[bool]) -> list[float]:
    """For each platoon position, how many places behind the nearest automated vehicle in front
    of it (or at it: 0) it is; NaN with none in front."""
    found, last = [], None
    for position, is_automated in enumerate(automated):
        last = position if is_automated else last
        found.append(float("nan") if last is None else float(position - last))
    return found


def fleet_frame(timeseries: pd.DataFrame, collisions: Mapping[str, int], vehicle: VehicleModel, dt_s: float,
                sumo_only_collisions: Mapping[str, int] | None = None, stream: StreamSection | None = None) -> pd.DataFrame:
    """``fleet.csv``'s rows (:data:`FLEET_CSV_COLUMNS`): one per vehicle of the platoon (in
    :func:`platoon_order`) or of the ``stream`` (in order of entry: of their first rows) and cycle
    of ``timeseries`` (the run's rows); automated = role ``ego``. ``collisions`` and
    ``sumo_only_collisions``: SUMO's reports per vehicle over the run whose bodies overlap and
    those that do not (on each of its rows); ``behind_automated``: places behind the nearest
    automated vehicle in front, or that entered before (0: automated itself; NaN: none), what the
    followers' fuel by position groups by; ``travel_time_s``, ``delay_s``: a stream's (NaN in a platoon)."""
    rows = []
    data = _with_ahead_speed(timeseries)
    roles = timeseries.groupby("vehicle_id")["role"].first()
    order = platoon_order(timeseries) if stream is None else [v for v in dict.fromkeys(timeseries["vehicle_id"]) if roles[v] != "traffic"]
    behind = _behind_automated([roles[vehicle_id] == "ego" for vehicle_id in order])
    travel = _travel(timeseries, stream) if stream is not None else pd.DataFrame(columns=["travel_time_s", "delay_s"])
    ahead_length = vehicle.sumo.length_m if stream is None else 0.0  # every vehicle is of the run's model
    sumo_only = sumo_only_collisions or {}
    for cycle, segment in data.groupby("cycle", sort=False):
        by_vehicle = dict(tuple(segment.groupby("vehicle_id", sort=False)))
        for position, vehicle_id in enumerate(order):
            own = by_vehicle[vehicle_id]
            rows.append({"run_id": own["run_id"].iloc[0], "cycle": cycle, "vehicle_id": vehicle_id, "role": own["role"].iloc[0],
                         "algorithm": own["algorithm"].iloc[0], "automated": bool(roles[vehicle_id] == "ego"), "position": position,
                         "behind_automated": behind[position],
                         **_vehicle_row(own, vehicle, dt_s, ahead_length), "collisions": int(collisions.get(vehicle_id, 0)),
                         "sumo_only_collisions": int(sumo_only.get(vehicle_id, 0)),
                         **{key: float(travel[key].get(vehicle_id, np.nan)) for key in ("travel_time_s", "delay_s")}})
    return pd.DataFrame(rows, columns=list(FLEET_CSV_COLUMNS))


def _group_figures(fleet: pd.DataFrame, prefix: str) -> dict[str, float]:
    """Fuel per distance of the vehicles of ``fleet`` under both models (NaN: none of them)."""
    distance = float(fleet["distance_m"].sum())
    return {f"{prefix}_l_per_100km": l_per_100km(distance, float(fleet["fuel_ml"].sum())),
            f"{prefix}_sumo_l_per_100km": l_per_100km(distance, float(fleet["sumo_fuel_ml"].sum()))}


def _string_stability(timeseries: pd.DataFrame, last: str) -> tuple[float, float]:
    """The largest over the cycles of the last vehicle's speed standard deviation over the
    leader's, and of its peak deceleration over the leader's (NaN: the leader's is 0)."""
    speed, decel = [], []
    for _, segment in timeseries.groupby("cycle", sort=False):
        leader = segment[segment["role"] == "leader"]
        follower = segment[segment["vehicle_id"] == last]
        speed.append(_ratio(float(follower["v_mps"].std(ddof=0)), float(leader["v_mps"].std(ddof=0))))
        decel.append(_ratio(max(0.0, -float(np.nanmin(follower["a_mps2"]))), -float(np.nanmin(leader["a_mps2"]))))
    return float(np.max(speed)), float(np.max(decel))


def _ratio(value: float, reference: float) -> float:
    return value / reference if reference > 0 else float("nan")


def fleet_summary(fleet: pd.DataFrame, timeseries: pd.DataFrame, vehicle: VehicleModel, dt_s: float,
                  stream: StreamSection | None = None) -> dict[str, float]:
    """The summary row of a mixed platoon or a ``stream`` from its ``fleet.csv`` rows
    (:func:`fleet_frame`) and the run's timeseries: the output contract's per-ego columns that
    sum or pool over vehicles (distance, fuel under both models, mpg and mpg_ke, the mean speed
    of the vehicles and their mean end speed in the last cycle, jerk pooled over every step,
    smallest gap, collisions, lane changes; ``duration_s`` is each vehicle's in a platoon, the
    run's in a stream, whose mean speed is its distance over the vehicles' summed times) and
    :data:`FLEET_SUMMARY_COLUMNS`."""
    platoon = list(dict.fromkeys(fleet["vehicle_id"]))
    per_vehicle = fleet.groupby("vehicle_id", sort=False)
    automated = per_vehicle["automated"].first()
    distance, fuel, fuel_ke = float(fleet["distance_m"].sum()), float(fleet["fuel_ml"].sum()), float(fleet["fuel_ke_ml"].sum())
    last_cycle = fleet[fleet["cycle"] == fleet["cycle"].iloc[-1]]
    sumo_ml = float(fleet["sumo_fuel_ml"].sum())
    jerk = timeseries.loc[timeseries["vehicle_id"].isin(platoon), "jerk_mps3"].dropna().to_numpy()
    if stream is None:
        speed_ratio, decel_ratio = _string_stability(timeseries, platoon[-1])
        duration = float(fleet.groupby("cycle", sort=False)["duration_s"].first().sum())
        vehicle_time = duration * len(platoon)
        flow = dict.fromkeys(STREAM_COLUMNS, float("nan"))
    else:
        speed_ratio = decel_ratio = float("nan")
        duration, vehicle_time = float(timeseries["time_s"].max() - timeseries["time_s"].min()), float(fleet["duration_s"].sum())
        flow = stream_figures(timeseries, fleet, stream)
    automated_ids = fleet.loc[fleet["automated"], "vehicle_id"]
    return {
        "duration_s": duration, "distance_m": distance, "fuel_ml": fuel, "mpg": mpg(distance, fuel), "l_per_100km": l_per_100km(distance, fuel),
        "fuel_ke_ml": fuel_ke, "mpg_ke": mpg(distance, fuel_ke), "end_speed_mps": float(last_cycle["end_speed_mps"].mean()),
        "avg_speed_mps": distance / vehicle_time if vehicle_time > 0 else float("nan"), "mean_sq_jerk": float(np.mean(jerk**2)),
        "rms_jerk": float(np.sqrt(np.mean(jerk**2))), "min_gap_m": float(fleet["min_gap_m"].min()),
        "collisions": int(per_vehicle["collisions"].first().sum()), "n_fallbacks": int(fleet["n_fallbacks"].sum()),
        "sumo_only_collisions": int(per_vehicle["sumo_only_collisions"].first().sum()), "lane_changes": int(fleet["lane_changes"].sum()),
        "sumo_fuel_ml": sumo_ml, "sumo_fuel_g": fuel_mass_g(sumo_ml, vehicle.sumo.fuel_density_gpl), "sumo_mpg": mpg(distance, sumo_ml),
        "fuel_density_gpl": vehicle.sumo.fuel_density_gpl,
        "fleet_vehicles": len(platoon), "fleet_automated": int(automated.sum()), "fleet_share": float(automated.mean()),
        **_group_figures(fleet, "fleet"), **_group_figures(fleet[fleet["automated"]], "automated"),
        **_group_figures(fleet[~fleet["automated"]], "human"),
        "speed_std_ratio": speed_ratio, "peak_decel_ratio": decel_ratio, "min_time_gap_s": float(fleet["min_time_gap_s"].min()),
        "min_ttc_s": float(fleet["min_ttc_s"].min()), "hard_brakes": int(fleet["hard_brakes"].sum()),
        "automated_collisions": int(fleet.loc[fleet["automated"]].groupby("vehicle_id")["collisions"].first().sum()),
        "automated_sumo_only_collisions": int(fleet.loc[fleet["automated"]].groupby("vehicle_id")["sumo_only_collisions"].first().sum()),
        "automated_overlap_steps": int(timeseries.loc[timeseries["vehicle_id"].isin(automated_ids), "overlap"].sum()),
        **flow,
    }
