"""What the reference's chord-length ``s`` costs a speed-tracking quintic, on an empty road and re-accounted in closed-loop runs.

The reference's Frenet ``s`` was the chord-length parameter ``t`` of its spline (docs/method.md
decision 5), so its QF-V, tracking 70 km/h "along s", drove the middle lane at a constant
``dt/dtime = 19.44`` per second: 0.605 to 1.381 m of road per unit of ``t`` over the run,
a physical speed of 11.8 to 26.9 m/s. This prints that motion's fuel (the reference's fuel
quirks, ``reference: {fuel_o4_v2, fuel_accounting}``) and mpg, on ``t`` (the reference's
distance) and on the road, against a steady 19.44 m/s over the same road: the part of the
reference's QF-V fuel that comes from its coordinate alone, and what a re-timing of that
path (EMATO-F, which does not track a speed) could at most win back without traffic.

It also prints the same motion's fuel as the reference ACCOUNTED it (docs/method.md section
3.4, decision 26): its quintics' fuel came from the speed and acceleration of their plane points by forward
differences, ``v = |dP|/dt``, ``a = dv/dt``, and its points from a table of the line every 0.1
of ``t``: the point of sample ``floor(t / 0.1)`` plus ``t - 0.1 floor(t / 0.1)`` METRES along
its heading (and ``d`` along its normal). Where a unit of ``t`` is not a metre the points jump
at every table sample, and the differences turn that into an acceleration that swings by
several m/s^2 from one step to the next, which the fuel model charges whenever it is positive.

``reference.plane_point_kinematics`` does the same in closed loop (the planners see those
kinematics, and every step records the reference's charge, ``reference_fuel_ml``); this
benchmark re-accounts runs made without it.

With results folders of highway runs (``--set reference.chord_coordinate=true``) it re-accounts
each run's recorded motion so: ``reference_mpg_chord`` is the mpg on ``t`` of the ego's
positions (projected onto ``t``, ``d``) through the table, with the reference's fuel quirks.

    python benchmarks/chord_rate.py [RESULTS ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from emato_sumo.metrics.records import mpg
from emato_sumo.planning.settings import FrenetReference
from emato_sumo.world import geometry, network, road, vehicles

DT_S = 0.1
RATE = 70.0 / 3.6  # units of t per second: the reference's v_d
START, TRAVELLED = 100.0, 2200.0  # the reference's run: from s = 100 for 2200 units of s


def accounted_fuel_ml(vehicle: vehicles.VehicleModel, x: np.ndarray, y: np.ndarray, slope_rad: np.ndarray | float) -> float:
    """Fuel [mL] of plane points ``x, y`` every ``DT_S`` by the reference's accounting: forward
    differences for speed and acceleration (the last repeated), each step at its first sample's rate."""
    v = np.hypot(np.diff(x), np.diff(y)) / DT_S
    a = np.diff(v) / DT_S
    a = np.append(a, a[-1:])
    return float(np.sum(vehicle.executed_fuel_rate(v, a, np.broadcast_to(slope_rad, x.shape)[:-1]) * DT_S))


def empty_road() -> None:
    """The middle lane at the constant chord rate, smooth and as the reference accounted it."""
    line = geometry.paper_highway_line()
    t = np.arange(START, START + TRAVELLED + 1e-9, RATE * DT_S)
    stretch = np.hypot(line.spline_x(t, 1), line.spline_y(t, 1))  # metres of road per unit of t
    v = stretch * RATE
    road_m = float(np.sum(0.5 * (v[1:] + v[:-1]) * DT_S))
    print(f"t from {START:g} to {t[-1]:g}: {stretch.min():.3f} to {stretch.max():.3f} m per unit, speed {v.min():.2f} to "
          f"{v.max():.2f} m/s, {road_m:.1f} m of road")
    chord = float(t[-1] - t[0])
    for name in ("truck", "sedan"):
        vehicle = FrenetReference(fuel_o4_v2=True, fuel_accounting=True).fuel_vehicle(vehicles.load(name))
        fuel = float(np.sum(vehicle.executed_fuel_rate(v[:-1], np.diff(v) / DT_S, 0.0) * DT_S))
        steady = float(vehicle.executed_fuel_rate(RATE, 0.0, 0.0)) * road_m / RATE
        table = accounted_fuel_ml(vehicle, *geometry.reference_points(line, t, 0.0), 0.0)
        print(f"{name}: at constant dt/dtime {fuel:.1f} mL, {mpg(chord, fuel):.2f} mpg on t ({mpg(road_m, fuel):.2f} on the road); "
              f"steady {RATE:.2f} m/s {steady:.1f} mL, {mpg(road_m, steady):.2f} mpg: {100 * (fuel / steady - 1):+.1f} % fuel; "
              f"as the reference accounted it {table:.1f} mL, {mpg(chord, table):.2f} mpg on t ({100 * (table / fuel - 1):+.1f} %)")


def reaccount(results: Path) -> None:
    """Each run's ego motion under ``results`` re-accounted through the reference's table."""
    import pandas as pd

    for summary_path in sorted(p for p in results.rglob("summary.csv") if p.with_name("timeseries.csv").is_file()):
        row = pd.read_csv(summary_path).iloc[0]
        ego = pd.read_csv(summary_path.with_name("timeseries.csv")).query("role == 'ego'")
        geo = network.road_geometry("three_lane", road.named(row["slope"]))
        chord = geometry.ChordRoad.of(geo)
        t, d = chord.global_to_frenet(ego["x_m"].to_numpy(), ego["y_m"].to_numpy())
        vehicle = FrenetReference(fuel_o4_v2=True, fuel_accounting=True).fuel_vehicle(vehicles.load(row["vehicle"]))
        fuel = accounted_fuel_ml(vehicle, *geometry.reference_points(chord.line, t, d), geo.profile.slope_rad(ego["s_m"].to_numpy()))
        print(f"{row['vehicle']},{row['slope']},{row['algorithm']},mpg_chord={row['mpg_chord']:.3f},"
              f"reference_mpg_chord={mpg(float(t[-1] - t[0]), fuel):.3f}")


if __name__ == "__main__":
    empty_road()
    for folder in sys.argv[1:]:
        reaccount(Path(folder))
