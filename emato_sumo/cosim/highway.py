"""Highway egos: observe the neighbours in SUMO, plan in Frenet coordinates, place the ego.

Each step a :class:`FrenetEgo` reads the vehicles SUMO reports around it (own lane and the
lanes beside it, ``look_behind_m`` behind to ``look_ahead_m`` ahead), projects them onto
the road's reference line, predicts them at constant speed over the horizon (the paper's
prediction), lets its :class:`~emato_sumo.planning.frenet_emato.HighwayPolicy` plan and
moves the ego to the plan's next state: ``moveToXY`` puts the front bumper exactly on the
planned point (lane index from the lateral offset) and the commanded speed is the planned
path speed, so SUMO's position and speed are the plan's. Other egos are neighbours like any
other vehicle, predicted from the path they published (see :mod:`emato_sumo.cosim.prediction`).
A :class:`SumoDrivenEgo` is left to SUMO's own models and recorded the same way; so is a
:class:`StreamDriver`, a SUMO driver of the traffic stream, with less (no neighbours).
"""

from __future__ import annotations

import numpy as np

from emato_sumo.cosim.controllers import StepInfo
from emato_sumo.cosim.prediction import PlannedPath, forecast_around, neighbour_centres
from emato_sumo.cosim.session import Neighbour
from emato_sumo.cosim.world import World
from emato_sumo.planning.frenet import FrenetState, lane_speed_factor
from emato_sumo.planning.frenet_emato import HighwayPolicy
from emato_sumo.planning.types import SlopeLookup
from emato_sumo.world.geometry import RoadGeometry, body_centre, boxes_overlap
from emato_sumo.world.vehicles import VehicleModel

OVERLAP_REACH_SLACK_M = 1e-6  # added to the distance within which two bodies can overlap (rounding)


class FrenetEgo:
    """An ego on the highway driven by a :class:`HighwayPolicy`."""

    role = "ego"
    takes_control = True
    leader_id = None  # reported each step: the vehicle ahead in the ego's lane

    def __init__(self, vehicle_id: str, algorithm: str, vehicle: VehicleModel, policy: HighwayPolicy, road: RoadGeometry,
                 slope: SlopeLookup, start: FrenetState, constant_rate_traffic: bool = False, point_vehicles: bool = False):
        """``road``, ``slope``: the planners' coordinate and slope look-up (its Frenet ``s`` may be
        the chord parameter, :class:`ChordRoad`; the records stay in road distance), in which the
        ego forecasts its neighbours: the egos given the same two objects share the forecasts
        (:func:`~emato_sumo.cosim.prediction.forecast_around`); ``constant_rate_traffic``: the neighbours are
        predicted at constant ``s'`` (the traffic of :class:`RateKeepingTraffic`);
        ``point_vehicles``: the planner sees every vehicle as its front bumper (the reference's
        points, ``reference.point_vehicles``), the records keep the bodies' centres."""
        self.vehicle_id, self.algorithm, self.vehicle, self.policy, self.road, self.slope = vehicle_id, algorithm, vehicle, policy, road, slope
        self.state = start
        self.initial_accel_mps2 = start.s_ddot_mps2
        self.constant_rate_traffic, self.point_vehicles = constant_rate_traffic, point_vehicles

    def act(self, world: World, k: int) -> StepInfo:
        session, planner = world.session, self.policy.planner
        neighbours = world.neighbours(self.vehicle_id)
        traffic, centres = forecast_around(world, neighbours, self.road, self.slope, planner.horizon, self.constant_rate_traffic,
                                           self.point_vehicles)
        step = self.policy.plan(self.state, traffic)
        nxt = step.trajectory
        world.publish(self.vehicle_id, PlannedPath(nxt, planner.ego_length_m, self.road, planner.horizon))
        self.state = nxt.state(1)
        lane = int(self.road.lane_index(self.state.d_m))
        session.move_to(self.vehicle_id, float(nxt.x_m[1]), float(nxt.y_m[1]), float(nxt.heading_rad[1]), lane)
        session.command_speed(self.vehicle_id, float(nxt.v_mps[1]))
        front = _front(world, self.vehicle_id)  # the ego now, before the move takes effect
        s_centres = traffic.s_m[:, 0] if not self.point_vehicles else self.road.global_to_frenet(*centres)[0]
        closest, gap, leader = _surroundings(world, self.vehicle_id, self.vehicle, front, neighbours, centres,
                                             np.asarray(self.road.road_m(s_centres)))
        return StepInfo(solve_ms=step.solve_ms, solver_iterations=step.iterations, solver_status=step.status, fallback=step.fallback,
                        planned_s_m=float(self.road.road_m(self.state.s_m)), planned_d_m=self.state.d_m, closest_m=closest, gap_m=gap,
                        leader_id=leader,
                        overlap=_overlaps(self.vehicle, front, neighbours, centres), plan_ms=step.plan_ms, xi_m=step.xi_m,
                        reference_fuel_rate_mlps=step.reference_fuel_rate_mlps)


