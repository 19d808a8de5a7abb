"""What the reference's chord-length ``s`` costs a speed-tracking quintic, on an empty road.

The reference's Frenet ``s`` was the chord-length parameter ``t`` of its spline (docs/method.md
decision 5), so its QF-V, tracking 70 km/h "along s", drove the middle lane at a constant
``dt/dtime = 19.44`` per second: 0.605 to 1.381 m of road per unit of ``t`` over the run,
a physical speed of 11.8 to 26.9 m/s. This prints that motion's fuel (the reference's fuel
quirks, ``reference: {fuel_o4_v2, fuel_accounting}``) and mpg, on ``t`` (the reference's
distance) and on the road, against a steady 19.44 m/s over the same road: the part of the
reference's QF-V fuel that comes from its coordinate alone, and what a re-timing of that
path (EMATO-F, which does not track a speed) could at most win back without traffic.

    python benchmarks/chord_rate.py
"""

from __future__ import annotations

import numpy as np

from emato_sumo.metrics.records import mpg
from emato_sumo.planning.settings import FrenetReference
from emato_sumo.world import geometry, vehicles

DT_S = 0.1
RATE = 70.0 / 3.6  # units of t per second: the reference's v_d
START, TRAVELLED = 100.0, 2200.0  # the reference's run: from s = 100 for 2200 units of s


def main() -> None:
    line = geometry.paper_highway_line()
    t = np.arange(START, START + TRAVELLED + 1e-9, RATE * DT_S)
    stretch = np.hypot(line.spline_x(t, 1), line.spline_y(t, 1))  # metres of road per unit of t
    v = stretch * RATE
    road_m = float(np.sum(0.5 * (v[1:] + v[:-1]) * DT_S))
    print(f"t from {START:g} to {t[-1]:g}: {stretch.min():.3f} to {stretch.max():.3f} m per unit, speed {v.min():.2f} to "
          f"{v.max():.2f} m/s, {road_m:.1f} m of road")
    for name in ("truck", "sedan"):
        vehicle = FrenetReference(fuel_o4_v2=True, fuel_accounting=True).fuel_vehicle(vehicles.load(name))
        fuel = float(np.sum(vehicle.executed_fuel_rate(v[:-1], np.diff(v) / DT_S, 0.0) * DT_S))
        steady = float(vehicle.executed_fuel_rate(RATE, 0.0, 0.0)) * road_m / RATE
        print(f"{name}: at constant dt/dtime {fuel:.1f} mL, {mpg(float(t[-1] - t[0]), fuel):.2f} mpg on t ({mpg(road_m, fuel):.2f} on the road); "
              f"steady {RATE:.2f} m/s {steady:.1f} mL, {mpg(road_m, steady):.2f} mpg: {100 * (fuel / steady - 1):+.1f} % fuel")


if __name__ == "__main__":
    main()
