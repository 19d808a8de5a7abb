"""How much pulse and glide (PnG) can save against cruising, with a vehicle's fuel model.

Two figures per cruise speed ``v`` on a constant grade ``theta``, both at equal average speed
(the same distance in the same time) and against the executed cruise rate ``r_cc(v)``
(decision 2 at ``a = 0``):

**The continuous-time bound** (exact, for any speed profile). The executed rate is never
below the linear extension of the polynomial, ``f(v) + c(v) a``, where ``f(v) = o(v) +
c(v) a_r(v, theta)`` is the raw cruise rate and ``c(v) = c0 + c1 v + c2 v^2 > 0`` the
traction coefficient: the idle clamp ``max(idle, .)``, the fuel cut ``max(0, .)`` and
``a_t = max(0, a + a_r)`` only add. Over a motion that ends at its start speed (a periodic
cycle), ``int c(v) a dt = int c(v) dv = 0``, so the fuel is at least ``int f(v(t)) dt``, and
by Jensen's inequality at least ``T f_env(v)``, with ``f_env`` the lower convex envelope of
``f`` over the vehicle's speed bounds. The saving ``1 - f_env(v) / r_cc(v)`` is therefore
the most any speed profile can save: zero wherever ``f`` is convex (for the paper's truck
at every speed), so PnG pays off only where the cruise rate bends down.

**The best periodic cycle in the discrete accounting.** The fuel as the co-simulation counts
it (the executed rate at the start of each ``dt`` step, forward Euler) over one periodic
cycle of period ``P`` with average speed ``v``, minimised by IPOPT under the vehicle's
bounds and a jerk bound, the best over a set of periods. The Euler sum adds what the
continuous bound rules out: ``sum_k c(v_k) (v_(k+1) - v_k) = -sum_k int_(v_k)^(v_(k+1))
(c(u) - c(v_k)) du``, negative for an increasing ``c`` (an accelerating step is charged at
its start speed), a credit of about ``c'(v) dt sum a^2 dt / 2`` that vanishes with ``dt``.
The difference between the two figures is this artefact of the time step. The cycle
optimum is local (the problem is not convex; each period starts from a sine of 0.5 m/s:
from cruising, a stationary point, IPOPT stays there), so it is a lower bound of what the
discrete accounting allows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from emato_sumo.core.io import atomic_path
from emato_sumo.world.vehicles import VehicleModel, transition

DEFAULT_PERIODS_S = (2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0)
ENVELOPE_STEP_MPS = 0.01
START_AMPLITUDE_MPS = 0.5
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-10, "ipopt.max_iter": 3000}


@dataclass(frozen=True)
class PngPotential:
    """Savings against cruising at the speeds ``v_mps`` [m/s] (percent of the cruise fuel)."""

    vehicle: str
    slope_rad: float
    dt_s: float
    jerk_max_mps3: float
    v_mps: np.ndarray
    cruise_mlps: np.ndarray  # executed cruise rate [mL/s]
    bound_pct: np.ndarray  # continuous-time bound, any speed profile
    cycle_pct: np.ndarray  # best periodic cycle found in the discrete accounting
    cycle_period_s: np.ndarray  # its period [s]

    def table(self) -> str:
        """The figures as a text table."""
        lines = [f"PnG potential of {self.vehicle} on a {100 * np.tan(self.slope_rad):g} % grade "
                 f"(dt {self.dt_s:g} s, jerk bound {self.jerk_max_mps3:g} m/s^3)",
                 "  v m/s  cruise mL/s  cruise mL/km  bound %  best cycle %  period s"]
        for row in zip(self.v_mps, self.cruise_mlps, self.bound_pct, self.cycle_pct, self.cycle_period_s, strict=True):
            v, rate, bound, cycle, period = row
            lines.append(f"{v:7.2f}  {rate:11.4f}  {1000 * rate / v:12.2f}  {bound:7.3f}  {cycle:12.3f}  {period:8.1f}")
        return "\n".join(lines)


def cruise_rate(vehicle: VehicleModel, v_mps: np.ndarray, slope_rad: float) -> np.ndarray:
    """The executed fuel rate [mL/s] of cruising at ``v_mps`` (decision 2 at ``a = 0``)."""
    return np.asarray(vehicle.executed_fuel_rate(np.asarray(v_mps, dtype=float), 0.0, slope_rad), dtype=float)


def lower_convex_envelope(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The lower convex envelope of the points ``(x, y)`` (``x`` increasing), at ``x``."""
    hull: list[int] = []
    for i in range(len(x)):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (y[b] - y[a]) * (x[i] - x[a]) >= (y[i] - y[a]) * (x[b] - x[a]):  # b is on or above the chord a-i
                hull.pop()
            else:
                break
        hull.append(i)
    return np.interp(x, x[hull], y[hull])


