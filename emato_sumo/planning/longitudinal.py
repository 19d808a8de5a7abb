"""Longitudinal motion as plans: sampling polynomials, bookkeeping, bounds, fallbacks.

Everything here uses the one physics definition of :mod:`emato_sumo.world.vehicles`: the
resistance, the traction/brake split and the fuel model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emato_sumo.planning.polynomials import Polynomial
from emato_sumo.planning.types import EgoState, Plan, Prediction
from emato_sumo.world.vehicles import Limits, VehicleModel, transition

BOUND_TOLERANCE = 1e-6


def plan_from_motion(
    vehicle: VehicleModel,
    dt_s: float,
    s_m: np.ndarray,
    v_mps: np.ndarray,
    a_mps2: np.ndarray,
    jerk_mps3: np.ndarray,
    slope_rad: np.ndarray,
    **bookkeeping: object,
) -> Plan:
    """A :class:`Plan` from sampled motion; traction and brake follow from the force balance."""
    a_t, a_b, _ = vehicle.traction_brake(v_mps, a_mps2, slope_rad)
    return Plan(
        dt_s=dt_s,
        s_m=np.asarray(s_m, dtype=float),
        v_mps=np.asarray(v_mps, dtype=float),
        a_mps2=np.asarray(a_mps2, dtype=float),
        jerk_mps3=np.asarray(jerk_mps3, dtype=float),
        a_traction_mps2=np.asarray(a_t, dtype=float),
        a_brake_mps2=np.asarray(a_b, dtype=float),
        **bookkeeping,
    )


def sample_polynomial(poly: Polynomial, n: int, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, speed (clipped at 0 as the reference's ``Traj``), acceleration and jerk at ``k dt``."""
    s, v, a, j = poly.states_on_grid(n, dt_s)
    return s, np.maximum(v, 0.0), a, j


def fuel_ml(vehicle: VehicleModel, plan: Plan, slope_rad: np.ndarray, steps: int | None = None) -> float:
    """Fuel [mL] of executing the first ``steps`` steps of ``plan`` (all but the last sample by default).

    Decision 2: rate at the start of each step, ``a_t = max(0, a + a_r)``, idle clamp, Euler.
    """
    k = plan.n - 1 if steps is None else steps
    rate = vehicle.executed_fuel_rate(plan.v_mps[:k], plan.a_mps2[:k], np.asarray(slope_rad)[:k])
    return float(np.sum(rate) * plan.dt_s)


def planned_fuel_ml(vehicle: VehicleModel, plan: Plan, steps: int | None = None) -> float:
    """Fuel [mL] the plan's own model gives its first ``steps`` steps (all but the last sample
    by default): the raw polynomial at the planned speed and traction, at each step's start
    (what the NLP minimises, without the idle clamp). Equals :func:`fuel_ml` where neither
    the clamp binds nor traction and brake overlap."""
    k = plan.n - 1 if steps is None else steps
    return float(np.sum(vehicle.fuel_rate(plan.v_mps[:k], plan.a_traction_mps2[:k])) * plan.dt_s)


def limit_violation(plan: Plan, limits: Limits, accel_bounds_mps2: tuple[float, float] | None = None,
                    jerk_max_mps3: float | None = None) -> float:
    """Largest violation of the vehicle bounds by ``plan`` (0 when every bound holds);
    ``accel_bounds_mps2`` and ``jerk_max_mps3`` replace the vehicle's acceleration and jerk bounds."""
    a_low, a_high = accel_bounds_mps2 or limits.a_mps2
    j_max = limits.jerk_max_mps3 if jerk_max_mps3 is None else jerk_max_mps3
    parts = [
        limits.v_mps[0] - plan.v_mps, plan.v_mps - limits.v_mps[1],
        a_low - plan.a_mps2, plan.a_mps2 - a_high,
        limits.a_traction_mps2[0] - plan.a_traction_mps2, plan.a_traction_mps2 - limits.a_traction_mps2[1],
        limits.a_brake_mps2[0] - plan.a_brake_mps2, plan.a_brake_mps2 - limits.a_brake_mps2[1],
        np.abs(plan.jerk_mps3[:-1]) - j_max,
    ]
    return float(max(0.0, max(np.max(p) for p in parts)))


