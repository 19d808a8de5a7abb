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

from functools import cached_property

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
    when another ego first asks, its body centres over the next horizon (Frenet and plane)."""

    def __init__(self, trajectory: FrenetTrajectory, length_m: float, road: RoadGeometry, horizon: Horizon):
        self.trajectory, self.length_m, self.road, self.horizon = trajectory, length_m, road, horizon

    @cached_property
    def centres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """Body centres ``s, d, x, y`` [m] over the horizon from the next step on (samples 1, 2,
        ... of the trajectory, continued at the last sample's velocity) and the speed along
        ``s`` [m/s] at the first of them."""
        path = self.trajectory
        x, y = body_centre(path.x_m[1:], path.y_m[1:], path.heading_rad[1:], self.length_m)
        s, d = self.road.global_to_frenet(x, y)
        values = [np.asarray(v, dtype=float) for v in (s, d, x, y)]
        missing = self.horizon.n - len(values[0])
        if missing > 0:
            steps = np.arange(1, missing + 1)
            values = [np.concatenate((v, v[-1] + (v[-1] - v[-2] if len(v) > 1 else 0.0) * steps)) for v in values]
        return (*(v[: self.horizon.n] for v in values), float(path.s_dot_mps[1]))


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
