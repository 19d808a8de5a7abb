"""Cruise control and pulse-and-glide on a fixed distance (paper Sec. III-B, decision 12).

The distance is driven in segments of ``segment_m``; each segment is planned once from the
state reached at its start and executed without replanning.

* ``CC``: constant speed ``v_d``.
* ``Quintic-E`` ("Energy"): quintic candidates from ``(s0, v_d, 0)`` to ``(s0 + ds, v_d, 0)``
  with end times ``T`` spanning ``duration_factors * ds / v_d`` in steps of ``duration_step_s``,
  plus ``T = ds / v_d`` exactly; jerk-feasible ones (``|j| <= jerk_max``) compete on fuel.
* ``EMATO``: the PnG BVP on the CC reference: start ``s, v, a`` fixed, end ``s, v`` fixed, end
  acceleration free, its own jerk and acceleration bounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from emato_sumo.planning.emato import EmatoPlanner, SlopeLookup
from emato_sumo.planning.longitudinal import (
    bounded_rollout,
    fuel_ml,
    plan_from_motion,
    sample_polynomial,
)
from emato_sumo.planning.nlp import NlpInstance, Variant
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.types import EgoState, Plan
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.vehicles import VehicleModel


@dataclass(frozen=True)
class Segment:
    """One PnG segment: drive ``length_m`` at a desired speed ``v_desired_mps``."""

    length_m: float
    v_desired_mps: float

    @property
    def cruise_duration_s(self) -> float:
        """Time to drive the segment at the desired speed [s]."""
        return self.length_m / self.v_desired_mps


def _steps(duration_s: float, dt_s: float) -> int:
    """Steps of ``dt`` to cover ``duration_s`` (the reference samples up to the first t >= T)."""
    return int(np.ceil(duration_s / dt_s - 1e-9))


def cruise_plan(vehicle: VehicleModel, start: EgoState, segment: Segment, dt_s: float, slope: SlopeLookup) -> Plan:
    """The CC plan: the quintic to ``(s0 + ds, v_d, 0)`` in ``ds / v_d`` (constant speed from a cruise start)."""
    return quintic_candidates(vehicle, start, segment, np.array([segment.cruise_duration_s]), dt_s, slope)[0]


def quintic_candidates(
    vehicle: VehicleModel, start: EgoState, segment: Segment, durations_s: np.ndarray, dt_s: float, slope: SlopeLookup
) -> list[Plan]:
    """One quintic plan per end time, from ``start`` to ``(s0 + ds, v_d, 0)``, sampled up to ``T``."""
    plans = []
    for duration in durations_s:
        poly = quintic(start.s_m, start.v_mps, start.a_mps2, start.s_m + segment.length_m, segment.v_desired_mps, 0.0, duration)
        s, v, a, j = sample_polynomial(poly, _steps(duration, dt_s) + 1, dt_s)
        plans.append(plan_from_motion(vehicle, dt_s, s, v, a, j, slope(s), status=f"quintic T={duration:.2f} s"))
    return plans


def energy_quintic(
    vehicle: VehicleModel,
    start: EgoState,
    segment: Segment,
    dt_s: float,
    slope: SlopeLookup,
    duration_factors: tuple[float, float] = (0.9, 1.5),
    duration_step_s: float = 0.1,
    jerk_max: float | None = None,
) -> Plan:
    """The "Energy" quintic: the jerk-feasible candidate with the least fuel [mL] over its steps.

    Candidate end times: ``arange(f0 T_cc, f1 T_cc, step)`` plus ``T_cc`` itself. Raises
    ``ValueError`` when no candidate is jerk-feasible.
    """
    t_cc = segment.cruise_duration_s
    grid = np.arange(duration_factors[0] * t_cc, duration_factors[1] * t_cc - 1e-9, duration_step_s)
    durations = np.unique(np.round(np.append(grid, t_cc), 9))
    limit = vehicle.limits.jerk_max_mps3 if jerk_max is None else jerk_max
    feasible = [p for p in quintic_candidates(vehicle, start, segment, durations, dt_s, slope) if np.max(np.abs(p.jerk_mps3)) <= limit]
    if not feasible:
        raise ValueError(f"no jerk-feasible quintic candidate (|j| <= {limit:g} m/s^3) for this segment")
    fuel = [fuel_ml(vehicle, p, slope(p.s_m)) for p in feasible]
    return feasible[int(np.argmin(fuel))]


class EmatoPng:
    """The PnG BVP of one segment, built once per segment length (``n`` = steps + 1 samples)."""

    def __init__(
        self,
        vehicle: VehicleModel,
        segment: Segment,
        weights: ObjectiveWeights,
        dt_s: float = 0.1,
        solver: str = "sqp",
        jerk_max: float = 2.0,
        accel_bounds: tuple[float, float] = (-5.0, 5.0),
    ):
        self.vehicle, self.segment, self.weights, self.dt_s = vehicle, segment, weights, dt_s
        n = _steps(segment.cruise_duration_s, dt_s) + 1
        self.planner = EmatoPlanner(vehicle, Variant.PNG, n, dt_s, solver, jerk_max=jerk_max, accel_bounds=accel_bounds)

    def plan(self, start: EgoState, slope: SlopeLookup) -> Plan:
        """The segment's EMATO plan from ``start`` (the slope at the CC reference positions)."""
        reference = cruise_plan(self.vehicle, start, self.segment, self.dt_s, slope)
        n = self.planner.n
        inst = NlpInstance(
            start=start,
            slope_rad=slope(reference.s_m[:n]),
            weights=self.weights,
            end_s_m=start.s_m + self.segment.length_m,
            end_v_mps=self.segment.v_desired_mps,
        )
        self.planner.reset()  # segments are independent problems: each starts from the CC guess
        return self.planner.plan(inst, lambda: bounded_rollout(self.vehicle, start, reference.a_mps2[:n], inst.slope_rad, self.dt_s))


class SegmentedPlanner:
    """Plans once per segment and executes that plan step by step until the segment ends.

    ``plan_segment(start, slope)`` makes a segment's plan; :meth:`plan` returns the rest of
    the current plan each step (so the loop executes it like any other plan) and plans the
    next segment from the state reached once the current one is used up.
    """

    def __init__(self, plan_segment: Callable[[EgoState, SlopeLookup], Plan]):
        self.plan_segment = plan_segment
        self._plan: Plan | None = None
        self._k = 0

    def plan(self, ego: EgoState, leader: object, slope: SlopeLookup) -> Plan:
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