@dataclass(frozen=True)
class SafeFollowing:
    """Gipps' safe speed behind a predicted leader: the speed cap of the fallback plans.

    At sample ``k`` with the ego at ``s`` [m] and the leader predicted at ``s_l[k]``,
    ``v_l[k]``, the safe speed is the largest ``v`` with
    ``v tau + v^2 / (2 b) <= s_l[k] - s - standstill + v_l[k]^2 / (2 b)``: braking at ``b``
    [m/s^2] after a reaction time ``tau`` [s] stops the ego ``standstill_m`` (front to
    front) behind where the leader stops if it brakes at ``b`` too.
    """

    leader: Prediction
    standstill_m: float
    decel_mps2: float
    reaction_s: float

    @classmethod
    def for_vehicle(cls, vehicle: VehicleModel, leader: Prediction, standstill_m: float, dt_s: float) -> SafeFollowing:
        """Braking at the vehicle's strongest deceleration, reached at its jerk limit: the
        reaction time is one step plus the ramp ``b / j_max``."""
        b = -vehicle.limits.a_mps2[0]
        return cls(leader, standstill_m, b, dt_s + b / vehicle.limits.jerk_max_mps3)

    def speed_mps(self, k: np.ndarray | int, s_m: np.ndarray | float) -> np.ndarray | float:
        """Safe speed [m/s] at leader sample(s) ``k`` for ego position(s) ``s_m``."""
        b, tau = self.decel_mps2, self.reaction_s
        room = self.leader.s_m[k] - s_m - self.standstill_m + self.leader.v_mps[k] ** 2 / (2.0 * b)
        return b * (-tau + np.sqrt(tau * tau + 2.0 * np.maximum(room, 0.0) / b))

    def admits(self, plan: Plan) -> bool:
        """True when ``plan`` stays at or below the safe speed at every sample."""
        cap = self.speed_mps(np.arange(plan.n), plan.s_m)
        return bool(np.all(plan.v_mps <= cap + BOUND_TOLERANCE))


def bounded_rollout(
    vehicle: VehicleModel,
    start: EgoState,
    a_reference_mps2: np.ndarray,
    slope_rad: np.ndarray,
    dt_s: float,
    following: SafeFollowing | None = None,
    **bookkeeping: object,
) -> Plan:
    """Follow a reference acceleration (one value per sample) as closely as the bounds allow.

    Sample 0 keeps the start acceleration. Each further acceleration moves toward the
    reference by at most ``j_max dt`` (the vehicle's jerk bound) and stays inside the vehicle's
    apparent-acceleration bounds, the traction and brake bounds (through the resistance at the
    sample's speed and slope) and a speed envelope: the acceleration is small enough to be ramped to zero at the jerk
    limit before the speed leaves ``[v_min, v_max]`` (``|a| dt + a^2 / (2 j_max)`` within the
    speed margin). Where the jerk limit and a physical bound still conflict (a start that
    is already too fast or too slow), the physical bound wins. With ``following`` the speed
    one step later also stays at or below the safe speed behind the leader (braking as hard
    as the lower bounds and the jerk limit allow when it cannot; the reaction time of
    :meth:`SafeFollowing.for_vehicle` includes that ramp). This is the fallback when no solver result is
    usable.
    """
    limits = vehicle.limits
    a_low, a_high = limits.a_mps2
    j_max = limits.jerk_max_mps3
    v_min, v_max = limits.v_mps
    n = len(a_reference_mps2)
    s, v, a = np.empty(n), np.empty(n), np.empty(n)
    s[0], v[0], a[0] = start.s_m, start.v_mps, start.a_mps2
    for k in range(n - 1):
        s[k + 1], v_next, _ = transition(s[k], v[k], a[k], 0.0, dt_s)
        v[k + 1] = min(max(v_next, v_min), v_max)
        a_r = float(vehicle.resistance(v[k + 1], slope_rad[k + 1]))
        low = max(a_low, -limits.a_brake_mps2[1] - a_r, -_envelope(v[k + 1] - v_min, j_max, dt_s))
        high = min(a_high, limits.a_traction_mps2[1] - a_r, _envelope(v_max - v[k + 1], j_max, dt_s))
        if following is not None:
            cap = (following.speed_mps(k + 1, s[k + 1]) - v[k + 1]) / dt_s
            high = min(high, max(cap, low, a[k] - j_max * dt_s))
        smooth = min(max(a_reference_mps2[k + 1], a[k] - j_max * dt_s), a[k] + j_max * dt_s)
        a[k + 1] = min(max(smooth, low), high)
    jerk = np.append(np.diff(a) / dt_s, 0.0)
    return plan_from_motion(vehicle, dt_s, s, v, a, jerk, slope_rad, **bookkeeping)


