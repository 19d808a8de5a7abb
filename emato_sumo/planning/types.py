"""Plain data passed between the co-simulation and the planners."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Protocol

import numpy as np

SlopeLookup = Callable[[np.ndarray], np.ndarray]
"""Road slope [rad] at road distances ``s`` [m] (any array shape)."""


@dataclass(frozen=True)
class Horizon:
    """A planning horizon: ``n`` samples ``t_k = k dt_s``, ``k = 0 .. n-1`` (both ends
    included), so a plan spans ``(n - 1) dt_s`` seconds."""

    n: int
    dt_s: float

    def __post_init__(self) -> None:
        if self.n < 3 or not self.dt_s > 0:
            raise ValueError(f"a horizon needs at least 3 samples and a positive step, got n = {self.n}, dt = {self.dt_s}")

    @classmethod
    def spanning(cls, duration_s: float, dt_s: float) -> Horizon:
        """The horizon whose last sample is ``duration_s`` after the first (a multiple of ``dt_s``)."""
        return cls(int(round(duration_s / dt_s)) + 1, dt_s)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return (self.n - 1) * self.dt_s

    @property
    def times_s(self) -> np.ndarray:
        """The sample times ``k dt`` [s] (read-only, see :func:`sample_times`)."""
        return sample_times(self.n, self.dt_s)


@dataclass(frozen=True)
class EgoState:
    """Longitudinal state: position ``s_m`` [m], speed ``v_mps`` [m/s], acceleration ``a_mps2`` [m/s^2]."""

    s_m: float
    v_mps: float
    a_mps2: float


@dataclass(frozen=True)
class Prediction:
    """A predicted vehicle over the horizon: positions [m], speeds [m/s], accelerations [m/s^2].

    Sample ``k`` is at time ``k * dt`` after the current step.
    """

    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray


@lru_cache(maxsize=8)
def sample_times(n: int, dt_s: float) -> np.ndarray:
    """``k dt_s`` [s], ``k = 0 .. n-1`` (cached and read-only: the planners use the same grid every step)."""
    tau = np.arange(n) * dt_s
    tau.flags.writeable = False
    return tau


def constant_acceleration_prediction(s_m: float, v_mps: float, a_mps2: float, n: int, dt_s: float) -> Prediction:
    """Constant-acceleration projection over ``n`` samples, speed kept >= 0 (decision 7).

    Once the projected speed reaches zero the vehicle stays where it stopped.
    """
    tau = sample_times(n, dt_s)
    if a_mps2 < 0 and v_mps + a_mps2 * tau[-1] < 0:
        t_stop = v_mps / -a_mps2
        moving = tau < t_stop
        tau_eff = np.where(moving, tau, t_stop)
        s = s_m + v_mps * tau_eff + 0.5 * a_mps2 * tau_eff**2
        return Prediction(s, np.where(moving, v_mps + a_mps2 * tau, 0.0), np.where(moving, a_mps2, 0.0))
    return Prediction(s_m + v_mps * tau + 0.5 * a_mps2 * tau**2, v_mps + a_mps2 * tau, np.full(n, float(a_mps2)))


@dataclass(frozen=True)
class Plan:
    """A planned longitudinal trajectory on the grid ``t_k = k * dt_s`` (``k = 0 .. N-1``).

    ``status`` is the solver's return status (or the name of the fallback used);
    ``fallback`` is true when the plan did not come from a successful solve of the
    planner's own problem; ``solve_ms`` is the wall time [ms] of the solve: the NLP's, every
    solver tried included, for EMATO (not the instance built before it); the whole planning
    call for the planners without an NLP (NaN for the continuation of an earlier plan).
    """

    dt_s: float
    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    jerk_mps3: np.ndarray
    a_traction_mps2: np.ndarray
    a_brake_mps2: np.ndarray
    status: str = "ok"
    fallback: bool = False
    solve_ms: float = 0.0
    iterations: int = 0
    objective: float = float("nan")
    gap_slack_m: np.ndarray | None = field(default=None)

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.s_m)

    def with_status(self, **changes: object) -> "Plan":
        """A copy with some bookkeeping fields changed."""
        return replace(self, **changes)

    def tail(self, k: int) -> "Plan":
        """The plan from sample ``k`` on (a continuation: nothing was solved, ``solve_ms`` is NaN)."""
        slack = None if self.gap_slack_m is None else self.gap_slack_m[k:]
        return replace(
            self, s_m=self.s_m[k:], v_mps=self.v_mps[k:], a_mps2=self.a_mps2[k:], jerk_mps3=self.jerk_mps3[k:],
            a_traction_mps2=self.a_traction_mps2[k:], a_brake_mps2=self.a_brake_mps2[k:], gap_slack_m=slack,
            solve_ms=float("nan"), iterations=0,
        )


class LongitudinalPlanner(Protocol):
    """What a single-lane ego plans with (ACC and PnG planners): the plan from ``ego``
    given the predicted vehicle ahead (``None`` without one) and the road's slope."""

    def plan(self, ego: EgoState, leader: Prediction | None, slope: SlopeLookup) -> Plan:
        """The plan to execute from ``ego`` (its first step is executed)."""
        ...
