"""Predictions of the other vehicles over an ego's horizon, in one place for every kind.

* The vehicle ahead on the single-lane road: a drive-cycle leader (or a SUMO-driven ego) by
  the constant-acceleration projection of its current state (decision 7); a planned ego by
  its own plan.
* The neighbours on the highway: their bodies, projected onto the road, keeping their
  lateral offset at constant path speed (the paper's traffic prediction); a highway ego by
  its own planned path.

Planned egos publish their plan after acting (:meth:`World.publish`); the others read it
from the next step on (:meth:`World.published`), shifted by the one step that has passed:
sample ``j`` of the plan made at step ``k - 1`` is the prediction for ``t_k + (j - 1) dt``.
Every ego thus sees every other ego's plan of the previous step, whatever the order in
which the egos act (as a plan received over V2V at the end of a cycle would be), and an
ego that executes its plan's first step (decision 3; highway egos are placed on it) starts
its shifted plan where it is. The shifted plan is one sample short of the horizon and is
continued at its last acceleration (longitudinal) or its last velocity (highway paths).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from emato_sumo.cosim.session import Neighbour
from emato_sumo.cosim.world import World
from emato_sumo.planning.frenet import FrenetTrajectory, TrafficForecast, lane_keeping_forecast
from emato_sumo.planning.types import Horizon, Plan, Prediction, SlopeLookup, constant_acceleration_prediction
from emato_sumo.world.geometry import RoadGeometry, body_centre


def shifted_plan(plan: Plan, n: int) -> Prediction:
    """The vehicle of ``plan`` (made one step ago) over ``n`` samples from now: the plan's
    samples 1, 2, ..., continued at constant acceleration from its last sample."""
    have = plan.n - 1
    if n <= have:
        return Prediction(plan.s_m[1 : n + 1], plan.v_mps[1 : n + 1], plan.a_mps2[1 : n + 1])
    tail = constant_acceleration_prediction(float(plan.s_m[-1]), float(plan.v_mps[-1]), float(plan.a_mps2[-1]), n - have + 1, plan.dt_s)
    return Prediction(*(np.concatenate((planned[1:], continued[1:]))
                        for planned, continued in ((plan.s_m, tail.s_m), (plan.v_mps, tail.v_mps), (plan.a_mps2, tail.a_mps2))))


def predict_ahead(world: World, vehicle_id: str, n: int) -> Prediction:
    """``vehicle_id`` over ``n`` samples of the world's step: its published plan shifted by
    one step, or the constant-acceleration projection of its state."""
    plan = world.published(vehicle_id)
    if isinstance(plan, Plan):
        return shifted_plan(plan, n)
    return constant_acceleration_prediction(world.position[vehicle_id], world.speed[vehicle_id], world.accel[vehicle_id], n, world.dt_s)


class PlannedPath:
    """What a highway ego publishes: its trajectory (front bumper, see
    :class:`~emato_sumo.planning.frenet.FrenetTrajectory`) and its body, and, computed once
    when another ego first asks (:func:`project_centres`), its body centres over the next horizon
    (Frenet and plane)."""

    def __init__(self, trajectory: FrenetTrajectory, length_m: float, road: RoadGeometry, horizon: Horizon):
        self.trajectory, self.length_m, self.road, self.horizon = trajectory, length_m, road, horizon
        self._centres: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None = None

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """Body centres ``s, d, x, y`` [m] over the horizon from the next step on (samples 1, 2,
        ... of the trajectory, continued at the last sample's velocity) and the speed along
        ``s`` [m/s] at the first of them."""
        if self._centres is None:
            project_centres([self])
        return self._centres

    def _over_horizon(self, s: np.ndarray, d: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """:attr:`centres` from the projected centres ``s, d, x, y`` of samples 1, 2, ... of the trajectory."""
        values = [np.asarray(v, dtype=float) for v in (s, d, x, y)]
        missing = self.horizon.n - len(values[0])
        if missing > 0:
            steps = np.arange(1, missing + 1)
            values = [np.concatenate((v, v[-1] + (v[-1] - v[-2] if len(v) > 1 else 0.0) * steps)) for v in values]
        return (*(v[: self.horizon.n] for v in values), float(self.trajectory.s_dot_mps[1]))


def project_centres(paths: Sequence[PlannedPath]) -> None:
    """Compute the :attr:`~PlannedPath.centres` of those ``paths`` that do not have them yet: one
    projection onto the road for all the paths on the same road (object), the same numbers as
    one projection per path (the projection acts point by point)."""
    by_road: dict[int, list[PlannedPath]] = {}
    for path in paths:
        if path._centres is None:
            by_road.setdefault(id(path.road), []).append(path)
    for group in by_road.values():
        fronts = [path.trajectory for path in group]
        x, y = body_centre(*(np.concatenate([getattr(front, name)[1:] for front in fronts]) for name in ("x_m", "y_m", "heading_rad")),
                           np.concatenate([np.full(front.n - 1, path.length_m) for front, path in zip(fronts, group, strict=True)]))
        s, d = group[0].road.global_to_frenet(x, y)
        bounds = np.cumsum([0] + [front.n - 1 for front in fronts])
        for path, lo, hi in zip(group, bounds[:-1], bounds[1:], strict=True):
            path._centres = path._over_horizon(s[lo:hi], d[lo:hi], x[lo:hi], y[lo:hi])


def neighbour_centres(neighbours: list[Neighbour], point_vehicles: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Plane centres ``(x, y)`` [m] of the neighbours' bodies; with ``point_vehicles`` their
    front bumpers (the reference's point vehicles)."""
    length = np.zeros(len(neighbours)) if point_vehicles else np.array([v.length_m for v in neighbours], dtype=float)
    return body_centre(np.array([v.x_m for v in neighbours], dtype=float), np.array([v.y_m for v in neighbours], dtype=float),
                       np.array([v.heading_rad for v in neighbours], dtype=float), length)


def forecast_neighbours(world: World, neighbours: list[Neighbour], centres: tuple[np.ndarray, np.ndarray], road: RoadGeometry,
                        slope: SlopeLookup, horizon: Horizon, constant_rate: bool = False) -> TrafficForecast:
    """Forecast of ``neighbours`` (bodies centred at ``centres``): each keeps its lateral offset
    and path speed (with ``constant_rate`` its ``s'``, see :func:`lane_keeping_forecast`), except
    the egos that published a :class:`PlannedPath`, which follow it."""
    s, d = road.global_to_frenet(*centres)
    forecast = lane_keeping_forecast(tuple(v.vehicle_id for v in neighbours), s, d, np.array([v.speed_mps for v in neighbours], dtype=float),
                                     np.array([v.length_m for v in neighbours], dtype=float), np.array([v.width_m for v in neighbours], dtype=float),
                                     road, slope, horizon.n, horizon.dt_s, constant_rate)
    planned = [(i, path) for i, v in enumerate(neighbours) if isinstance(path := world.published(v.vehicle_id), PlannedPath)]
    if not planned:
        return forecast
    s_m, d_m, x_m, y_m, v_mps = (forecast.s_m.copy(), forecast.d_m.copy(), forecast.x_m.copy(), forecast.y_m.copy(), forecast.v_mps.copy())
    for i, path in planned:
        s_m[i], d_m[i], x_m[i], y_m[i], v_mps[i] = path.centres
    return TrafficForecast(forecast.ids, s_m, d_m, forecast.length_m, forecast.width_m, v_mps, x_m, y_m)


@dataclass(frozen=True)
class StepForecast:
    """The forecast of every vehicle that any watching ego sees in one step
    (:meth:`World.watched_neighbours`, by :func:`forecast_neighbours`), made once a step for all
    the egos (:func:`forecast_around`), and those vehicles' body centres ``(x, y)`` [m] in the plane;
    ``row``: each vehicle's row in them."""

    forecast: TrafficForecast
    centre_x_m: np.ndarray
    centre_y_m: np.ndarray
    row: dict[str, int]


def forecast_around(world: World, neighbours: list[Neighbour], road: RoadGeometry, slope: SlopeLookup, horizon: Horizon,
                    constant_rate: bool = False, point_vehicles: bool = False) -> tuple[TrafficForecast, tuple[np.ndarray, np.ndarray]]:
    """:func:`forecast_neighbours` of an ego's ``neighbours`` (their bodies centred at their
    :func:`neighbour_centres`, or with ``point_vehicles`` at their front bumpers) and their body
    centres ``(x, y)`` [m], as rows of the :class:`StepForecast` shared by every ego that forecasts
    with the same ``road``, ``slope`` and ``horizon`` (objects) this step.

    The rows are the numbers :func:`forecast_neighbours` gives for the neighbours alone (every
    operation on the way acts vehicle by vehicle) but for one: numpy's matrix product of a single
    row (in :func:`~emato_sumo.planning.frenet.lane_keeping_forecast`) is a matrix-vector product of
    BLAS that rounds differently from the product of several rows, so an ego whose one neighbour
    keeps its lane forecasts it itself (one that follows its published path is its path)."""
    key = ("forecast", id(road), id(slope), horizon, constant_rate, point_vehicles)
    shared = world.once_a_step(key, lambda: _step_forecast(world, road, slope, horizon, constant_rate, point_vehicles))
    rows = np.fromiter((shared.row[v.vehicle_id] for v in neighbours), dtype=np.intp, count=len(neighbours))
    centres = (shared.centre_x_m[rows], shared.centre_y_m[rows])
    if len(neighbours) == 1 and not isinstance(world.published(neighbours[0].vehicle_id), PlannedPath):
        seen = neighbour_centres(neighbours, point_vehicles=True) if point_vehicles else centres
        return forecast_neighbours(world, neighbours, seen, road, slope, horizon, constant_rate), centres
    return shared.forecast.subset(rows), centres


def _step_forecast(world: World, road: RoadGeometry, slope: SlopeLookup, horizon: Horizon, constant_rate: bool,
                   point_vehicles: bool) -> StepForecast:
    """The :class:`StepForecast` of this step (the published paths' centres projected together)."""
    everyone = world.watched_neighbours()
    centres = neighbour_centres(everyone)
    seen = neighbour_centres(everyone, point_vehicles=True) if point_vehicles else centres
    project_centres([path for v in everyone if isinstance(path := world.published(v.vehicle_id), PlannedPath)])
    forecast = forecast_neighbours(world, everyone, seen, road, slope, horizon, constant_rate)
    return StepForecast(forecast, *centres, {v.vehicle_id: i for i, v in enumerate(everyone)})
