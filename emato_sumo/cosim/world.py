"""SUMO's current state as the controllers see it, refreshed after every step.

This module and :mod:`emato_sumo.cosim.session` are the only places that read SUMO's state;
controllers and predictions read the :class:`World`.
"""

from __future__ import annotations

import numpy as np

from emato_sumo.cosim.session import SumoSession
from emato_sumo.geometry import RoadGeometry


class World:
    """Positions, speeds and accelerations of the tracked vehicles, as of the last step.

    On a single-lane road a vehicle's position ``s`` is its lane position; with a ``road``
    geometry (the multi-lane highway) ``s`` and the lateral offset ``d`` come from projecting
    SUMO's front-bumper position onto the road's reference line.
    """

    def __init__(self, session: SumoSession, dt_s: float, initial_accel: dict[str, float], road: RoadGeometry | None = None):
        self.session, self.dt_s, self.road = session, dt_s, road
        self.accel = dict(initial_accel)  # realised over the last step [m/s^2]
        self.speed: dict[str, float] = {}
        self.position: dict[str, float] = {}
        self.lateral: dict[str, float] = {}
        self.xyz: dict[str, tuple[float, float, float]] = {}  # front-bumper position [m]
        self.lane_index: dict[str, int] = {}
        self.sumo_fuel_mgps: dict[str, float] = {}  # SUMO's fuel consumption over the last step
        for vid in initial_accel:
            session.track(vid)
        self._observe(list(initial_accel))

    def _observe(self, vehicle_ids: list[str]) -> None:
        for vid in list(vehicle_ids):
            reading = self.session.reading(vid)
            if reading is None:  # it left the road (recorded traffic): no longer observed
                vehicle_ids.remove(vid)
                for values in (self.speed, self.position, self.lateral, self.xyz, self.lane_index, self.sumo_fuel_mgps):
                    values.pop(vid, None)
                continue
            self.speed[vid], self.xyz[vid], self.lane_index[vid] = reading.speed_mps, reading.xyz_m, reading.lane_index
            self.sumo_fuel_mgps[vid] = reading.fuel_mgps
            if self.road is None:
                self.position[vid], self.lateral[vid] = reading.lane_position_m, 0.0
        if self.road is None or not vehicle_ids:
            return
        xy = np.array([self.xyz[vid][:2] for vid in vehicle_ids])
        s, d = self.road.global_to_frenet(xy[:, 0], xy[:, 1])
        for vid, s_i, d_i in zip(vehicle_ids, s, d, strict=True):
            self.position[vid], self.lateral[vid] = float(s_i), float(d_i)

    def refresh(self) -> None:
        """Read positions and speeds after a step; accelerations from the speed change."""
        previous = dict(self.speed)
        self._observe(list(self.speed))
        for vid, speed in self.speed.items():
            self.accel[vid] = (speed - previous[vid]) / self.dt_s
