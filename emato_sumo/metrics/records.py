"""Per-step records, the output contract's CSV files and the summary metrics.

``timeseries.csv`` has one row per recorded vehicle per step and a last row with the state
after the last step; row ``k`` describes the step from ``t_k`` to ``t_k + dt``: the state at
its start, the acceleration SUMO realised during it, the fuel rate at its start (decision 2)
and ``fuel_ml``, the fuel used before ``t_k`` (so ``fuel_ml[k+1] - fuel_ml[k] =
fuel_rate_mlps[k] dt``); the last row has the state and ``fuel_ml`` only. ``summary.csv``
has one row per ego, with the paper's metrics (docs/method.md section 8): distance and fuel
between the first and the last recorded sample (so every executed step counts: a 900 m run
is 900 m), mpg from their ratio, average speed = distance / duration, ``mean_sq_jerk`` =
mean of jerk^2 over the steps, ``rms_jerk`` its square root. In car following,
``gap_open_s`` is the time the ego took to open a start gap below ``d_min`` (0 when it
started at or above it; the longest over the cycles, NaN if one never opened) and
``mean_sq_jerk_opened``, ``rms_jerk_opened`` the jerk statistics from then on, without the
start-up. ``fuel_ke_ml`` and ``mpg_ke`` compare runs that end at different speeds (a
highway run that stops behind a slow car or just after overtaking it): the fuel less the
traction fuel of the speed change between the first and the last sample
(:meth:`~emato_sumo.world.vehicles.VehicleModel.speed_change_fuel_ml`), i.e. at equal start and
end speed. ``reference_fuel_ml`` and ``reference_mpg_chord`` (highway runs with
``reference.plane_point_kinematics``, else NaN) are the fuel the reference's accounting
charged, the sum of the steps' ``reference_fuel_rate_mlps`` times ``dt``, and the mpg of
``distance_chord`` on it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from emato_sumo.planning.types import SlopeLookup
from emato_sumo.world.vehicles import VehicleModel, fuel_volume_ml

if TYPE_CHECKING:
    from emato_sumo.cosim.controllers import Controller
    from emato_sumo.cosim.loop import Observations

TIMESERIES_COLUMNS = (
    "run_id", "cycle", "time_s", "vehicle_id", "role", "algorithm", "lane_index", "s_m", "d_m", "x_m", "y_m", "z_m",
    "v_mps", "a_mps2", "jerk_mps3", "a_traction_mps2", "a_brake_mps2", "a_resist_mps2", "slope_rad",
    "fuel_rate_mlps", "fuel_ml", "sumo_fuel_mgps", "gap_m", "leader_id", "closest_m", "overlap", "plan_ms", "solve_ms", "solver_iterations",
    "solver_status", "fallback", "plan_error_m", "xi_m", "gap_slack_m", "reference_fuel_rate_mlps",
)
SUMMARY_COLUMNS = (
    "run_id", "scenario", "kind", "vehicle", "slope", "algorithm", "cycle", "vehicle_id", "duration_s", "distance_m", "truncated",
    "fuel_ml", "mpg", "fuel_ke_ml", "mpg_ke", "distance_chord", "mpg_chord", "reference_fuel_ml", "reference_mpg_chord", "l_per_100km", "avg_speed_mps", "end_speed_mps",
    "mean_sq_jerk", "rms_jerk", "mean_abs_jerk", "gap_open_s",
    "mean_sq_jerk_opened", "rms_jerk_opened", "min_gap_m",
    "closest_approach_m", "lane_changes", "overlap_steps", "collisions", "sumo_only_collisions", "n_solves", "n_fallbacks", "own_plan_share", "solve_ms_median", "solve_ms_p95", "plan_ms_median", "sumo_fuel_g", "sumo_fuel_ml", "sumo_mpg",
    "fuel_density_gpl", "wall_s",
)
ML_PER_GALLON = 3785.41178
M_PER_MILE = 1609.344


def mpg(distance_m: float, fuel_ml: float) -> float:
    """Miles per US gallon: ``(distance / fuel) * 3785.41178 / 1609.344`` (NaN without fuel)."""
    return distance_m / fuel_ml * ML_PER_GALLON / M_PER_MILE if fuel_ml > 0 else float("nan")


def sumo_fuel_used_g(sumo_fuel_mgps: Sequence[float] | np.ndarray, dt_s: float) -> np.ndarray:
    """SUMO's fuel mass [g] used before each row of one vehicle's rows: the running sum of the
    rates [mg/s] of the rows before it times ``dt_s`` [s] (the last row, the state after the last
    step, has no rate; a row without a rate adds nothing)."""
    rates = np.nan_to_num(np.asarray(sumo_fuel_mgps, dtype=float))
    return np.concatenate(([0.0], np.cumsum(rates[:-1]))) * dt_s / 1000.0


def l_per_100km(distance_m: float, fuel_ml: float) -> float:
    """Fuel per distance in L/100 km, ``100 fuel_ml / distance_m`` (NaN without distance)."""
    return 100.0 * fuel_ml / distance_m if distance_m > 0 else float("nan")


def timeseries_frame(observed: Observations, controllers: Sequence[Controller], vehicle: VehicleModel, slope: SlopeLookup,
                     cycle: str) -> pd.DataFrame:
    """The output contract's rows (:data:`TIMESERIES_COLUMNS`) from the loop's observations,
    with the shared physics (``run_id`` left empty: the run fills it in).

    Acceleration = SUMO's realised speed change over the step; jerk = its change (the first
    row's against the start acceleration of a vehicle the loop drives, 0 for one SUMO drives);
    fuel rate at the start of the step by the vehicle's executed-motion accounting
    (``a_t = max(0, a + a_r)`` and the idle clamp, or the fuel cut of fitted SUMO classes);
    ``fuel_ml`` = fuel used before the row's time (forward Euler, decision 2). Traffic rows
    (``role`` traffic, not of ``vehicle``'s model) leave the traction, brake, resistance and
    fuel columns empty. The last row
    of a vehicle is its state after the last step: the columns of a step are empty there.
    """
    frames = []
    dt = observed.dt_s
    for c in controllers:
        if c.vehicle_id not in observed.records:  # recorded traffic that left the road before the first step ended
            continue
        data = pd.DataFrame.from_records(observed.records[c.vehicle_id], columns=observed.FIELDS)
        v = data["v_mps"].to_numpy()
        a = (data["v_next_mps"].to_numpy() - v) / dt
        a_before = c.initial_accel_mps2 if c.takes_control else a[0]  # SUMO-driven: its acceleration before is unknown
        theta = slope(data["s_m"].to_numpy())
        if c.role != "traffic":
            a_t, a_b, a_r = vehicle.traction_brake(v, a, theta)
            rate = vehicle.executed_fuel_rate(v, a, theta)
            fuel = np.concatenate(([0.0], np.cumsum(rate[:-1] * dt)))
        else:  # traffic is not of `vehicle`'s model: none of its road load, forces or fuel
            a_t = a_b = a_r = rate = fuel = np.full(len(v), np.nan)
        data = data.assign(
            run_id="", cycle=cycle, time_s=np.round(data["time_s"], 9), vehicle_id=c.vehicle_id, role=c.role,
            algorithm=c.algorithm, a_mps2=a, jerk_mps3=np.diff(a, prepend=a_before) / dt, a_traction_mps2=a_t,
            a_brake_mps2=a_b, a_resist_mps2=a_r, slope_rad=theta, fuel_rate_mlps=rate,
            fuel_ml=fuel,
        )
        frames.append(data[list(TIMESERIES_COLUMNS)])
    return pd.concat(frames, ignore_index=True)


def ego_summary(rows: pd.DataFrame, vehicle: VehicleModel, dt_s: float, d_min_m: float | None = None,
                chord: Callable[[np.ndarray], np.ndarray] | None = None) -> dict[str, float]:
    """Metrics of one ego's rows (one cycle, or several whose figures are pooled), an ego of
    ``vehicle``'s model (its fuel density turns SUMO's fuel mass into volume). With ``chord``
    (the highway: road distance -> chord-length spline parameter of the reference line,
    :meth:`~emato_sumo.world.geometry.ChordRoad.coordinate`) also the distance along that
    parameter and the mpg on it (the reference's ``traveled_s``; NaN without ``chord``).

    Per cycle segment: distance and fuel between its first and last recorded sample; the
    duration likewise; sums over segments. Jerk statistics pool all samples. With
    ``d_min_m`` (car following) also the time to open a start gap below it and the jerk
    statistics after it opened (NaN when a gap never opens). ``fuel_ke_ml``, ``mpg_ke``: the
    fuel at equal start and end speed; ``end_speed_mps``: the speed of the last sample.
    """
    fuel_density_gpl = vehicle.sumo.fuel_density_gpl
    distance = fuel = duration = sumo_g = speed_change = distance_chord = 0.0
    charged = rows["reference_fuel_rate_mlps"]
    reference_fuel = float(charged.sum() * dt_s) if charged.notna().any() else float("nan")
    open_s, opened_jerk = (0.0 if d_min_m is not None else float("nan")), []
    for _, segment in rows.groupby("cycle", sort=False):
        if d_min_m is not None:
            reached = np.flatnonzero(segment["gap_m"].to_numpy() >= d_min_m)
            if len(reached):
                open_s = max(open_s, float(segment["time_s"].iloc[reached[0]] - segment["time_s"].iloc[0]))
                opened_jerk.append(segment["jerk_mps3"].iloc[reached[0]:].dropna().to_numpy())
            else:
                open_s = float("nan")
        distance += float(segment["s_m"].iloc[-1] - segment["s_m"].iloc[0])
        if chord is not None:
            ends = chord(segment["s_m"].iloc[[0, -1]].to_numpy())
            distance_chord += float(ends[1] - ends[0])
        fuel += float(segment["fuel_ml"].iloc[-1] - segment["fuel_ml"].iloc[0])
        duration += float(segment["time_s"].iloc[-1] - segment["time_s"].iloc[0])
        sumo_g += float(sumo_fuel_used_g(segment["sumo_fuel_mgps"].to_numpy(), dt_s)[-1])  # every step
        speed_change += float(vehicle.speed_change_fuel_ml(segment["v_mps"].iloc[0], segment["v_mps"].iloc[-1]))
    jerk = rows["jerk_mps3"].dropna().to_numpy()
    opened = np.concatenate(opened_jerk) if opened_jerk and not np.isnan(open_s) else np.array([])
    opened_sq = float(np.mean(opened**2)) if len(opened) else float("nan")
    solve = rows["solve_ms"].dropna().to_numpy()
    sumo_ml = fuel_volume_ml(sumo_g, fuel_density_gpl)
    return {
        "duration_s": duration,
        "distance_m": distance,
        "fuel_ml": fuel,
        "mpg": mpg(distance, fuel),
        "fuel_ke_ml": fuel - speed_change,
        "mpg_ke": mpg(distance, fuel - speed_change),
        "distance_chord": distance_chord if chord is not None else float("nan"),
        "mpg_chord": mpg(distance_chord, fuel) if chord is not None else float("nan"),
        "reference_fuel_ml": reference_fuel,
        "reference_mpg_chord": mpg(distance_chord, reference_fuel) if chord is not None else float("nan"),
        "l_per_100km": l_per_100km(distance, fuel),
        "avg_speed_mps": distance / duration if duration > 0 else float("nan"),
        "end_speed_mps": float(rows["v_mps"].iloc[-1]),
        "mean_sq_jerk": float(np.mean(jerk**2)),
        "rms_jerk": float(np.sqrt(np.mean(jerk**2))),
        "mean_abs_jerk": float(np.mean(np.abs(jerk))),
        "gap_open_s": open_s,
        "mean_sq_jerk_opened": opened_sq,
        "rms_jerk_opened": float(np.sqrt(opened_sq)),
        "min_gap_m": float(rows["gap_m"].min()) if rows["gap_m"].notna().any() else float("nan"),
        "closest_approach_m": float(rows["closest_m"].min()) if rows["closest_m"].notna().any() else float("nan"),
        "overlap_steps": int(rows["overlap"].sum()),
        "plan_ms_median": float(rows["plan_ms"].median()) if rows["plan_ms"].notna().any() else float("nan"),
        "lane_changes": int(sum((segment["lane_index"].diff().fillna(0) != 0).sum() for _, segment in rows.groupby("cycle", sort=False))),
        "n_solves": int(len(solve)),
        "n_fallbacks": int(rows["fallback"].sum()),
        "own_plan_share": 1.0 - float(rows["fallback"].sum()) / len(jerk) if len(jerk) else float("nan"),
        "solve_ms_median": float(np.median(solve)) if len(solve) else float("nan"),
        "solve_ms_p95": float(np.percentile(solve, 95)) if len(solve) else float("nan"),
        "sumo_fuel_g": sumo_g,
        "sumo_fuel_ml": sumo_ml,
        "sumo_mpg": mpg(distance, sumo_ml),
        "fuel_density_gpl": fuel_density_gpl,
    }