def _envelope(margin_mps: float, jerk_max_mps3: float, dt_s: float) -> float:
    """Largest acceleration a >= 0 with ``a dt + a^2 / (2 j_max) <= margin``: enough room to
    ramp it to zero at the jerk limit within a speed margin [m/s]."""
    margin = max(margin_mps, 0.0)
    return jerk_max_mps3 * (-dt_s + float(np.sqrt(dt_s * dt_s + 2.0 * margin / jerk_max_mps3)))


def shifted(vehicle: VehicleModel, plan: Plan, slope_rad: np.ndarray, **bookkeeping: object) -> Plan:
    """``plan`` advanced by one step: its samples 1..N-1, then one more step holding the last
    acceleration as far as the bounds allow (``slope_rad`` is the slope at the new samples)."""
    last = EgoState(float(plan.s_m[-1]), float(plan.v_mps[-1]), float(plan.a_mps2[-1]))
    tail = bounded_rollout(vehicle, last, np.full(2, last.a_mps2), slope_rad[-2:], plan.dt_s)
    s = np.append(plan.s_m[1:], tail.s_m[1])
    v = np.append(plan.v_mps[1:], tail.v_mps[1])
    a = np.append(plan.a_mps2[1:], tail.a_mps2[1])
    jerk = np.append(np.diff(a) / plan.dt_s, 0.0)
    return plan_from_motion(vehicle, plan.dt_s, s, v, a, jerk, slope_rad, **bookkeeping)


def execute_first_step(state: EgoState, plan: Plan, a_applied_prev: float, jerk_max_mps3: float, dt_s: float) -> tuple[EgoState, float]:
    """Apply a plan's first step to the vehicle (decision 3).

    ``a_commanded = clip(A0, a_prev +- jerk_max_mps3 dt)`` (on the first step ``a_prev`` is the
    start acceleration), applied no stronger than stopping within the step (``a_applied =
    max(a_commanded, -v / dt)``, so ``v' >= 0`` and the position matches SUMO's ballistic
    update), then ``s' = s + v dt + a_applied dt^2 / 2``, ``v' = v + a_applied dt`` and the
    acceleration state ``a' = a_commanded + J0 dt`` (the plan's own jerk integration), but no
    stronger than stopping within the next step (``a' >= -v' / dt``: at a standstill ``a' >=
    0``). Returns the next state and the applied acceleration [m/s^2].

    Decision 34: at a stop, plans stand with ``A0`` a hair either side of zero (their speed
    ``1e-8`` m/s below zero, within the solver's tolerance). Were the stop's ``-A0`` passed on
    to ``a'`` (``a_applied + J0 dt``), the error would double at every such step and ratchet a
    standing ego forward, 2.3e-7 m past a stopped leader's end target in 80 steps on NYCC, where
    no plan reaches the target any more; a negative ``a'`` at a standstill makes every next plan
    infeasible (``V_1 = A_0 dt < 0``) by as little.
    """
    a_commanded = min(max(float(plan.a_mps2[0]), a_applied_prev - jerk_max_mps3 * dt_s), a_applied_prev + jerk_max_mps3 * dt_s)
    a_applied = max(a_commanded, -state.v_mps / dt_s)
    s_next, v_next, a_next = transition(state.s_m, state.v_mps, a_applied, float(plan.jerk_mps3[0]), dt_s)
    v_next = max(0.0, v_next)
    a_next -= a_applied - a_commanded  # exactly a_applied + J0 dt when the stop does not bind
    return EgoState(s_next, v_next, max(a_next, -v_next / dt_s)), a_applied