class RateKeepingTraffic:
    """A traffic vehicle whose body centre keeps its lane at a constant ``s'`` of the planners'
    road (the reference's traffic in its chord coordinate, ``reference.chord_coordinate``), as
    the egos predict it: every step its speed at the end of the step is commanded to ``rate``
    times the path-speed factor (:func:`~emato_sumo.planning.frenet.lane_speed_factor`:
    ``ds/dt`` on the reference line of a flat road) where its centre will then be."""

    role = "traffic"
    takes_control = True
    leader_id = None
    initial_accel_mps2 = 0.0

    def __init__(self, vehicle_id: str, rate: float, length_m: float, road: RoadGeometry, slope: SlopeLookup):
        """``rate``: units of the road's ``s`` per second; ``length_m``: the body's (its centre
        keeps the rate), or 0 (its front bumper does); ``road``, ``slope``: the planners'."""
        self.vehicle_id, self.rate, self.length_m, self.road, self.slope = vehicle_id, rate, length_m, road, slope
        self.algorithm = "traffic"

    def speed_mps(self, world: World) -> float:
        """The path speed [m/s] at the end of the next step that keeps ``rate``."""
        front = self.road.coordinate(world.position[self.vehicle_id])
        centre = front - 0.5 * self.length_m / self.road.stretch(front)  # to second order in the stretch's change
        s = centre + self.rate * world.dt_s
        return float(self.rate * lane_speed_factor(self.road, self.slope, s, world.lateral[self.vehicle_id]))

    def act(self, world: World, k: int) -> None:
        world.session.command_speed(self.vehicle_id, self.speed_mps(world))


class SumoDrivenEgo:
    """An ego on the highway that SUMO drives with its own car-following and lane-change
    models (its lane-change mode stays SUMO's: it changes lanes by itself). Recorded like a
    :class:`FrenetEgo`: its neighbours give the gap to the vehicle ahead in its lane, the
    closest approach and the true-geometry overlap; ``s`` and ``d`` (lane index and lateral
    offset) come from SUMO's position like every vehicle's on this road."""

    role = "ego"
    takes_control = False
    leader_id = None  # reported each step, as a FrenetEgo's
    initial_accel_mps2 = 0.0

    def __init__(self, vehicle_id: str, algorithm: str, vehicle: VehicleModel, road: RoadGeometry):
        self.vehicle_id, self.algorithm, self.vehicle, self.road = vehicle_id, algorithm, vehicle, road

    def act(self, world: World, k: int) -> StepInfo:
        neighbours = world.neighbours(self.vehicle_id)
        if not neighbours:
            return StepInfo()
        front = _front(world, self.vehicle_id)
        centres = neighbour_centres(neighbours)
        s_centre, _ = self.road.global_to_frenet(*centres)
        closest, gap, leader = _surroundings(world, self.vehicle_id, self.vehicle, front, neighbours, centres, np.asarray(s_centre))
        return StepInfo(closest_m=closest, gap_m=gap, leader_id=leader, overlap=_overlaps(self.vehicle, front, neighbours, centres))


