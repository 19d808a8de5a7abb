"""Predictions of the other vehicles over an ego's horizon, in one place for every kind.

* The vehicle ahead on the single-lane road (a drive-cycle leader or another ego): the
  constant-acceleration projection of its current state (decision 7).
* The neighbours on the highway: their bodies, projected onto the road, keeping their
  lateral offset at constant path speed (the paper's traffic prediction).
"""

from __future__ import annotations

import numpy as np

from emato_sumo.cosim.session import Neighbour
from emato_sumo.cosim.world import World
from emato_sumo.geometry import RoadGeometry, body_centre
from emato_sumo.planning.frenet import TrafficForecast, lane_keeping_forecast
from emato_sumo.planning.types import Horizon, Prediction, SlopeLookup, constant_acceleration_prediction


def predict_ahead(world: World, vehicle_id: str, n: int) -> Prediction:
    """Constant-acceleration prediction of ``vehicle_id`` over ``n`` samples of the world's step."""
    return constant_acceleration_prediction(world.position[vehicle_id], world.speed[vehicle_id], world.accel[vehicle_id], n, world.dt_s)


def neighbour_centres(neighbours: list[Neighbour]) -> tuple[np.ndarray, np.ndarray]:
    """Plane centres ``(x, y)`` [m] of the neighbours' bodies."""
    return body_centre(np.array([v.x_m for v in neighbours], dtype=float), np.array([v.y_m for v in neighbours], dtype=float),
                       np.array([v.heading_rad for v in neighbours], dtype=float), np.array([v.length_m for v in neighbours], dtype=float))


def forecast_neighbours(neighbours: list[Neighbour], centres: tuple[np.ndarray, np.ndarray], road: RoadGeometry,
                        slope: SlopeLookup, horizon: Horizon) -> TrafficForecast:
    """Forecast of ``neighbours`` (bodies centred at ``centres``): each keeps its lateral offset and path speed."""
    s, d = road.global_to_frenet(*centres)
    return lane_keeping_forecast(tuple(v.vehicle_id for v in neighbours), s, d, np.array([v.speed_mps for v in neighbours], dtype=float),
                                 np.array([v.length_m for v in neighbours], dtype=float), np.array([v.width_m for v in neighbours], dtype=float),
                                 road, slope, horizon.n, horizon.dt_s)
