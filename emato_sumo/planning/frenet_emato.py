"""EMATO on the highway (EMATO-FV/FM/FE, decision 15) and the per-step highway policy.

EMATO keeps the geometric path of the chosen quintic candidate and re-times it: the Frenet
BVP of :mod:`emato_sumo.planning.solver.nlp` plans the path length ``L(t)`` with the start and end
``(l, v, a)`` of the candidate fixed, over the candidate's slope. The re-timed motion is the
candidate evaluated at warped times ``tau(t)``, where ``l_c(tau) = L(t)``: positions stay on
the candidate's path (homotopic), and with ``r = dtau/dt = V / v_c(tau)`` and
``r' = (A - r^2 a_c(tau)) / v_c(tau)`` the Frenet rates are ``s' = s'_c r``,
``s'' = s''_c r^2 + s'_c r'`` (likewise ``d``), so the re-timed path speed equals ``V``.

The paper's safety remark, which the reference skipped: unless ``reference.unchecked_retiming``
(off by default; the paper's scenario files switch it on) the re-timed motion is checked
against the traffic predictions again, with the checks the candidates pass (the safety
radius and the body footprint at the same times; the path, hence its curvature, is the
candidate's, and the NLP keeps speed, acceleration and jerk within the vehicle's bounds),
and when a check or the solver fails the original quintic is executed instead and a
fallback is counted. The largest waypoint shift ``xi`` (distance between re-timed and
original positions at the same time) is recorded as a diagnostic only: the cheapest
feasible candidate usually sits on the safety boundary (clearance of centimetres), so a
``xi``-versus-clearance rule rejects nearly every plan near traffic although the re-timed
motion itself passes the checks (decision 15).

:class:`HighwayPolicy` is one ego's planner for the whole run: QF choice, optional EMATO
re-timing, and, when no candidate is feasible, the previous trajectory continued (the
reference replayed it too) while it keeps clear of the traffic as predicted now at least as
well as the least infeasible candidate, else that candidate.

Six ``reference:`` switches (:class:`~emato_sumo.planning.settings.FrenetReference`) act here:
``unchecked_retiming`` executes the re-timed motion without the check,
``replay_last_quintic`` replays the last feasible quintic candidate unchecked when none is
feasible, as the reference did, ``interpolated_retiming`` re-times as the reference did (see
:func:`retime`), and with ``plane_point_kinematics`` the NLP starts and ends at the
candidate's plane-point speed and acceleration, on its plane-point path length, and every
step reports the fuel the reference charged it (:attr:`HighwayStep.reference_fuel_rate_mlps`);
``unchecked_solves`` sends every failed solve to IPOPT (no reach check) and re-times and
executes IPOPT's last iterate as the reference did (status ``ipopt failed iterate: ...``),
the quintic only when that iterate is not finite; ``ipopt_solves`` solves every re-timing as
the reference did, by IPOPT with its options from the candidate's own motion (status
``emato: ipopt_defaults: ...``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from emato_sumo.planning.frenet import (
    FrenetChoice,
    FrenetState,
    FrenetTrajectory,
    QuinticFrenetPlanner,
    TrafficForecast,
    candidate_trajectory,
    forward_difference,
    path_speed,
)
from emato_sumo.planning.longitudinal import plan_from_motion
from emato_sumo.planning.polynomials import Polynomial
from emato_sumo.planning.solver.nlp import NlpInstance, NlpSolver, Variant, nlp_problem
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Plan
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.world.vehicles import VehicleModel

log = logging.getLogger(__name__)

_STOPPED_MPS = 1e-6


@dataclass(frozen=True)
class HighwayStep:
    """What one planning call decided: the trajectory to execute and its bookkeeping."""

    trajectory: FrenetTrajectory
    status: str
    fallback: bool
    solve_ms: float = float("nan")
    iterations: int = 0
    plan_ms: float = float("nan")  # time spent generating and checking the candidates [ms]
    xi_m: float = float("nan")
    # The reference's charge for the step [mL/s] (reference.plane_point_kinematics, else NaN): the
    # executed trajectory's first-sample rate, QF's f_r[0] or EMATO-F's fu[0] (the NLP's V[0], A[0]).
    reference_fuel_rate_mlps: float = float("nan")


def retime(choice: FrenetChoice, index: int, length_m: np.ndarray, speed_mps: np.ndarray, accel_mps2: np.ndarray,
           planner: QuinticFrenetPlanner) -> FrenetTrajectory:
    """Candidate ``index`` re-timed to the path length, speed and acceleration profile
    ``L(t), V(t), A(t)`` (on the candidate's time grid; ``L`` along the candidate's length as the
    planner reads it, :attr:`~emato_sumo.planning.frenet.Candidates.planned`), charged the
    planner's fuel rate on ``V, A`` over the candidate's slope (the reference's ``fu``). With
    ``reference.interpolated_retiming`` (decision 28 undone) the reference's way: ``s`` and ``d``
    the candidate's samples interpolated linearly in its length at ``L``, their rates central
    differences (``np.gradient``) of those."""
    cands = choice.candidates
    t, l_c = cands.t_s, cands.planned[2][index]
    speed, accel = np.asarray(speed_mps, dtype=float), np.asarray(accel_mps2, dtype=float)
    rate = planner.vehicle.executed_fuel_rate(speed, accel, cands.slope_rad[index])
    tau = np.interp(length_m, l_c, t)
    heading = np.interp(tau, t, np.unwrap(cands.heading_rad[index]))
    if planner.reference.interpolated_retiming:
        dt = float(t[1] - t[0])
        s, d = (np.interp(length_m, l_c, samples[index]) for samples in (cands.s[0], cands.d[0]))
        x, y, _ = planner.road.plane_frame(np.clip(s, 0.0, planner.road.length_m), d)
        s1, d1 = np.gradient(s, dt), np.gradient(d, dt)
        return FrenetTrajectory(t, s, s1, np.gradient(s1, dt), d, d1, np.gradient(d1, dt), x, y, heading, speed, accel, rate)
    s, s1, s2, _ = Polynomial(cands.s_poly.coefficients[index]).states(tau)
    d, d1, d2, _ = Polynomial(cands.d_poly.coefficients[index]).states(tau)
    on_road = np.clip(s, 0.0, planner.road.length_m)
    x, y, kappa = planner.road.plane_frame(on_road, d)
    v_c = path_speed(planner.slope(on_road), kappa, s1, d, d1, stretch=planner.road.stretch(on_road))
    a_c = np.interp(tau, t, cands.a_mps2[index])
    moving = v_c > _STOPPED_MPS
    safe_v = np.where(moving, v_c, 1.0)
    r = np.where(moving, speed_mps / safe_v, 1.0)
    r_dot = np.where(moving, (accel_mps2 - r**2 * a_c) / safe_v, 0.0)
    return FrenetTrajectory(t, s, s1 * r, s2 * r**2 + s1 * r_dot, d, d1 * r, d2 * r**2 + d1 * r_dot, x, y, heading, speed, accel, rate)


class EmatoFrenet:
    """The Frenet BVP of one ego: re-times chosen candidates (decision 15)."""

    def __init__(self, planner: QuinticFrenetPlanner, weights: ObjectiveWeights, solver: SolverSettings = SolverSettings(),
                 vehicle: VehicleModel | None = None, check_retimed: bool = True, execute_failed: bool = False,
                 solve_from_candidate: bool = False):
        """``vehicle``: the NLP's model when it is not the planner's (whose fuel model may carry
        the reference's quirks, :meth:`FrenetReference.fuel_vehicle`); ``check_retimed``: check
        the re-timed motion against the traffic (off: the reference's ``unchecked_retiming``);
        ``execute_failed``: re-time a failed solve's last iterate instead of falling back to the
        quintic (the reference's ``unchecked_solves``); ``solve_from_candidate``: every solve is
        the reference's IPOPT from the candidate's own motion (``reference.ipopt_solves``,
        :meth:`NlpSolver.solve_from`)."""
        self.planner = planner
        self.weights = weights
        self.check_retimed = check_retimed
        self.execute_failed = execute_failed
        self.solve_from_candidate = solve_from_candidate
        horizon = planner.horizon
        self.nlp = NlpSolver(nlp_problem(planner.vehicle if vehicle is None else vehicle, Variant.FRENET, horizon.n, horizon.dt_s, solver),
                             check_reach=not execute_failed)  # with execute_failed every failed solve goes to IPOPT, as the reference's

    def retime_choice(self, choice: FrenetChoice) -> HighwayStep:
        """Re-time the chosen candidate; the candidate itself (a fallback) when that is unsafe or fails."""
        cands, i = choice.candidates, choice.index
        quintic = candidate_trajectory(cands, i)
        # Path length counted from the ego's s, so last step's solution, shifted, starts where
        # this problem starts (to within the path's stretch against s) and warm-starts it well.
        origin = float(cands.s[0][i, 0])
        v, a, length = (values[i] for values in cands.planned)  # with reference.plane_point_kinematics the plane points'
        inst = NlpInstance(
            start=EgoState(origin, float(v[0]), float(a[0])), slope_rad=cands.slope_rad[i], weights=self.weights,
            end_s_m=origin + float(length[-1]), end_v_mps=float(v[-1]), end_a_mps2=float(a[-1]),
        )
        guess = self._candidate_motion(choice, origin) if self.solve_from_candidate else None
        plan, outcome, solve_ms = self.nlp.timed_solve(inst, guess)
        common = dict(solve_ms=solve_ms, iterations=outcome.iterations, plan_ms=choice.plan_ms)
        if plan is None and self.execute_failed:
            plan = self.nlp.failed_iterate(outcome, solve_ms)
        if plan is None:
            return HighwayStep(quintic, f"quintic: EMATO failed ({outcome.status})", True, **common)
        retimed = retime(choice, i, plan.s_m - origin, plan.v_mps, plan.a_mps2, self.planner)
        xi = float(np.hypot(retimed.x_m - quintic.x_m, retimed.y_m - quintic.y_m).max())
        if not self.check_retimed:
            return HighwayStep(retimed, f"emato: {plan.status} (unchecked)", False, xi_m=xi, **common)
        margin, footprint = self.planner.clearance(retimed, choice.traffic)
        reasons = []
        if margin < -1e-9:
            reasons.append(f"re-timed waypoints {-margin:.2f} m inside the safety distance")
        if not footprint:
            reasons.append("re-timed footprint overlap")
        if reasons:
            log.info("EMATO-F: executing the quintic: %s", "; ".join(reasons))
            return HighwayStep(quintic, "quintic: " + "; ".join(reasons), True, xi_m=xi, **common)
        return HighwayStep(retimed, f"emato: {plan.status}", False, xi_m=xi, **common)

    def _candidate_motion(self, choice: FrenetChoice, origin_m: float) -> Plan:
        """The chosen candidate's motion along its path as a plan of the NLP (the reference's
        guess: its path length from ``origin_m``, speed and acceleration as planned, the jerk
        by forward differences with the last repeated, traction and brake from the force
        balance on its slope)."""
        cands, i = choice.candidates, choice.index
        v, a, length = (values[i] for values in cands.planned)
        dt = self.planner.horizon.dt_s
        return plan_from_motion(self.nlp.problem.vehicle, dt, origin_m + length, v, a, forward_difference(a) / dt, cands.slope_rad[i],
                                status="candidate", fallback=False)


class HighwayPolicy:
    """One ego's highway planner: QF-V/M/E, optionally followed by EMATO re-timing."""

    def __init__(self, planner: QuinticFrenetPlanner, emato: EmatoFrenet | None = None, replay_last_quintic: bool = False):
        self.planner, self.emato = planner, emato
        self.replay_last_quintic = replay_last_quintic
        self.previous: FrenetTrajectory | None = None
        self.last_quintic: FrenetTrajectory | None = None  # the last chosen feasible candidate, as it was planned
        self.infeasible_steps = 0

    def plan(self, state: FrenetState, traffic: TrafficForecast) -> HighwayStep:
        """The trajectory to execute from ``state``; its sample 1 is the next state. With
        ``reference.plane_point_kinematics`` the step also reports the reference's charge."""
        step = self._plan(state, traffic)
        if self.planner.reference.plane_point_kinematics:
            return replace(step, reference_fuel_rate_mlps=float(step.trajectory.fuel_rate_mlps[0]))
        return step

    def _plan(self, state: FrenetState, traffic: TrafficForecast) -> HighwayStep:
        choice = self.planner.choose(state, traffic)
        if choice.index is None:
            self.infeasible_steps += 1
            trajectory, which = self._fallback(choice)
            self.previous = trajectory
            return HighwayStep(trajectory, f"no feasible candidate ({self.infeasible_steps} steps): {which}", True,
                               plan_ms=choice.plan_ms)
        self.infeasible_steps = 0
        self.last_quintic = candidate_trajectory(choice.candidates, choice.index)
        if self.emato is None:
            step = HighwayStep(self.last_quintic, f"{self.planner.cost}: ok", False, plan_ms=choice.plan_ms)
        else:
            step = self.emato.retime_choice(choice)
        self.previous = step.trajectory
        return step

    def _fallback(self, choice: FrenetChoice) -> tuple[FrenetTrajectory, str]:
        """The previous trajectory continued, when it still keeps clear of the traffic as now
        predicted at least as well as the least infeasible candidate; else that candidate. With
        ``replay_last_quintic``: the last feasible quintic from the sample after the one
        replayed last step (the reference's ``1 + invalid_count``), while it has one beyond it
        (then as above; the reference stopped with an error)."""
        if self.replay_last_quintic and self.last_quintic is not None and self.last_quintic.n > self.infeasible_steps + 1:
            return self.last_quintic.tail(self.infeasible_steps), "replayed quintic"
        cands = choice.candidates
        i = least_infeasible(choice)
        candidate = candidate_trajectory(cands, i)
        if self.previous is None or self.previous.n <= 2:
            return candidate, "least infeasible"
        tail = self.previous.tail(1)
        margin, footprint = self.planner.clearance(tail, choice.traffic.head(tail.n))
        candidate_footprint = bool(cands.checks["footprint"][i])
        if footprint and (not candidate_footprint or margin >= cands.clearance_m[i]):
            return tail, "previous trajectory"
        return candidate, "least infeasible"


def least_infeasible(choice: FrenetChoice) -> int:
    """The candidate to drive when none is feasible: drivable ones (jerk, curvature and bounds
    pass) first, among them those whose bodies keep clear of every vehicle (footprint), then
    the largest collision margin."""
    cands = choice.candidates
    drivable = np.ones(cands.size, dtype=bool)
    for name in ("jerk", "curvature", "bounds"):
        drivable &= cands.checks[name]
    order = np.lexsort((-cands.clearance_m, ~cands.checks["footprint"], ~drivable))
    return int(order[0])
