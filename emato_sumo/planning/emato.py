"""EMATO planning with a guaranteed plan: solve the NLP, fall back when it fails.

Decision 10: every solver status is checked; when no solver returns a feasible optimum the
planner uses the previous plan shifted by one step, or (with no previous plan) a
bound-respecting roll-out of a reference trajectory, and counts a fallback. A previous plan
is shifted for at most half a horizon of consecutive failures; after that the shifted plan
would be mostly extrapolation, and the reference roll-out (which keeps steering toward the
current target) takes over.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from emato_sumo.planning.longitudinal import shifted
from emato_sumo.planning.solver.nlp import NlpInstance, NlpSolver, Variant, nlp_problem
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Plan
from emato_sumo.world.vehicles import VehicleModel

log = logging.getLogger(__name__)


def predicted_positions(previous: Plan | None, state: EgoState, n: int, dt_s: float) -> np.ndarray:
    """Where the ego will be at the next ``n`` samples: the previous plan shifted by one
    sample (its last position repeated), or the current speed held when there is none."""
    if previous is not None and previous.n == n:
        return np.concatenate((previous.s_m[1:], previous.s_m[-1:]))
    return state.s_m + max(state.v_mps, 0.0) * np.arange(n) * dt_s


class EmatoPlanner:
    """One ego's EMATO planner: its solver state (:attr:`nlp`) on the shared problem of this
    vehicle, variant, horizon ``n`` samples of ``dt_s``, bounds and solver settings, and the
    fallback chain. ``accel_bounds_mps2`` and ``jerk_max_mps3`` replace the vehicle's bounds;
    ``elastic_end`` false makes EMATO-B/-R's end targets hard bounds (:func:`nlp_problem`)."""

    def __init__(self, vehicle: VehicleModel, variant: Variant, n: int, dt_s: float, settings: SolverSettings = SolverSettings(), *,
                 accel_bounds_mps2: tuple[float, float] | None = None, jerk_max_mps3: float | None = None, elastic_end: bool = True):
        self.vehicle = vehicle
        self.nlp = NlpSolver(nlp_problem(vehicle, variant, n, dt_s, settings, accel_bounds_mps2, jerk_max_mps3, elastic_end))
        self.previous: Plan | None = None
        self._consecutive_fallbacks = 0

    @property
    def n(self) -> int:
        """Samples per plan."""
        return self.nlp.n

    def reset(self) -> None:
        """Forget the previous plan and the solver's warm start."""
        self.previous = None
        self._consecutive_fallbacks = 0
        self.nlp.reset()

    def restart(self) -> None:
        """Forget the previous plan; the next solve restarts the same problem from a new
        start, warm from the last solution (:meth:`NlpSolver.restart`)."""
        self.previous = None
        self._consecutive_fallbacks = 0
        self.nlp.restart()

    def plan(self, inst: NlpInstance, reference: Callable[[], Plan], admits: Callable[[Plan], bool] | None = None) -> Plan:
        """Solve ``inst``; on failure return the shifted previous plan (when ``admits``, if
        given, accepts it) or ``reference()``."""
        plan, outcome, elapsed_ms = self.nlp.timed_solve(inst)
        if plan is None:
            self._consecutive_fallbacks += 1
            reason = f"fallback after {outcome.status}"
            plan = None
            if self.previous is not None and self._consecutive_fallbacks <= self.n // 2:
                plan = shifted(self.vehicle, self.previous, inst.slope_rad, status=f"{reason}: previous plan shifted", fallback=True, solve_ms=elapsed_ms)
                if admits is not None and not admits(plan):
                    plan = None
            if plan is None:
                plan = reference().with_status(status=f"{reason}: reference", fallback=True, solve_ms=elapsed_ms)
            log.info("%s: %s", self.nlp.variant.value, plan.status)
            self.nlp.warm_from(inst, plan)
        else:
            self._consecutive_fallbacks = 0
        self.previous = plan
        return plan
