"""SUMO's current state as the controllers see it, refreshed after every step.

This module and :mod:`emato_sumo.cosim.session` are the only places that read SUMO's state;
controllers and predictions read the :class:`World` (a highway ego's neighbours too, through
:meth:`World.neighbours`) and send their commands to ``world.session``. The world also
carries the plans the egos publish for each other (see :mod:`emato_sumo.cosim.prediction`)
and what is computed once a step for all of them (:meth:`World.once_a_step`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TypeVar

import numpy as np

from emato_sumo.cosim.session import Neighbour, SumoSession
from emato_sumo.world.geometry import RoadGeometry

T = TypeVar("T")


class World:
    """Positions, speeds and accelerations of the tracked vehicles, as of the last step.

    On a single-lane road a vehicle's position ``s`` is its position along the route (its
    edge's start plus its lane position, see :class:`~emato_sumo.world.network.EdgeChain`);
    with a ``road`` geometry (the multi-lane highway) ``s`` and the lateral offset ``d`` come
    from projecting SUMO's front-bumper position onto the road's reference line.
    """

    def __init__(self, session: SumoSession, dt_s: float, initial_accel_mps2: dict[str, float], road: RoadGeometry | None = None):
        self.session, self.dt_s, self.road = session, dt_s, road
        self.accel = dict(initial_accel_mps2)  # realised over the last step [m/s^2]
        self.speed: dict[str, float] = {}
        self.position: dict[str, float] = {}
        self.lateral: dict[str, float] = {}
        self.xyz: dict[str, tuple[float, float, float]] = {}  # front-bumper position [m]
        self.heading: dict[str, float] = {}  # direction of travel [rad, counter-clockwise from +x]
        self.lane_index: dict[str, int] = {}
        self.sumo_fuel_mgps: dict[str, float] = {}  # SUMO's fuel consumption over the last step
        self._published: dict[str, object] = {}  # the plans of the previous step
        self._publishing: dict[str, object] = {}  # the plans of this step
        self._this_step: dict[Hashable, object] = {}  # what once_a_step computed since the last step
        self._ids = list(initial_accel_mps2)
        for vid in self._ids:
            session.track(vid)
        self._observe()

    def add(self, vehicle_id: str, initial_accel_mps2: float = 0.0) -> None:
        """Observe ``vehicle_id`` from now on (a vehicle SUMO inserted during the run)."""
        self.session.track(vehicle_id)
        self._ids.append(vehicle_id)
        self.accel[vehicle_id] = initial_accel_mps2
        self._observe([vehicle_id])
        self._this_step.clear()

    def forget(self, vehicle_id: str) -> None:
        """Observe ``vehicle_id`` no longer (it left the road or the run)."""
        self._ids.remove(vehicle_id)
        for values in (self.speed, self.position, self.lateral, self.xyz, self.heading, self.lane_index, self.sumo_fuel_mgps):
            values.pop(vehicle_id, None)
        self._this_step.clear()

    def _observe(self, ids: list[str] | None = None) -> None:
        """Read the vehicles ``ids`` (default: every observed one) as of the last step."""
        ids = list(self._ids) if ids is None else ids
        for vid in list(ids):
            reading = self.session.reading(vid)
            if reading is None:  # it left the road (recorded traffic): no longer observed
                self.forget(vid)
                ids.remove(vid)
                continue
            self.speed[vid], self.xyz[vid], self.heading[vid] = reading.speed_mps, reading.xyz_m, reading.heading_rad
            self.lane_index[vid] = reading.lane_index
            self.sumo_fuel_mgps[vid] = reading.fuel_mgps
            if self.road is None:
                self.position[vid], self.lateral[vid] = reading.position_m, 0.0
        if self.road is None or not ids:
            return
        xy = np.array([self.xyz[vid][:2] for vid in ids])
        s, d = self.road.global_to_frenet(xy[:, 0], xy[:, 1])
        for vid, s_i, d_i in zip(ids, s.tolist(), d.tolist(), strict=True):
            self.position[vid], self.lateral[vid] = s_i, d_i

    def refresh(self) -> None:
        """Read positions and speeds after a step; accelerations from the speed change. The
        plans published during the step become the published ones."""
        previous = self.speed.copy()
        self._observe()
        for vid, speed in self.speed.items():
            self.accel[vid] = (speed - previous[vid]) / self.dt_s
        self._published, self._publishing = self._publishing, {}
        self._this_step.clear()

    def once_a_step(self, key: Hashable, compute: Callable[[], T]) -> T:
        """``compute()``, called once between two steps for each ``key`` (what every controller
        would otherwise compute alike; forgotten at :meth:`refresh` and whenever a vehicle is
        added or forgotten)."""
        if key not in self._this_step:
            self._this_step[key] = compute()
        return self._this_step[key]

    def neighbours(self, vehicle_id: str) -> list[Neighbour]:
        """The vehicles around ``vehicle_id`` as of the last step (those its
        :meth:`~emato_sumo.cosim.session.SumoSession.watch_neighbours` covers; read from SUMO
        once a step)."""
        return self.once_a_step(("neighbours", vehicle_id), lambda: self.session.neighbours(vehicle_id))

    def watched_neighbours(self) -> list[Neighbour]:
        """Every vehicle around any observed vehicle whose neighbours are watched, once each (the
        union of their :meth:`neighbours`, in the order first seen)."""
        seen: dict[str, Neighbour] = {}
        for vehicle_id in self.session.watched():
            if vehicle_id not in self.speed:  # no longer observed (it left the road): it does not act
                continue
            for neighbour in self.neighbours(vehicle_id):
                seen.setdefault(neighbour.vehicle_id, neighbour)
        return list(seen.values())

    def publish(self, vehicle_id: str, plan: object) -> None:
        """``vehicle_id``'s plan made this step, for the others to predict it from the next step on."""
        self._publishing[vehicle_id] = plan

    def published(self, vehicle_id: str) -> object | None:
        """The plan ``vehicle_id`` published in the previous step (``None``: it publishes none)."""
        return self._published.get(vehicle_id)
