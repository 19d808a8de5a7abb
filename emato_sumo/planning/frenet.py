"""The Frenet quintic planner of the highway study: candidates, feasibility, costs (QF-V/M/E).

docs/method.md section 6.4 and decision 14, in the road's Frenet ``s`` (the true arc length, 3-D
distance along the reference line; on a :class:`~emato_sumo.world.geometry.ChordRoad` the
reference's spline parameter, whose road metres per unit :func:`path_speed` scales by) and the
lateral offset ``d`` [m, positive left]. Every candidate is
a pair of quintics over the horizon ``T`` (5 s, 51 samples of 0.1 s): ``s(t)`` from the ego's
``(s, s', s'')`` to ``(s_end, v_end, 0)`` and ``d(t)`` from ``(d, d', d'')`` to ``(d_end, 0, 0)``.

* **Speed-keeping set**, always: ``d_end`` in ``lateral_offsets_m`` x ``s_end = s +
  longitudinal offsets`` (20, 25, ... < ``v_d T + 50`` m), ``v_end = v_d``.
* **ACC set**, when a leader exists (same lane band, ahead): ``s_end`` from
  ``s_L(T) - d_min - T_h v_L - 5`` in 1 m steps up to ``s_L(T) - d_min``, ``v_end = v_L``,
  ``d_end = d_L``; with ``acc_min_gap_m`` set (project addition, default 5 m) also in 5 m
  steps on to a bumper gap of ``acc_min_gap_m``: the reference's set alone offers no way
  to slow down behind a leader that is already closer than ``d_min`` (after a lane change
  into a slower lane), and the run then has no feasible candidate for seconds.

Each candidate's physical path follows from the road: the point ``P(s, d)`` (front bumper),
the path speed ``v = |dP/dt| = sqrt((c s')^2 + d'^2)`` with ``c^2 = cos^2(theta)(1 - kappa
d)^2 + sin^2(theta)`` (reference-line curvature ``kappa``, slope ``theta``), the path
acceleration (its time derivative, second-order differences), the path length ``l`` (its
trapezoidal integral) and the path curvature from the plane polyline. Fuel is the shared
vehicle model on that speed and acceleration.

Feasibility (a candidate is kept when all hold):

* **collision**: at every sample the distance between the ego's centre and every predicted
  vehicle's centre (same times) is at least ``safety_radius_m`` (the paper's circle test;
  a vehicle already inside the radius must not come closer than it is now);
* **footprint** (project addition): at no sample do the two bodies come closer than
  ``min_gap_m`` bumper to bumper while their lateral offsets overlap (half widths summed) -
  the circle test alone lets a long truck overlap a car in the same lane, which SUMO counts
  as a collision;
* **curvature**: ``|kappa_path| <= max_curvature_per_m``;
* **jerk**: ``max_t (s'''^2 + d'''^2) <= 2 jerk_max^2``; optionally (the reference's hidden
  rule) ``sum_t (s'''^2 + d'''^2) < jerk_sum_limit``;
* **vehicle bounds** (project addition, so every plan is drivable and EMATO can re-time it):
  ``s' >= 0``, path speed within the vehicle's speed bounds, path acceleration within its
  acceleration bounds.

Costs: ``r_v = sum_t (s' - v_d)^2``, ``r_jerk = sum_t (s'''^2 + d'''^2)``, ``r_fe`` = fuel
over the horizon per metre of ``s`` [mL/m]. QF-V: ``r_v``; QF-M: ``0.001 r_jerk + r_v +
100 r_fe``; QF-E: ``r_fe``. The winner is the feasible argmin (first on ties).

The ``reference:`` switches (:class:`~emato_sumo.planning.settings.FrenetReference`) give back
the reference's tests (``circle_only``: the safety circle alone, no footprint, bounds or
"no closer" rule; ``point_vehicles``: between front bumpers, the ego's length 0 in them), its fuel sum (``fuel_accounting``: every sample's rate times ``dt``) and
its kinematics (``plane_point_kinematics``: path speed, acceleration, length and curvature,
hence the fuel rate and the costs, by forward differences of the reference's plane points,
:func:`plane_point_kinematics`; the motion executed stays the candidate's own).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from emato_sumo.planning.polynomials import Polynomial, quintic
from emato_sumo.planning.settings import FrenetReference, FrenetSettings
from emato_sumo.planning.types import Horizon, SlopeLookup, sample_times
from emato_sumo.world.geometry import (
    RoadGeometry,
    body_centre,
    offset_point,
    reference_points,
)
from emato_sumo.world.vehicles import Grade, VehicleModel, grade_of

COSTS = ("QF-V", "QF-M", "QF-E")
ACC_CANDIDATE_SPAN_M = 5.0  # the ACC set starts this far before its nominal target
ACC_CANDIDATE_STEP_M = 1.0
ACC_CLOSE_STEP_M = 5.0
LEADER_LATERAL_WINDOW_M = 2.0  # a leader is within this lateral distance of the ego
LEADER_MIN_AHEAD_M = 5.0
# How much closer than now a vehicle inside the safety radius may come: steering away turns the
# body, and its centre (behind the front bumper the plan controls) first swings a few mm the other way.
CLOSER_TOLERANCE_M = 0.05
FOOTPRINT_REACH_FACTOR = 1.2  # the footprint test looks at pairs closer than this times their reach
PREFILTER_MARGIN = 1e-9  # relative slack of the motion pre-test (GridQuintics.motion_plausible)
CLEARANCE_BATCH = 8  # candidates tested against the traffic first when choosing (see check)


@dataclass(frozen=True)
class FrenetState:
    """The ego's Frenet state (front bumper): ``s`` [m], ``s'`` [m/s], ``s''`` [m/s^2], ``d`` [m], ``d'``, ``d''``."""

    s_m: float
    s_dot_mps: float
    s_ddot_mps2: float
    d_m: float
    d_dot_mps: float = 0.0
    d_ddot_mps2: float = 0.0