class StreamDriver:
    """A vehicle of the traffic stream that SUMO drives with its own models (timeseries role
    ``role``), recorded like the egos: the vehicle ahead is SUMO's leader in its lane (within
    ``look_ahead_m``), the gap to it the bumper gap along the road's reference line, as a
    :class:`FrenetEgo` measures it (its ``s`` less its length less the own ``s``)."""

    takes_control = False
    leader_id = None  # reported each step
    initial_accel_mps2 = 0.0

    def __init__(self, vehicle_id: str, role: str, algorithm: str, look_ahead_m: float):
        self.vehicle_id, self.role, self.algorithm, self.look_ahead_m = vehicle_id, role, algorithm, look_ahead_m

    def act(self, world: World, k: int) -> StepInfo:
        leader = world.session.leader(self.vehicle_id, self.look_ahead_m)
        if leader not in world.position:
            return StepInfo(gap_m=float("nan"), leader_id="")
        gap = world.position[leader] - world.session.length_m(leader) - world.position[self.vehicle_id]
        return StepInfo(gap_m=gap, leader_id=leader)


def _front(world: World, vehicle_id: str) -> tuple[float, float, float]:
    """The vehicle's front bumper ``(x, y, heading)`` as of the last step."""
    x, y, _ = world.xyz[vehicle_id]
    return x, y, world.heading[vehicle_id]


def _overlaps(vehicle: VehicleModel, front: tuple[float, float, float], neighbours: list[Neighbour],
              centres: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the body of a ``vehicle`` with front bumper ``(x, y, heading)`` overlaps any
    neighbour's now (true geometry, not SUMO's lanes); ``centres``: the neighbours' body centres
    ``(x, y)`` [m]. Only the neighbours whose centre is within the two bodies' half diagonals of
    the ego's (and a micrometre) can overlap it: the others are not tested."""
    if not neighbours:
        return False
    length, width = vehicle.sumo.length_m, vehicle.sumo.width_m
    lengths, widths = np.array([v.length_m for v in neighbours]), np.array([v.width_m for v in neighbours])
    cx, cy = body_centre(*front, length)
    reach = 0.5 * (np.hypot(length, width) + np.hypot(lengths, widths)) + OVERLAP_REACH_SLACK_M
    near = np.flatnonzero(np.hypot(centres[0] - cx, centres[1] - cy) <= reach)
    if not len(near):
        return False
    hits = boxes_overlap(front[:2], front[2], length, width, np.array([(neighbours[i].x_m, neighbours[i].y_m) for i in near]),
                         np.array([neighbours[i].heading_rad for i in near]), lengths[near], widths[near])
    return bool(hits.any())


def _surroundings(world: World, vehicle_id: str, vehicle: VehicleModel, front: tuple[float, float, float], neighbours: list[Neighbour],
                  centres: tuple[np.ndarray, np.ndarray], s_centre_m: np.ndarray) -> tuple[float, float, str]:
    """Centre distance from the ego (front bumper ``front``) to the nearest neighbour, bumper
    gap to the vehicle ahead in the ego's lane and its id, now (NaN and "" when there is
    none); ``centres`` and ``s_centre_m`` are the neighbours' body centres in the plane and along
    the road [m]."""
    if not neighbours:
        return float("nan"), float("nan"), ""
    length = np.array([v.length_m for v in neighbours], dtype=float)
    cx, cy = body_centre(*front, vehicle.sumo.length_m)
    closest = float(np.hypot(centres[0] - cx, centres[1] - cy).min())
    my_lane = world.lane_index[vehicle_id]
    s_me = world.position[vehicle_id]
    rear = s_centre_m - 0.5 * length
    ahead = [i for i, v in enumerate(neighbours) if v.lane == my_lane and rear[i] > s_me]
    if not ahead:
        return closest, float("nan"), ""
    i = min(ahead, key=lambda j: rear[j])
    return closest, float(rear[i] - s_me), neighbours[i].vehicle_id
