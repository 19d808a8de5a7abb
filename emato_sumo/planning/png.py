"""Cruise control and pulse-and-glide on a fixed distance (paper Sec. III-B, decision 12).

The distance is driven in segments of ``segment_m``; each segment is planned once from the
state reached at its start and executed without replanning. A segment planner is a callable
``(start, slope) -> Plan``; :class:`SegmentedPlanner` turns one into a longitudinal planner.

* ``CC``: constant speed ``v_d`` (:func:`cruise_plan`).
* ``Quintic-E`` ("Energy", :func:`energy_quintic`): quintic candidates from ``(s0, v_d, 0)``
  to ``(s0 + ds, v_d, 0)`` with end times ``T`` spanning ``duration_factors * ds / v_d`` in
  steps of ``duration_step_s``, plus ``T = ds / v_d`` exactly (``include_cruise_duration``); jerk-feasible ones
  (``|j|`` within the vehicle's jerk bound) compete on fuel.
* ``EMATO`` (:class:`EmatoPng`): the PnG BVP on the CC reference: start ``s, v, a`` fixed, end
  ``s, v`` fixed, end acceleration free, its own jerk and acceleration bounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import (
    bounded_rollout,
    fuel_ml,
    plan_from_motion,
    sample_polynomial,
)
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.settings import PngSettings
from emato_sumo.planning.solver.nlp import NlpInstance, Variant
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, Plan, Prediction, SlopeLookup
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.world.vehicles import VehicleModel

SegmentPlanner = Callable[[EgoState, SlopeLookup], Plan]


def _steps(duration_s: float, dt_s: float) -> int:
    """Steps of ``dt`` to cover ``duration_s`` (the reference samples up to the first t >= T)."""
    return int(np.ceil(duration_s / dt_s - 1e-9))


def segment_horizon(settings: PngSettings, dt_s: float) -> Horizon:
    """The horizon of one segment's plan: its cruise time, rounded up to whole steps."""
    return Horizon(_steps(settings.cruise_duration_s, dt_s) + 1, dt_s)


def quintic_candidates(vehicle: VehicleModel, settings: PngSettings, dt_s: float, start: EgoState, slope: SlopeLookup,
                       durations_s: np.ndarray) -> list[Plan]:
    """One quintic plan per end time, from ``start`` to ``(s0 + ds, v_d, 0)``, sampled up to ``T``."""
    plans = []
    for duration in durations_s:
        poly = quintic(start.s_m, start.v_mps, start.a_mps2, start.s_m + settings.segment_m, settings.v_desired_mps, 0.0, duration)
        s, v, a, j = sample_polynomial(poly, _steps(duration, dt_s) + 1, dt_s)
        plans.append(plan_from_motion(vehicle, dt_s, s, v, a, j, slope(s), status=f"quintic T={duration:.2f} s"))
    return plans


def cruise_plan(vehicle: VehicleModel, settings: PngSettings, dt_s: float, start: EgoState, slope: SlopeLookup) -> Plan:
    """The CC plan: the quintic to ``(s0 + ds, v_d, 0)`` in ``ds / v_d`` (constant speed from a cruise start)."""
    return quintic_candidates(vehicle, settings, dt_s, start, slope, np.array([settings.cruise_duration_s]))[0]


def energy_quintic(vehicle: VehicleModel, settings: PngSettings, dt_s: float, start: EgoState, slope: SlopeLookup) -> Plan:
    """The "Energy" quintic: the jerk-feasible candidate (within the vehicle's jerk bound) with
    the least fuel [mL] over its steps.

    Candidate end times: ``arange(f0 T_cc, f1 T_cc, step)`` plus, with
    ``include_cruise_duration``, ``T_cc`` itself. Raises
    ``ValueError`` when no candidate is jerk-feasible.
    """
    t_cc = settings.cruise_duration_s
    low, high = settings.duration_factors
    grid = np.arange(low * t_cc, high * t_cc - 1e-9, settings.duration_step_s)
    durations = np.unique(np.round(np.append(grid, t_cc) if settings.include_cruise_duration else grid, 9))
    limit = vehicle.limits.jerk_max_mps3
    candidates = quintic_candidates(vehicle, settings, dt_s, start, slope, durations)
    feasible = [p for p in candidates if np.max(np.abs(p.jerk_mps3)) <= limit]
    if not feasible:
        raise ValueError(f"no jerk-feasible quintic candidate (|j| <= {limit:g} m/s^3) for this segment")
    fuel = [fuel_ml(vehicle, p, slope(p.s_m)) for p in feasible]
    return feasible[int(np.argmin(fuel))]


class EmatoPng:
    """The PnG BVP of one segment (:func:`segment_horizon` samples), built once."""

    def __init__(self, vehicle: VehicleModel, settings: PngSettings, weights: ObjectiveWeights, dt_s: float,
                 solver: SolverSettings = SolverSettings()):
        self.vehicle, self.settings, self.weights, self.dt_s = vehicle, settings, weights, dt_s
        horizon = segment_horizon(settings, dt_s)
        self.emato = EmatoPlanner(vehicle, Variant.PNG, horizon.n, dt_s, solver, jerk_max_mps3=settings.emato_jerk_max_mps3,
                                  accel_bounds_mps2=settings.emato_accel_bounds_mps2)

    def plan_segment(self, start: EgoState, slope: SlopeLookup) -> Plan:
        """The segment's EMATO plan from ``start`` (the slope at the CC reference positions)."""
        reference = cruise_plan(self.vehicle, self.settings, self.dt_s, start, slope)
        n = self.emato.n
        inst = NlpInstance(
            start=start,
            slope_rad=slope(reference.s_m[:n]),
            weights=self.weights,
            end_s_m=start.s_m + self.settings.segment_m,
            end_v_mps=self.settings.v_desired_mps,
        )
        # Every segment is the same problem from a new start: it starts from the last segment's
        # solution moved to this start (the first from the start speed held).
        self.emato.restart()
        return self.emato.plan(inst, lambda: bounded_rollout(self.vehicle, start, reference.a_mps2[:n], inst.slope_rad, self.dt_s))


class SegmentedPlanner:
    """Plans once per segment and executes that plan step by step until the segment ends.

    ``plan_segment(start, slope)`` makes a segment's plan; :meth:`plan` returns the rest of
    the current plan each step (so the loop executes it like any other plan) and plans the
    next segment from the state reached once the current one is used up.
    """

    def __init__(self, plan_segment: SegmentPlanner):
        self.plan_segment = plan_segment
        self._plan: Plan | None = None
        self._k = 0

    def plan(self, ego: EgoState, leader: Prediction | None, slope: SlopeLookup) -> Plan:
        """This step's plan: a new segment plan at segment starts, else the continuation."""
        if self._plan is None or self._k >= self._plan.n - 1:
            start = time.perf_counter()
            planned = self.plan_segment(ego, slope)
            self._plan, self._k = planned.with_status(solve_ms=1e3 * (time.perf_counter() - start)), 0
            current = self._plan
        else:
            current = self._plan.tail(self._k)
        self._k += 1
        return current