@dataclass(frozen=True)
class TrafficForecast:
    """Predicted surrounding vehicles: centres ``s_m``, ``d_m`` of shape (vehicles, samples)
    and their plane positions ``x_m``, ``y_m`` (the same shape, see :meth:`on_road`), their
    ``length_m``, ``width_m`` and speed ``v_mps`` along ``s`` (vehicles,)."""

    ids: tuple[str, ...]
    s_m: np.ndarray
    d_m: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    v_mps: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray

    @classmethod
    def on_road(cls, ids: tuple[str, ...], s_m: np.ndarray, d_m: np.ndarray, length_m: np.ndarray, width_m: np.ndarray,
                v_mps: np.ndarray, road: RoadGeometry) -> TrafficForecast:
        """The forecast of centres ``(s_m, d_m)`` on ``road``, their plane positions from the
        road's interpolated frame (:meth:`RoadGeometry.plane_frame`, computed once here)."""
        x, y, _ = road.plane_frame(np.clip(s_m, 0.0, road.length_m), d_m)
        return cls(tuple(ids), s_m, d_m, length_m, width_m, v_mps, x, y)

    @property
    def size(self) -> int:
        """Number of vehicles."""
        return len(self.ids)

    def head(self, samples: int) -> TrafficForecast:
        """The forecast's first ``samples`` samples."""
        return TrafficForecast(self.ids, self.s_m[:, :samples], self.d_m[:, :samples], self.length_m, self.width_m, self.v_mps,
                               self.x_m[:, :samples], self.y_m[:, :samples])

    def subset(self, keep: np.ndarray) -> TrafficForecast:
        """The vehicles where ``keep`` is true (or those ``keep`` indexes, in its order)."""
        return TrafficForecast(tuple(np.asarray(self.ids, dtype=object)[keep]), self.s_m[keep], self.d_m[keep],
                               self.length_m[keep], self.width_m[keep], self.v_mps[keep], self.x_m[keep], self.y_m[keep])


def cumulative_trapezoid(rate: np.ndarray, dt_s: float) -> np.ndarray:
    """Integral from 0 of ``rate`` sampled every ``dt_s`` along the last axis (trapezoidal rule)."""
    steps = 0.5 * (rate[..., 1:] + rate[..., :-1]) * dt_s
    return np.concatenate([np.zeros(rate.shape[:-1] + (1,)), np.cumsum(steps, axis=-1)], axis=-1)


