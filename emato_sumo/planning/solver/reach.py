"""Where the last sample of a plan can be at all: outer bounds of the reachable end state.

An EMATO problem whose end value must lie beyond what the vehicle can reach (a stopped
leader's ACC target closer than the ego's shortest stop: all of EMATO-B's fallbacks on
NYCC, truck, flat) is infeasible, and the solvers take long to find out: the SQP runs to
its iteration cap or fails its QPs twice (20-200 ms), IPOPT to its restoration phase's
verdict (``Infeasible_Problem_Detected``, 100-150 ms). These bounds, evaluated before any
solver runs (:meth:`~emato_sumo.planning.solver.nlp.NlpSolver.solve`), recognise such an
instance in microseconds.

The bounds relax the NLP's constraints (docs/method.md section 5), so they hold for every
feasible plan. Stage ``k``'s apparent acceleration lies in the vehicle's bounds and in
``[-b_max - a_r, u_max - a_r]``, with the resistance ``a_r`` at the stage's slope taken at its
least and largest value over the speed range (``k1 v^2`` is extreme at ``v_min`` or
``v_max``); it changes by at most ``j_max dt`` a step from the start acceleration (free in
EMATO-V); speed stays in ``[v_min, v_max]`` from sample 1 on. By induction over the
transitions (:func:`~emato_sumo.world.vehicles.transition`: ``v+ = v + a dt``,
``s+ = s + (v + v+) dt / 2``) every feasible plan has

    a_k >= g_k = max(low_k, g_(k-1) - j_max dt),   v_k >= w_k = max(v_min, w_(k-1) + g_(k-1) dt),
    s_k >= s_(k-1)^low + (w_(k-1) + w_k) dt / 2,

and likewise from above. With fixed (or bounded) end values the same recursions run
backward from the end window too (``a_k >= a_(k+1) - j_max dt``, ``v_k <= v_(k+1) - a_k^low dt``,
...), so an end that is reachable in ``s`` and in ``v`` separately but not together (a target
speed too high for the distance left) is found as well. Written with ``fmax``/``fmin`` on
CasADi symbols (the problem compiles them with its other functions).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from emato_sumo.world.vehicles import VehicleModel


def reach_excess(vehicle: VehicleModel, start: tuple[Any, Any, Any], slope_rad: Any, n: int, dt_s: float,
                 accel_bounds_mps2: tuple[float, float], jerk_max_mps3: float, ends: dict[str, tuple[Any, Any]],
                 margin: float, start_accel_free: bool = False) -> Any:
    """How far [m, m/s, m/s^2] the end windows ``ends`` (``{s, v, a: (low, high)}`` at the last
    of ``n`` samples of ``dt_s``, infinite where a side is free) lie beyond what can be
    reached from ``start`` = (s, v, a) at sample 0 over the slopes ``slope_rad[k]``, less
    ``margin`` plus 1e-5 of the values compared; > 0: no plan reaches them (see the module
    doc). ``start_accel_free``: the start acceleration is not fixed (EMATO-V)."""
    limits = vehicle.limits
    step = jerk_max_mps3 * dt_s
    low, high = [], []  # the acceleration bounds of each sample: forward from the start
    for k in range(n):
        slow, fast = (vehicle.resistance(v, slope_rad[k]) for v in limits.v_mps)
        a_low = ca.fmax(accel_bounds_mps2[0], -limits.a_brake_mps2[1] - ca.fmax(slow, fast))
        a_high = ca.fmin(accel_bounds_mps2[1], limits.a_traction_mps2[1] - ca.fmin(slow, fast))
        if k == 0 and not start_accel_free:
            a_low = a_high = start[2]
        elif k > 0:
            a_low, a_high = ca.fmax(a_low, low[-1] - step), ca.fmin(a_high, high[-1] + step)
        low.append(a_low)
        high.append(a_high)
    low[-1], high[-1] = ca.fmax(low[-1], ends["a"][0]), ca.fmin(high[-1], ends["a"][1])
    for k in range(n - 2, -1, -1):  # and backward from the end window
        low[k], high[k] = ca.fmax(low[k], low[k + 1] - step), ca.fmin(high[k], high[k + 1] + step)
    v_low, v_high = [start[1]], [start[1]]  # speed bounds: forward, then backward from the end window
    for k in range(1, n):
        v_low.append(ca.fmax(limits.v_mps[0], v_low[-1] + low[k - 1] * dt_s))
        v_high.append(ca.fmin(limits.v_mps[1], v_high[-1] + high[k - 1] * dt_s))
    v_low[-1], v_high[-1] = ca.fmax(v_low[-1], ends["v"][0]), ca.fmin(v_high[-1], ends["v"][1])
    for k in range(n - 2, -1, -1):
        v_low[k], v_high[k] = ca.fmax(v_low[k], v_low[k + 1] - high[k] * dt_s), ca.fmin(v_high[k], v_high[k + 1] - low[k] * dt_s)
    travel = lambda v: start[0] + 0.5 * dt_s * sum(v[k] + v[k + 1] for k in range(n - 1))  # noqa: E731 - s+ = s + (v + v+) dt / 2
    s_low, s_high = travel(v_low), travel(v_high)
    beyond = lambda above, below: above - below - margin - 1e-5 * ca.fmax(ca.fabs(above), ca.fabs(below))  # noqa: E731
    # inf - inf cannot arise: a free side is infinite only on the side it never is compared from
    gaps = [beyond(s_low, ends["s"][1]), beyond(ends["s"][0], s_high)]
    gaps += [beyond(v_low[k], v_high[k]) for k in range(n)] + [beyond(low[k], high[k]) for k in range(n)]
    return ca.mmax(ca.vertcat(*gaps))