def continuous_bound_pct(vehicle: VehicleModel, v_mps: np.ndarray, slope_rad: float) -> np.ndarray:
    """Largest saving [%] of any motion at average speed ``v_mps`` against cruising (module doc)."""
    low, high = vehicle.limits.v_mps
    grid = np.linspace(low, high, int(round((high - low) / ENVELOPE_STEP_MPS)) + 1)
    linear = np.asarray(vehicle.fuel_rate(grid, vehicle.resistance(grid, slope_rad)), dtype=float)
    envelope = np.interp(v_mps, grid, lower_convex_envelope(grid, linear))
    return 100.0 * np.maximum(0.0, 1.0 - envelope / cruise_rate(vehicle, v_mps, slope_rad))


class PeriodicCycle:
    """The least fuel [mL] of one periodic cycle of ``steps`` steps of ``dt_s`` at average speed ``p``.

    Per step ``k``: speed ``v``, acceleration ``a`` (held over the step), traction ``u`` and
    rate ``r`` with ``v_(k+1) = v_k + a_k dt`` and ``a`` changing by at most ``jerk_max dt``
    (both cyclic), ``sum (v dt + a dt^2 / 2) = p steps dt``, the vehicle's speed,
    acceleration, traction and brake bounds, and the executed rate written smoothly:
    ``u >= max(0, a + a_r)``, ``r >= max(idle, f(v, u))`` (idle clamp) or ``r >= max(0,
    f(v, a + a_r))`` (fuel cut); minimise ``sum r dt``.
    """

    def __init__(self, vehicle: VehicleModel, steps: int, dt_s: float, jerk_max_mps3: float, slope_rad: float):
        self.vehicle, self.steps, self.dt_s, self.slope_rad = vehicle, steps, dt_s, slope_rad
        limits, fuel = vehicle.limits, vehicle.fuel
        v, a, u, r = (ca.SX.sym(name, steps) for name in "vaur")
        mean_speed = ca.SX.sym("v_mean")
        demand = a + vehicle.resistance(v, slope_rad)
        nxt = list(range(1, steps)) + [0]
        advance, v_next, _ = transition(0.0, v, a, 0.0, dt_s)  # the step's distance and end speed
        rows = [v[nxt] - v_next, a[nxt] - a, ca.sum1(advance) - mean_speed * steps * dt_s, demand, u - demand]
        low = [np.zeros(steps), np.full(steps, -jerk_max_mps3 * dt_s), np.zeros(1), np.full(steps, -limits.a_brake_mps2[1]),
               np.zeros(steps)]
        high = [np.zeros(steps), np.full(steps, jerk_max_mps3 * dt_s), np.zeros(1), np.full(steps, limits.a_traction_mps2[1]),
                np.full(steps, np.inf)]
        if fuel.braking == "fuel_cut":
            rows.append(r - vehicle.fuel_rate(v, demand))
        else:
            rows.append(r - vehicle.fuel_rate(v, u))
        low.append(np.zeros(steps))
        high.append(np.full(steps, np.inf))
        floor = 0.0 if fuel.braking == "fuel_cut" else fuel.idle_mlps
        self._lbx = np.concatenate([np.full(steps, limits.v_mps[0]), np.full(steps, limits.a_mps2[0]), np.zeros(steps), np.full(steps, floor)])
        self._ubx = np.concatenate([np.full(steps, limits.v_mps[1]), np.full(steps, limits.a_mps2[1]),
                                    np.full(steps, limits.a_traction_mps2[1]), np.full(steps, np.inf)])
        self._lbg, self._ubg = np.concatenate(low), np.concatenate(high)
        nlp = {"x": ca.vertcat(v, a, u, r), "p": mean_speed, "f": ca.sum1(r) * dt_s, "g": ca.vertcat(*rows)}
        self._solver = ca.nlpsol("png_cycle", "ipopt", nlp, IPOPT_OPTIONS)

    def _guess(self, mean_speed: float, amplitude: float) -> np.ndarray:
        k = np.arange(self.steps)
        omega = 2.0 * np.pi / (self.steps * self.dt_s)
        v = mean_speed + amplitude * np.sin(omega * k * self.dt_s)
        a = np.roll(v, -1) - v
        a /= self.dt_s
        u, _, _ = self.vehicle.traction_brake(v, a, self.slope_rad)
        r = np.asarray(self.vehicle.executed_fuel_rate(v, a, self.slope_rad), dtype=float)
        return np.concatenate([v, a, u, r])

    def fuel_ml(self, mean_speed: float) -> float:
        """The least cycle fuel found [mL] (from a sine), NaN when IPOPT fails."""
        result = self._solver(x0=self._guess(mean_speed, START_AMPLITUDE_MPS), p=mean_speed, lbx=self._lbx, ubx=self._ubx,
                              lbg=self._lbg, ubg=self._ubg)
        return float(result["f"]) if self._solver.stats()["success"] else float("nan")