@functools.lru_cache(maxsize=8)
def _coarse_to_fine(n: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The once-a-second times of :func:`lane_keeping_forecast`'s path-speed factor over ``n``
    samples of ``dt_s`` and the (n, coarse) matrix interpolating them linearly onto the samples
    (cached: the same horizon every step; read-only)."""
    horizon = (n - 1) * dt_s
    coarse = np.linspace(0.0, horizon, max(2, int(np.ceil(horizon)) + 1))
    tau = sample_times(n, dt_s)
    to_fine = np.stack([np.interp(tau, coarse, unit) for unit in np.eye(len(coarse))], axis=1)
    for array in (coarse, to_fine):
        array.flags.writeable = False
    return coarse, to_fine


def lane_keeping_forecast(ids: tuple[str, ...], s_m: np.ndarray, d_m: np.ndarray, speed_mps: np.ndarray,
                          length_m: np.ndarray, width_m: np.ndarray, road: RoadGeometry, slope: SlopeLookup, n: int,
                          dt_s: float, constant_rate: bool = False) -> TrafficForecast:
    """Vehicles at centres ``(s_m, d_m)`` keeping their lateral offset at constant PATH speed
    ``speed_mps`` (what SUMO reports), ``n`` samples of ``dt_s``; with ``constant_rate`` (the
    reference's traffic, ``reference.chord_coordinate``) at the constant ``s'`` of that speed
    where they are now.

    Off the reference line a constant path speed is not a constant ``s'``: ``s' = v / c(s, d)``
    with the factor ``c`` of :func:`lane_speed_factor` (up to 5 % on the highway's tightest
    curve at 4 m offset). ``s(t)`` integrates ``v / c`` by the trapezoidal rule, ``c`` sampled
    once a second along the constant-``s'`` first guess.
    """
    s0, d, v = (np.asarray(a, dtype=float).reshape(-1) for a in (s_m, d_m, speed_mps))
    if constant_rate:
        rate = np.repeat((v / lane_speed_factor(road, slope, np.clip(s0, 0.0, road.length_m), d))[:, None], n, axis=1)
    else:
        coarse, to_fine = _coarse_to_fine(n, float(dt_s))
        guess = np.clip(s0[:, None] + v[:, None] * coarse[None, :], 0.0, road.length_m)
        rate = v[:, None] / (lane_speed_factor(road, slope, guess, d[:, None]) @ to_fine.T)
    s = s0[:, None] + cumulative_trapezoid(rate, dt_s)
    return TrafficForecast.on_road(ids, s, np.repeat(d[:, None], n, axis=1), np.asarray(length_m, dtype=float).reshape(-1),
                                   np.asarray(width_m, dtype=float).reshape(-1), rate[:, 0], road)


def longitudinal_offsets_m(settings: FrenetSettings, horizon: Horizon) -> np.ndarray:
    """End-position offsets of the speed-keeping set: ``first, first + step, ... < v_d T + extra``."""
    reach = settings.v_desired_mps * horizon.duration_s + settings.longitudinal_extra_m
    return np.arange(settings.longitudinal_first_m, reach, settings.longitudinal_step_m)


@dataclass
class Candidates:
    """A batch of candidates, arrays of shape (candidates, samples) unless stated otherwise."""

    t_s: np.ndarray  # (samples,)
    s_poly: Polynomial
    d_poly: Polynomial
    is_acc: np.ndarray  # (candidates,) bool: from the ACC set
    s: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # s, s', s'', s'''
    d: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # d, d', d'', d'''
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_per_m: np.ndarray
    slope_rad: np.ndarray
    v_mps: np.ndarray  # path speed
    a_mps2: np.ndarray  # path acceleration
    l_m: np.ndarray  # path length from the start
    fuel_rate_mlps: np.ndarray
    costs: dict[str, np.ndarray] = field(default_factory=dict)  # (candidates,): QF-V, QF-M, QF-E
    checks: dict[str, np.ndarray] = field(default_factory=dict)  # (candidates,) bool, True = passes
    clearance_m: np.ndarray | None = None  # (candidates,) collision margin to traffic [m], see clearance_to_traffic
    plane: PlanePointKinematics | None = None  # the reference's kinematics (reference.plane_point_kinematics), else None

    @property
    def size(self) -> int:
        """Number of candidates."""
        return len(self.is_acc)

    @property
    def planned(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path speed, acceleration and length as the planner reads them for EMATO-F's boundary
        and path length: the reference's plane-point ones when :attr:`plane` is set, else the
        motion's (``v_mps``, ``a_mps2``, ``l_m``; the bounds check always reads these: they are
        this project's test that the motion executed is drivable)."""
        if self.plane is None:
            return self.v_mps, self.a_mps2, self.l_m
        return self.plane.v_mps, self.plane.a_mps2, self.plane.l_m

    @property
    def feasible(self) -> np.ndarray:
        """(candidates,) bool: passes every check."""
        ok = np.ones(self.size, dtype=bool)
        for passed in self.checks.values():
            ok &= passed
        return ok


@dataclass(frozen=True)
class PlanePointKinematics:
    """Path speed [m/s], acceleration [m/s^2] and length [m] of candidates (rows) by the
    reference's forward differences of its plane points (:func:`plane_point_kinematics`)."""

    v_mps: np.ndarray
    a_mps2: np.ndarray
    l_m: np.ndarray


def forward_difference(values: np.ndarray) -> np.ndarray:
    """Forward differences along the last axis, the last one repeated (same shape)."""
    step = np.diff(values, axis=-1)
    return np.concatenate([step, step[..., -1:]], axis=-1)


def plane_point_kinematics(x: np.ndarray, y: np.ndarray, dt_s: float) -> tuple[PlanePointKinematics, np.ndarray]:
    """The reference's path quantities of plane polylines ``x, y`` [m] (rows, samples every
    ``dt_s``; METHOD.md section 4.5, ``FrenetTraj.setup``): ``dx, dy`` forward differences (the
    last repeated), ``dl = |(dx, dy)|``, ``v = dl / dt``, ``a`` the forward differences of
    ``v`` over ``dt`` (the last repeated), ``l = [0, cumsum(dl)[:-1]]``, and the curvature
    ``diff(yaw) / dl`` (``yaw = atan2(dy, dx)``, wrapped; the last repeated) [1/m]."""
    dx, dy = forward_difference(x), forward_difference(y)
    dl = np.hypot(dx, dy)
    v = dl / dt_s
    l_m = np.concatenate([np.zeros(dl.shape[:-1] + (1,)), np.cumsum(dl, axis=-1)[..., :-1]], axis=-1)
    curvature = _turning(np.arctan2(dy, dx), dl)
    curvature = np.concatenate([curvature, curvature[..., -1:]], axis=-1)
    return PlanePointKinematics(v, forward_difference(v) / dt_s, l_m), curvature


def path_speed(slope_rad: np.ndarray, reference_curvature_per_m: np.ndarray, s_dot: np.ndarray, d: np.ndarray,
               d_dot: np.ndarray, grade: Grade | None = None, stretch: np.ndarray | float = 1.0) -> np.ndarray:
    """Path speed [m/s] of Frenet motion ``(s', d, d')`` where the road has slope ``theta`` and
    its reference line curvature ``kappa``: ``sqrt((c sigma s')^2 + d'^2)``,
    ``c^2 = cos^2(theta) (1 - kappa d)^2 + sin^2(theta)``, with ``sigma`` the road distance
    per unit of ``s`` (:meth:`RoadGeometry.stretch`: 1, or ``ds/dt`` in the chord coordinate);
    ``grade``: ``cos(theta), sin(theta)`` when the caller has them
    (:func:`~emato_sumo.world.vehicles.grade_of`)."""
    cos_theta, sin_theta = grade_of(slope_rad) if grade is None else grade
    c2 = (cos_theta * (1.0 - reference_curvature_per_m * d)) ** 2 + sin_theta**2
    return np.sqrt(c2 * (stretch * s_dot) ** 2 + d_dot**2)


def lane_speed_factor(road: RoadGeometry, slope: SlopeLookup, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Path speed [m/s] per unit of ``s'`` of a vehicle keeping its lateral offset ``d`` at ``s``
    (:func:`path_speed` with ``s' = 1``, ``d' = 0``)."""
    _, _, kappa = road.plane_frame(s, d)
    return path_speed(slope(s), kappa, 1.0, d, 0.0, stretch=road.stretch(s))


def _turning(heading_rad: np.ndarray, step_m: np.ndarray) -> np.ndarray:
    """Curvature [1/m] between consecutive headings (rows): the change of heading, wrapped to
    [-pi, pi], over the length of the step before it (one fewer along the last axis)."""
    turn = np.diff(heading_rad, axis=-1)
    turn -= (2.0 * np.pi) * np.round(turn / (2.0 * np.pi))
    return turn / np.maximum(step_m[..., :-1], 1e-9)


def _plane_heading_curvature(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading [rad] and curvature [1/m] of plane polylines (rows), by forward differences."""
    dx, dy = np.diff(x, axis=-1), np.diff(y, axis=-1)
    heading = np.arctan2(dy, dx)
    curvature = _turning(heading, np.hypot(dx, dy))
    heading = np.concatenate([heading, heading[..., -1:]], axis=-1)
    curvature = np.concatenate([curvature, curvature[..., -1:], curvature[..., -1:]], axis=-1)
    return heading, curvature


@dataclass(frozen=True)
class EndGrid:
    """Candidate end states: every end position ``s_m`` [m] (reached at speed ``v_mps``, same
    length) with every end offset ``d_m`` [m]; the candidates are ordered position-major."""

    s_m: np.ndarray
    v_mps: np.ndarray
    d_m: np.ndarray
    acc: bool  # from the ACC set


def end_grids(state: FrenetState, settings: FrenetSettings, horizon: Horizon, leader: TrafficForecast | None) -> tuple[EndGrid, ...]:
    """The end states of every candidate: the speed-keeping grid, then the ACC set behind ``leader``."""
    offsets = longitudinal_offsets_m(settings, horizon)
    grids = [EndGrid(state.s_m + offsets, np.full(offsets.shape, settings.v_desired_mps), np.asarray(settings.lateral_offsets_m, dtype=float), False)]
    if leader is not None and leader.size:
        s_l, d_l, v_l = float(leader.s_m[0, -1]), float(leader.d_m[0, -1]), float(leader.v_mps[0])
        nominal = s_l - settings.acc_d_min_m - settings.acc_time_headway_s * v_l
        acc_s = np.arange(nominal - ACC_CANDIDATE_SPAN_M, s_l - settings.acc_d_min_m, ACC_CANDIDATE_STEP_M)
        if settings.acc_min_gap_m is not None:  # closer following, for when the gap is already short
            closest = s_l - 0.5 * float(leader.length_m[0]) - settings.acc_min_gap_m
            acc_s = np.concatenate([acc_s, np.arange(s_l - settings.acc_d_min_m, closest, ACC_CLOSE_STEP_M)])
        grids.append(EndGrid(acc_s, np.full(acc_s.shape, v_l), np.array([d_l]), True))
    return tuple(grids)


@dataclass(frozen=True)
class GridQuintics:
    """The quintics of an :class:`EndGrid`'s candidates: one ``s(t)`` per end position and one
    ``d(t)`` per end offset, with their states (value and first three derivatives) on the
    horizon's samples, arrays of shape (4, positions, samples) and (4, offsets, samples).
    Candidate ``i`` of the grid pairs position ``i // offsets`` with offset ``i % offsets``."""

    grid: EndGrid
    s_poly: Polynomial
    d_poly: Polynomial
    s: np.ndarray
    d: np.ndarray

    @property
    def size(self) -> int:
        """Number of candidates."""
        return len(self.grid.s_m) * len(self.grid.d_m)

    def motion_plausible(self, settings: FrenetSettings, vehicle: VehicleModel) -> np.ndarray:
        """(candidates,) bool: may pass :func:`check`'s jerk, jerk-sum and ``s' >= 0`` tests
        (the same sums, with a relative margin so that rounding never drops one that passes)."""
        jerk2 = self.s[3][:, None, :] ** 2 + self.d[3][None, :, :] ** 2  # (positions, offsets, samples)
        tests = motion_tests(jerk2, self.s[1].min(axis=-1)[:, None], settings, vehicle, PREFILTER_MARGIN)
        return functools.reduce(np.logical_and, tests.values()).ravel()

    def rows(self, keep: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """The candidates where ``keep`` is true (all for ``None``), one row each: ``s`` and ``d``
        coefficients, whether from the ACC set, the ``s`` and the ``d`` states (4, rows, samples)
        and the index of the end position (rows of one position are adjacent)."""
        n_d = len(self.grid.d_m)
        index = np.arange(self.size) if keep is None else np.flatnonzero(keep)
        i_s, i_d = index // n_d, index % n_d
        return (self.s_poly.coefficients[i_s], self.d_poly.coefficients[i_d], np.full(len(index), self.grid.acc),
                self.s[:, i_s], self.d[:, i_d], i_s)


def candidate_quintics(state: FrenetState, settings: FrenetSettings, horizon: Horizon, leader: TrafficForecast | None) -> tuple[GridQuintics, ...]:
    """The quintics of every candidate from ``state``, per end grid (:func:`end_grids`): every
    grid's ``s(t)`` and ``d(t)`` solved and sampled together."""
    grids = end_grids(state, settings, horizon, leader)
    n_s, n_d = sum(len(g.s_m) for g in grids), sum(len(g.d_m) for g in grids)
    start = np.repeat([(state.s_m, state.s_dot_mps, state.s_ddot_mps2), (state.d_m, state.d_dot_mps, state.d_ddot_mps2)],
                      (n_s, n_d), axis=0).T  # (x, x', x'') of every s row, then of every d row
    end_x = np.concatenate([g.s_m for g in grids] + [g.d_m for g in grids])
    end_v = np.concatenate([g.v_mps for g in grids] + [np.zeros(n_d)])
    poly = quintic(*start, end_x, end_v, 0.0, horizon.duration_s)
    states = np.stack(poly.states_on_grid(horizon.n, horizon.dt_s))  # (4, rows, samples)
    quintics, s_row, d_row = [], 0, n_s
    for grid in grids:
        s_rows, d_rows = slice(s_row, s_row + len(grid.s_m)), slice(d_row, d_row + len(grid.d_m))
        quintics.append(GridQuintics(grid, Polynomial(poly.coefficients[s_rows]), Polynomial(poly.coefficients[d_rows]),
                                     states[:, s_rows], states[:, d_rows]))
        s_row, d_row = s_rows.stop, d_rows.stop
    return tuple(quintics)


def evaluate_paths(quintics: tuple[GridQuintics, ...], keep: np.ndarray | None, horizon: Horizon, road: RoadGeometry,
                   slope: SlopeLookup, vehicle: VehicleModel, plane_points: bool = False) -> Candidates:
    """The candidates where ``keep`` (over all grids' candidates, in order) is true, or all of
    them, with their path, kinematics and fuel (no checks yet). ``plane_points``
    (``reference.plane_point_kinematics``, ``road`` a :class:`~emato_sumo.world.geometry.ChordRoad`):
    the curvature, the fuel rate and :attr:`Candidates.plane` from the reference's plane points
    (:func:`~emato_sumo.world.geometry.reference_points`) at the candidates' ``(t, d)``."""
    bounds = np.cumsum([0] + [q.size for q in quintics])
    parts = [q.rows(None if keep is None else keep[lo:hi]) for q, lo, hi in zip(quintics, bounds[:-1], bounds[1:], strict=True)]
    first_position = np.cumsum([0] + [len(q.grid.s_m) for q in quintics])
    parts = [(*part[:-1], part[-1] + first) for part, first in zip(parts, first_position, strict=False)]
    s_coefficients, d_coefficients, is_acc, s_states, d_states, position = (np.concatenate(group, axis=-2 if group[0].ndim == 3 else 0)
                                                                            for group in zip(*parts, strict=True))
    s_states, d_states = tuple(s_states), tuple(d_states)
    dt = horizon.dt_s
    # What depends on s alone (the reference line's frame, the slope, its cosine and sine) once
    # per end position, shared by the rows of its offsets.
    new = np.ones(len(position), dtype=bool)
    new[1:] = position[1:] != position[:-1]
    of_row = np.cumsum(new) - 1
    s_road_once = np.clip(s_states[0][new], 0.0, road.length_m)
    theta_once = slope(s_road_once)
    theta = theta_once[of_row]
    grade = tuple(term[of_row] for term in grade_of(theta_once))
    x, y, kappa = offset_point(tuple(term[of_row] for term in road.reference_frame(s_road_once)), d_states[0])
    heading, curvature = _plane_heading_curvature(x, y)
    stretch = np.broadcast_to(road.stretch(s_road_once), s_road_once.shape)[of_row]
    v = path_speed(theta, kappa, s_states[1], d_states[0], d_states[1], grade, stretch)
    a = np.gradient(v, dt, axis=1, edge_order=2)
    l_m = cumulative_trapezoid(v, dt)
    plane = None
    if plane_points:
        plane, curvature = plane_point_kinematics(*reference_points(road.line, np.clip(s_states[0], 0.0, road.length_m), d_states[0]), dt)
    charged = (v, a) if plane is None else (plane.v_mps, plane.a_mps2)
    rate = vehicle.executed_fuel_rate(*charged, theta, grade)
    return Candidates(horizon.times_s, Polynomial(s_coefficients), Polynomial(d_coefficients), is_acc, s_states, d_states, x, y,
                      heading, curvature, theta, v, a, l_m, rate, plane=plane)


def cared_traffic(state: FrenetState, traffic: TrafficForecast, settings: FrenetSettings) -> TrafficForecast:
    """The vehicles within ``look_behind_m`` behind and ``look_ahead_m`` ahead of the ego now."""
    ahead = traffic.s_m[:, 0] - state.s_m
    return traffic.subset((ahead > -settings.look_behind_m) & (ahead < settings.look_ahead_m))


def leading_vehicle(state: FrenetState, traffic: TrafficForecast, ego_length_m: float) -> TrafficForecast | None:
    """The closest vehicle ahead whose lateral offset is within 2 m of the ego's (the ACC leader)."""
    ahead = traffic.s_m[:, 0] - (state.s_m - 0.5 * ego_length_m)
    lateral = np.abs(traffic.d_m[:, 0] - state.d_m)
    candidates = np.flatnonzero((lateral < LEADER_LATERAL_WINDOW_M) & (ahead > LEADER_MIN_AHEAD_M))
    if not len(candidates):
        return None
    closest = candidates[np.argmin(ahead[candidates])]
    keep = np.zeros(traffic.size, dtype=bool)
    keep[closest] = True
    return traffic.subset(keep)


def clearance_to_traffic(x: np.ndarray, y: np.ndarray, heading: np.ndarray, s: np.ndarray, d: np.ndarray,
                         traffic: TrafficForecast, ego_length_m: float, ego_width_m: float,
                         settings: FrenetSettings, circle_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Collision and footprint tests of trajectories (rows) against ``traffic`` at the same times.

    ``x, y, heading`` are the ego's front-bumper path, ``s, d`` its Frenet front position,
    all of shape (trajectories, samples); sample 0 is the present (each row's body centre there
    from its own initial heading).
    Returns per trajectory the collision margin [m] (``inf`` without traffic) and whether
    the footprint test passes. The margin is the smallest centre distance to a vehicle minus
    the distance required from it: the safety radius, or, for a vehicle already closer than
    that now, its present distance (the ego may not get any closer; without this rule one
    vehicle inside the radius would make every candidate infeasible). ``circle_only`` (the
    reference's test): the safety radius from every vehicle, and no footprint test.
    """
    rows = x.shape[0]
    if traffic.size == 0:
        return np.full(rows, np.inf), np.ones(rows, dtype=bool)
    cx, cy = body_centre(x, y, heading, ego_length_m)
    dx = cx[:, None, :] - traffic.x_m[None, :, :]
    dy = cy[:, None, :] - traffic.y_m[None, :, :]
    present = np.hypot(dx[:, :, 0], dy[:, :, 0])  # (trajectories, vehicles)
    dx *= dx
    dy *= dy
    dx += dy
    closest = np.sqrt(dx.min(axis=2))  # (trajectories, vehicles)
    required = settings.safety_radius_m if circle_only else np.minimum(settings.safety_radius_m, present - CLOSER_TOLERANCE_M)
    margin = (closest - required).min(axis=1)
    if circle_only:
        return margin, np.ones(rows, dtype=bool)
    # Footprint, only for the pairs whose centres come near enough for the bodies to touch
    # (plane distance >= the Frenet separation shrunk by at most (1 - kappa |d|) on this road).
    length_sum = 0.5 * (ego_length_m + traffic.length_m) + settings.min_gap_m
    width_sum = 0.5 * (ego_width_m + traffic.width_m)
    row, vehicle = np.nonzero(closest < FOOTPRINT_REACH_FACTOR * np.hypot(length_sum, width_sum)[None, :])
    lateral_overlap = np.abs(d[row] - traffic.d_m[vehicle]) < width_sum[vehicle, None]
    too_close = np.abs(s[row] - 0.5 * ego_length_m - traffic.s_m[vehicle]) < length_sum[vehicle, None]
    footprint = np.ones(rows, dtype=bool)
    footprint[row[(lateral_overlap & too_close).any(axis=1)]] = False
    return margin, footprint


def motion_tests(jerk2: np.ndarray, s_dot_min_mps: np.ndarray, settings: FrenetSettings, vehicle: VehicleModel,
                 margin: float = 0.0) -> dict[str, np.ndarray]:
    """The tests of a candidate's motion alone, from its squared jerks (s and d jerk squared
    and summed, shape (..., samples) [m^2/s^6]) and its smallest ``s'`` [m/s]: ``jerk`` (the
    largest within twice the vehicle's squared bound), ``jerk_sum`` (their sum below
    ``jerk_sum_limit``, when set) and ``forward`` (``s' >= 0``), each relaxed by the relative
    ``margin`` (the pre-test's, :meth:`GridQuintics.motion_plausible`)."""
    tests = {"jerk": jerk2.max(axis=-1) <= 2.0 * vehicle.limits.jerk_max_mps3**2 * (1.0 + margin)}
    if settings.jerk_sum_limit is not None:
        tests["jerk_sum"] = jerk2.sum(axis=-1) < settings.jerk_sum_limit * (1.0 + margin)
    tests["forward"] = s_dot_min_mps >= -margin
    return tests


def check(cands: Candidates, traffic: TrafficForecast, settings: FrenetSettings, vehicle: VehicleModel, ego_length_m: float,
          circle_only: bool = False, cheapest_by: str | None = None) -> None:
    """Fill ``cands.checks`` and ``cands.clearance_m`` (see the module doc; ``ego_length_m``
    places the ego's tested centre behind its front bumper, :func:`clearance_to_traffic`;
    ``circle_only``: the reference's tests, and no speed or acceleration bounds).

    ``cheapest_by`` (a cost of the scored ``cands``, :meth:`QuinticFrenetPlanner.choose`'s
    shortcut): the traffic tests go through the candidates that pass the others in the order of
    that cost, the ``CLEARANCE_BATCH`` cheapest first, and stop after the batch that holds a
    feasible candidate; those left unchecked read as failing the collision and footprint tests
    (clearance NaN), so that the cheapest feasible candidate is the same. When none is
    feasible every candidate is tested.
    """
    limits = vehicle.limits
    motion = motion_tests(cands.s[3] ** 2 + cands.d[3] ** 2, cands.s[1].min(axis=1), settings, vehicle)
    forward = motion.pop("forward")
    cands.checks.update(motion)  # jerk, jerk_sum
    cands.checks["curvature"] = np.abs(cands.curvature_per_m).max(axis=1) <= settings.max_curvature_per_m
    cands.checks["bounds"] = forward if circle_only else (
        forward
        & (cands.v_mps.min(axis=1) >= limits.v_mps[0]) & (cands.v_mps.max(axis=1) <= limits.v_mps[1])
        & (cands.a_mps2.min(axis=1) >= limits.a_mps2[0]) & (cands.a_mps2.max(axis=1) <= limits.a_mps2[1])
    )
    if cheapest_by is None:
        batches = [np.arange(cands.size)]
    else:
        passing = functools.reduce(np.logical_and, cands.checks.values())
        ranked = np.flatnonzero(passing)[np.argsort(cands.costs[cheapest_by][passing], kind="stable")]
        batches = [ranked[:CLEARANCE_BATCH], ranked[CLEARANCE_BATCH:], np.flatnonzero(~passing)]
    margin, footprint = np.full(cands.size, np.nan), np.zeros(cands.size, dtype=bool)
    for rows in batches:
        if len(rows):
            margin[rows], footprint[rows] = clearance_to_traffic(cands.x_m[rows], cands.y_m[rows], cands.heading_rad[rows], cands.s[0][rows],
                                                                 cands.d[0][rows], traffic, ego_length_m, vehicle.sumo.width_m,
                                                                 settings, circle_only)
            if cheapest_by is not None and ((margin[rows] >= -1e-9) & footprint[rows]).any():
                break
    cands.checks["collision"] = margin >= -1e-9
    cands.checks["footprint"] = footprint
    cands.clearance_m = margin


def score(cands: Candidates, settings: FrenetSettings, dt_s: float, every_sample: bool = False) -> None:
    """Fill ``cands.costs`` with the QF-V, QF-M and QF-E costs; the fuel is the rate at the
    start of each step times ``dt_s``, or with ``every_sample`` (the reference's ``cumsum``)
    the rate of every sample, the last included."""
    r_v = ((cands.s[1] - settings.v_desired_mps) ** 2).sum(axis=1)
    r_jerk = (cands.s[3] ** 2 + cands.d[3] ** 2).sum(axis=1)
    rates = cands.fuel_rate_mlps if every_sample else cands.fuel_rate_mlps[:, :-1]
    fuel = (rates * dt_s).sum(axis=1)
    r_fe = fuel / np.maximum(cands.s[0][:, -1] - cands.s[0][:, 0], 1e-9)
    cands.costs = {"QF-V": r_v, "QF-M": 1e-3 * r_jerk + r_v + 100.0 * r_fe, "QF-E": r_fe}


@dataclass(frozen=True)
class FrenetChoice:
    """The outcome of one planning call: the candidates and the chosen one (``None``: none feasible)."""

    candidates: Candidates  # the candidates evaluated (see QuinticFrenetPlanner.choose)
    index: int | None
    traffic: TrafficForecast  # the cared vehicles the candidates were checked against
    plan_ms: float = float("nan")  # time spent generating and checking the candidates [ms]
    generated: int = 0  # candidates generated, evaluated or not


class QuinticFrenetPlanner:
    """QF-V / QF-M / QF-E: generate, check and rank the candidates of one step."""

    def __init__(self, vehicle: VehicleModel, road: RoadGeometry, slope: SlopeLookup, cost: str, settings: FrenetSettings,
                 horizon: Horizon, reference: FrenetReference | None = None):
        if cost not in COSTS:
            raise ValueError(f"unknown Frenet cost {cost!r}: allowed {', '.join(COSTS)}")
        self.vehicle, self.road, self.slope, self.cost, self.settings, self.horizon = vehicle, road, slope, cost, settings, horizon
        self.reference = FrenetReference() if reference is None else reference  # circle_only, fuel_accounting, plane_point_kinematics act here
        self.ego_length_m = self.reference.ego_length_m(vehicle)  # of the body the traffic tests place (0: a point)

    def evaluate(self, state: FrenetState, traffic: TrafficForecast) -> Candidates:
        """Every candidate from ``state``, checked against ``traffic`` (as given: the planner
        itself checks against :func:`cared_traffic`) and scored."""
        leader = leading_vehicle(state, traffic, self.ego_length_m)
        return self._checked(candidate_quintics(state, self.settings, self.horizon, leader), None, traffic)

    def _checked(self, quintics: tuple[GridQuintics, ...], keep: np.ndarray | None, traffic: TrafficForecast,
                 cheapest_only: bool = False) -> Candidates:
        """The candidates ``keep`` selects (all for ``None``), scored and checked (``cheapest_only``:
        against the traffic only until the cheapest feasible one is known, see :func:`check`)."""
        cands = evaluate_paths(quintics, keep, self.horizon, self.road, self.slope, self.vehicle, self.reference.plane_point_kinematics)
        score(cands, self.settings, self.horizon.dt_s, self.reference.fuel_accounting)
        check(cands, traffic, self.settings, self.vehicle, self.ego_length_m, self.reference.circle_only, self.cost if cheapest_only else None)
        return cands

    def clearance(self, trajectory: FrenetTrajectory, traffic: TrafficForecast) -> tuple[float, bool]:
        """The collision margin [m] of one trajectory against ``traffic`` (at the same times)
        and whether it passes the footprint test: :func:`clearance_to_traffic` of the ego's body."""
        margin, footprint = clearance_to_traffic(trajectory.x_m[None], trajectory.y_m[None], trajectory.heading_rad[None],
                                                 trajectory.s_m[None], trajectory.d_m[None], traffic, self.ego_length_m,
                                                 self.vehicle.sumo.width_m, self.settings, self.reference.circle_only)
        return float(margin[0]), bool(footprint[0])

    def choose(self, state: FrenetState, traffic: TrafficForecast) -> FrenetChoice:
        """The cheapest feasible candidate from ``state`` against ``traffic`` (predicted on the
        candidates' time grid).

        Only the candidates whose quintics can pass the jerk, jerk-sum and ``s' >= 0`` tests
        (about a fifth on the paper's highway) are evaluated along
        the road, and of those only the cheapest are checked against the traffic, until one is
        feasible (:func:`check`'s ``cheapest_by``: the others' traffic tests read as failed); when
        none of them is feasible every candidate is evaluated and checked, so that the fallback
        ranks them all. The choice is the one of evaluating every candidate.
        """
        started = time.perf_counter()
        cared = cared_traffic(state, traffic, self.settings)
        leader = leading_vehicle(state, cared, self.ego_length_m)
        quintics = candidate_quintics(state, self.settings, self.horizon, leader)
        generated = sum(q.size for q in quintics)
        keep = np.concatenate([q.motion_plausible(self.settings, self.vehicle) for q in quintics])
        cands = self._checked(quintics, keep, cared, cheapest_only=True)
        if not cands.feasible.any() and cands.size < generated:
            cands = self._checked(quintics, None, cared)
        feasible = np.flatnonzero(cands.feasible)
        index = int(feasible[np.argmin(cands.costs[self.cost][feasible])]) if len(feasible) else None
        return FrenetChoice(cands, index, cared, 1e3 * (time.perf_counter() - started), generated)


@dataclass(frozen=True)
class FrenetTrajectory:
    """A motion to execute, sampled on ``t_s``: Frenet front-bumper states (named as in
    :class:`FrenetState`), the plane path (``x_m``, ``y_m``, ``heading_rad``), the path speed
    and acceleration, and the fuel rate [mL/s] the planner charged it with (a candidate's
    :attr:`Candidates.fuel_rate_mlps`, a re-timed motion's rate on the NLP's speed and
    acceleration)."""

    t_s: np.ndarray
    s_m: np.ndarray
    s_dot_mps: np.ndarray
    s_ddot_mps2: np.ndarray
    d_m: np.ndarray
    d_dot_mps: np.ndarray
    d_ddot_mps2: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    fuel_rate_mlps: np.ndarray

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.t_s)

    def state(self, k: int) -> FrenetState:
        """The Frenet state at sample ``k``."""
        return FrenetState(float(self.s_m[k]), float(self.s_dot_mps[k]), float(self.s_ddot_mps2[k]), float(self.d_m[k]),
                           float(self.d_dot_mps[k]), float(self.d_ddot_mps2[k]))

    def tail(self, k: int) -> FrenetTrajectory:
        """The trajectory from sample ``k`` on (times restart at 0)."""
        values = {name: getattr(self, name)[k:] for name in self.__dataclass_fields__}
        values["t_s"] = values["t_s"] - values["t_s"][0]
        return FrenetTrajectory(**values)


def candidate_trajectory(cands: Candidates, i: int) -> FrenetTrajectory:
    """Candidate ``i`` as a trajectory."""
    s, d = (tuple(arr[i] for arr in group) for group in (cands.s, cands.d))
    return FrenetTrajectory(cands.t_s, s[0], s[1], s[2], d[0], d[1], d[2], cands.x_m[i], cands.y_m[i],
                            cands.heading_rad[i], cands.v_mps[i], cands.a_mps2[i], cands.fuel_rate_mlps[i])