def png_potential(vehicle: VehicleModel, v_mps: np.ndarray, slope_rad: float = 0.0, dt_s: float = 0.1,
                  jerk_max_mps3: float | None = None, periods_s: tuple[float, ...] = DEFAULT_PERIODS_S) -> PngPotential:
    """Both figures of the module doc at the speeds ``v_mps`` [m/s]; the jerk bound defaults
    to the vehicle's."""
    v_mps = np.asarray(v_mps, dtype=float)
    jerk = vehicle.limits.jerk_max_mps3 if jerk_max_mps3 is None else jerk_max_mps3
    cruise = cruise_rate(vehicle, v_mps, slope_rad)
    cycle_pct = np.zeros(len(v_mps))
    cycle_period = np.full(len(v_mps), np.nan)
    for period in periods_s:
        steps = int(round(period / dt_s))
        cycle = PeriodicCycle(vehicle, steps, dt_s, jerk, slope_rad)
        for i, speed in enumerate(v_mps):
            saving = 100.0 * (1.0 - cycle.fuel_ml(float(speed)) / (cruise[i] * steps * dt_s))
            if saving > cycle_pct[i]:  # NaN (a failed solve) never is
                cycle_pct[i], cycle_period[i] = saving, period
    return PngPotential(vehicle.name, slope_rad, dt_s, jerk, v_mps, cruise, continuous_bound_pct(vehicle, v_mps, slope_rad),
                        cycle_pct, cycle_period)


def plot_potential(path: Path, potential: PngPotential) -> Path:
    """Both savings against cruise speed, and the cruise fuel per distance (PNG). Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, bottom) = plt.subplots(2, 1, figsize=(6.0, 5.6), sharex=True, constrained_layout=True)
    top.plot(potential.v_mps, potential.bound_pct, "k-", label="bound, continuous time (any profile)")
    top.plot(potential.v_mps, potential.cycle_pct, "o--", label=f"best periodic cycle, accounting at dt = {potential.dt_s:g} s")
    top.set_ylabel("saving vs cruising [%]")
    top.set_title(f"PnG potential: {potential.vehicle}, grade {100 * np.tan(potential.slope_rad):g} %")
    top.legend(fontsize=8)
    top.grid(alpha=0.3)
    bottom.plot(potential.v_mps, 1000.0 * potential.cruise_mlps / potential.v_mps, "b-")
    bottom.set_xlabel("cruise speed [m/s]")
    bottom.set_ylabel("cruise fuel [mL/km]")
    bottom.grid(alpha=0.3)
    with atomic_path(path) as scratch:
        figure.savefig(scratch, dpi=120, format="png")
    plt.close(figure)
    return path
