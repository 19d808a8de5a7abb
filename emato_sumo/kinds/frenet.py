"""Kind ``frenet``: the paper's curved three-lane highway with traffic (decisions 13-15).

Traffic drives in its lanes (constant speed as in the paper, or SUMO's own models);
``frenet.egos`` egos start ``ego_spacing_m`` apart from ``start_s_m`` and drive until each has
travelled ``stop.distance_m`` along the road (or ``stop.time_s`` has passed). Each ego plans
with the quintic Frenet candidates (QF-V/M/E), optionally re-timed by EMATO (EMATO-FV/FM/FE),
or is driven by SUMO's own car-following and lane-change models (``SUMO``, the
``sumo_driver`` block) at most at the desired speed. The ``reference:`` block switches
documented deviations from the reference implementation back (:class:`FrenetReference`).

With ``traffic.inflow`` the run is a traffic stream instead (:mod:`emato_sumo.kinds.stream`):
vehicles of the scenario's vehicle enter on the longer ``three_lane_long`` road for
``stop.time_s``; the share ``frenet.penetration.share`` of them (the placement rule of
:mod:`emato_sumo.kinds.penetration` over the order of entry; every one without the block) are
egos of the algorithm, each planning among its neighbours as the egos above do, the others
SUMO's driver of the ``sumo_driver`` block (role ``human``), changing lanes by its model.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import Field

from emato_sumo.core.callbacks import Progress
from emato_sumo.core.config import StrictModel
from emato_sumo.cosim.controllers import ObservedVehicle
from emato_sumo.cosim.highway import FrenetEgo, RateKeepingTraffic, StreamDriver, SumoDrivenEgo
from emato_sumo.cosim.loop import Entries, Simulation, co_simulate
from emato_sumo.cosim.session import Insertion, SumoSession, VehicleType
from emato_sumo.errors import InputError
from emato_sumo.kinds.base import (
    DEFAULT_SEED,
    SUMO,
    Algorithm,
    Kind,
    KindResult,
    RunSetup,
    check_desired_speed,
    road_length_m,
    vehicle_type,
)
from emato_sumo.kinds.drivers import SUMO_ALGORITHM, SumoDriver, body_type, driver_type
from emato_sumo.kinds.penetration import HUMAN_ROLE, SHARE_KEY, Penetration, with_baseline
from emato_sumo.kinds.stream import Inflow, departures, insertion_capacity_vph
from emato_sumo.planning.frenet import FrenetState, QuinticFrenetPlanner, lane_speed_factor
from emato_sumo.planning.frenet_emato import EmatoFrenet, HighwayPolicy
from emato_sumo.planning.settings import FrenetReference, FrenetSettings
from emato_sumo.world import network
from emato_sumo.world import road as slope_profiles
from emato_sumo.world.geometry import ChordRoad
from emato_sumo.world.vehicles import KMH_PER_MPS

if TYPE_CHECKING:
    from emato_sumo.metrics.fleet import StreamSection
    from emato_sumo.study.scenario import Scenario

MAX_STEPS_FACTOR = 4  # a run with a distance to drive stops after this many times its nominal duration
REACH_MARGIN_M = 150.0  # candidates end up to v_d T + 50 m ahead of the ego
TRAFFIC_EMISSION_CLASS = "HBEFA4/PC_petrol_Euro-4"
TRAFFIC_DRIVER = SumoDriver(car_follow_model="Krauss", tau_s=1.0, accel_mps2=3.0, decel_mps2=5.0, sigma=0.5, min_gap_m=0.0,
                            lane_change_model="LC2013")
"""The driver of ``traffic.model: sumo`` (Krauss with SUMO's default imperfection, LC2013); with
``constant`` the same without imperfection, its speed then commanded."""
MIN_START_GAP_M = 2.5  # bumper gap between vehicles at the start (SUMO's default minGap)
DOWNSTREAM_BEFORE_LEAVE_M = 50.0  # a stream's default downstream point: this far before the vehicles leave [m]


@dataclass(frozen=True)
class FrenetScenario(FrenetSettings):
    """The ``frenet:`` block: the candidate planner's :class:`FrenetSettings` plus the egos' start."""

    start_s_m: Annotated[float, Field(ge=0, le=10_000, description="the first ego's front bumper along the road [m]")] = 100.0
    start_lane: Annotated[int, Field(ge=0, le=2, description="the egos' lane: 0 (right), 1 (middle), 2 (left)")] = 1
    egos: Annotated[int, Field(ge=1, le=200, description="egos on the road, each traffic to the others")] = 1
    ego_spacing_m: Annotated[float, Field(gt=0, le=10_000, description="further egos start this much further ahead each [m]")] = 60.0
    penetration: Annotated[Penetration | None, Field(
        description="with traffic.inflow: a share of the stream's vehicles (by order of entry) are egos of the scenario's "
                    "algorithm, the others SUMO's driver of the sumo_driver block (null: every vehicle by the algorithm)")] = None


class TrafficLane(StrictModel):
    """A lane of evenly spaced traffic vehicles."""

    lane: int = Field(ge=0, le=2, description="lane index: 0 (right), 1 (middle), 2 (left)")
    speed_kmh: float = Field(gt=0, le=network.SPEED_LIMIT_MPS * KMH_PER_MPS, description="speed [km/h], at most the road's limit")
    first_s_m: float = Field(ge=0, le=10_000, description="front bumper of the first vehicle along the road [m]")
    spacing_m: float = Field(gt=0, le=10_000, description="distance between consecutive vehicles, front to front [m]: at least "
                             "vehicle_length_m + 2.5 m")
    count: int = Field(ge=0, le=1000, description="vehicles in the lane")

    @property
    def speed_mps(self) -> float:
        """The lane's speed [m/s]."""
        return self.speed_kmh / KMH_PER_MPS


PAPER_TRAFFIC = (
    TrafficLane(lane=0, speed_kmh=50.0, first_s_m=0.0, spacing_m=70.0, count=26),
    TrafficLane(lane=1, speed_kmh=56.0, first_s_m=30.0, spacing_m=90.0, count=20),
    TrafficLane(lane=2, speed_kmh=60.0, first_s_m=40.0, spacing_m=70.0, count=26),
)


class Traffic(StrictModel):
    """The ``traffic:`` block: constant speed in lane (the paper) or SUMO's own models."""

    model: Literal["constant", "sumo"] = Field(default="constant", description="constant (speed mode 0, no lane changes, the paper) | sumo (Krauss + LC2013)")
    seed: int = Field(default=DEFAULT_SEED, ge=0, le=2**31 - 1, description="SUMO's random seed")
    vehicle_length_m: float = Field(default=4.5, gt=0, le=30, description="length of every traffic vehicle [m]")
    vehicle_width_m: float = Field(default=2.0, gt=0, le=4, description="width of every traffic vehicle [m]")
    lanes: tuple[TrafficLane, ...] = Field(default=PAPER_TRAFFIC, description="the lanes of traffic (default: the paper's 72 vehicles)")
    inflow: Inflow | None = Field(default=None, description="a traffic stream instead of the lanes' vehicles: vehicles enter at the "
                                  "start of the longer three_lane_long road (leave lanes and model out; see frenet.penetration)")


def _policy(cost: str, emato: bool):
    def build(setup: RunSetup) -> HighwayPolicy:
        scenario = setup.scenario
        reference = scenario.reference
        planner = QuinticFrenetPlanner(reference.fuel_vehicle(setup.vehicle), *reference.coordinate(setup.road.geometry, setup.road.slope),
                                       cost, reference.candidate_settings(scenario.frenet), setup.horizon, reference)
        retiming = EmatoFrenet(planner, scenario.weights, scenario.solver, setup.vehicle, not reference.unchecked_retiming,
                               reference.unchecked_solves, reference.ipopt_solves) if emato else None
        return HighwayPolicy(planner, retiming, reference.replay_last_quintic)
    return build


ALGORITHMS = {
    "QF-V": Algorithm("quintic Frenet candidates, the one closest to the desired speed", _policy("QF-V", emato=False)),
    "QF-M": Algorithm("quintic Frenet candidates, mixed cost (speed, jerk, fuel)", _policy("QF-M", emato=False)),
    "QF-E": Algorithm("quintic Frenet candidates, the least fuel per metre", _policy("QF-E", emato=False)),
    "EMATO-FV": Algorithm("QF-V's choice re-timed by the EMATO BVP along its path", _policy("QF-V", emato=True)),
    "EMATO-FM": Algorithm("QF-M's choice re-timed by the EMATO BVP along its path", _policy("QF-M", emato=True)),
    "EMATO-FE": Algorithm("QF-E's choice re-timed by the EMATO BVP along its path", _policy("QF-E", emato=True)),
    SUMO_ALGORITHM: SUMO,
}


def _traffic_starts(traffic: Traffic) -> Iterator[tuple[str, TrafficLane, float, int]]:
    """Every traffic vehicle: its id, its ``traffic.lanes`` entry, its start (the front bumper's
    lane position ``first_s_m + i spacing_m`` [m], at least its length so that it starts on the
    road) and the entry's index."""
    for index, lane in enumerate(traffic.lanes):
        for i in range(lane.count):
            yield f"lane{lane.lane}.{i}", lane, max(lane.first_s_m + i * lane.spacing_m, traffic.vehicle_length_m), index


def traffic_insertions(traffic: Traffic) -> tuple[list[VehicleType], list[Insertion]]:
    """The highway traffic: one vType per lane (its speed), vehicles evenly spaced."""
    driven_by_sumo = traffic.model == "sumo"
    driver = TRAFFIC_DRIVER if driven_by_sumo else TRAFFIC_DRIVER.model_copy(update={"sigma": 0.0})
    types = [body_type(driver, f"traffic{lane.lane}", traffic.vehicle_length_m, traffic.vehicle_width_m, TRAFFIC_EMISSION_CLASS,
                       lane.speed_mps if driven_by_sumo else network.SPEED_LIMIT_MPS)
             for lane in traffic.lanes]
    insertions = [Insertion(vehicle_id, f"traffic{lane.lane}", s_m, lane.speed_mps, lane.lane)
                  for vehicle_id, lane, s_m, _ in _traffic_starts(traffic)]
    return types, insertions


def ego_starts(scenario: Scenario) -> dict[str, float]:
    """Each ego's id and start position ``s`` [m] (front bumper)."""
    settings = scenario.frenet
    ids = ["ego"] if settings.egos == 1 else [f"ego{i}" for i in range(settings.egos)]
    return {ego_id: settings.start_s_m + i * settings.ego_spacing_m for i, ego_id in enumerate(ids)}


STREAM_ROAD = "three_lane_long"
PENETRATION_SHARE = f"frenet.penetration.{SHARE_KEY}"  # the dotted key of p


def road_name(scenario: Scenario) -> str:
    """The road the run drives on: the longer highway for a stream, else the paper's."""
    return STREAM_ROAD if scenario.traffic.inflow is not None else KIND.road


def stream_automated(scenario: Scenario, n: int) -> tuple[bool, ...]:
    """Whether each of the stream's first ``n`` vehicles (order of entry) is an ego (all of them
    without a penetration block)."""
    penetration = scenario.frenet.penetration
    return penetration.automated(n) if penetration is not None else (True,) * n


def _simulate_stream(setup: RunSetup, progress: Progress | None) -> KindResult:
    """The stream for ``stop.time_s``: every vehicle enters as SUMO's driver (one vType, so that
    the departure rules treat all alike); an ego is handed to its planner as SUMO inserts it."""
    scenario, model, geometry = setup.scenario, setup.vehicle, setup.road.geometry
    settings, inflow = scenario.frenet, scenario.traffic.inflow
    algorithm = ALGORITHMS[scenario.algorithm]
    entering = departures(inflow, len(geometry.lane_offsets_m), HUMAN_ROLE, scenario.traffic.seed)
    automated = dict(zip((v.vehicle_id for v in entering), stream_automated(scenario, len(entering)), strict=True))
    types = [driver_type(model, scenario.sumo_driver, HUMAN_ROLE, settings.v_desired_mps), vehicle_type(model, "ego")]

    def controller(world, vehicle_id: str):
        if not automated[vehicle_id]:
            return StreamDriver(vehicle_id, HUMAN_ROLE, SUMO_ALGORITHM, settings.look_ahead_m)
        world.session.watch_neighbours(vehicle_id, settings.look_ahead_m, settings.look_behind_m)
        if algorithm.planner is None:
            return SumoDrivenEgo(vehicle_id, scenario.algorithm, model, geometry)
        world.session.change_type(vehicle_id, "ego")
        start = FrenetState(world.position[vehicle_id], world.speed[vehicle_id], 0.0, world.lateral[vehicle_id])
        return FrenetEgo(vehicle_id, scenario.algorithm, model, algorithm.planner(setup), geometry, setup.road.slope, start,
                         point_vehicles=scenario.reference.point_vehicles)

    entries = Entries(tuple(entering), controller, _section(scenario)[2])
    simulation = Simulation(setup.road.network, setup.road.edges, tuple(types), (), (), scenario.stop.steps(scenario.dt_s),
                            scenario.dt_s, setup.seed, setup.gui, road=geometry, sumo_outputs=setup.sumo_outputs(), entries=entries)
    return KindResult.of(setup, simulation, co_simulate(simulation, progress))


def _section(scenario: Scenario) -> tuple[float, float, float]:
    """The stream's measuring points and where its vehicles leave: ``(upstream_m, downstream_m, leave_at_m)``."""
    inflow = scenario.traffic.inflow
    leave = inflow.leave_at_m if inflow.leave_at_m is not None else road_length_m(scenario, STREAM_ROAD) - REACH_MARGIN_M
    return inflow.upstream_m, inflow.downstream_m if inflow.downstream_m is not None else leave - DOWNSTREAM_BEFORE_LEAVE_M, leave


def stream_section(scenario: Scenario) -> StreamSection | None:
    """Where the stream of ``scenario`` is measured (``None``: no stream): its two points, the
    free speed (the desired one) and the inflow's duration."""
    if scenario.traffic is None or scenario.traffic.inflow is None:
        return None
    from emato_sumo.metrics.fleet import StreamSection  # pandas, only where a run needs it

    upstream, downstream, _ = _section(scenario)
    return StreamSection(upstream, downstream, scenario.frenet.v_desired_mps, scenario.traffic.inflow.duration_s)


def simulate(setup: RunSetup, progress: Progress | None) -> KindResult:
    """Traffic and egos on the highway until every ego has driven ``stop.distance_m`` (a stream: see :func:`_simulate_stream`).

    With ``reference.chord_coordinate`` the positions, speeds and the distance of the
    ``frenet``, ``traffic`` and ``stop`` blocks are in the planners' chord parameter ``t``
    (inserted at their road distance and path speed), and every traffic vehicle is a
    :class:`RateKeepingTraffic` (recorded only with ``output.traffic``)."""
    if setup.scenario.traffic.inflow is not None:
        return _simulate_stream(setup, progress)
    scenario, model, geometry = setup.scenario, setup.vehicle, setup.road.geometry
    settings, traffic = scenario.frenet, scenario.traffic
    chord = scenario.reference.chord_coordinate
    road, slope = scenario.reference.coordinate(geometry, setup.road.slope)  # the planners' coordinate
    types, insertions = traffic_insertions(traffic)
    algorithm = ALGORITHMS[scenario.algorithm]
    types.append(algorithm.ego_type(setup, settings.v_desired_mps))
    starts = ego_starts(scenario)
    lane_offset = geometry.lane_offsets_m[settings.start_lane]
    controllers = []
    for ego_id, s0 in starts.items():
        insertions.append(Insertion(ego_id, "ego", s0, settings.v_desired_mps, settings.start_lane))
        if algorithm.planner is None:
            controllers.append(SumoDrivenEgo(ego_id, scenario.algorithm, model, geometry))
            continue
        controllers.append(FrenetEgo(ego_id, scenario.algorithm, model, algorithm.planner(setup), road, slope,
                                     FrenetState(s0, settings.v_desired_mps, 0.0, lane_offset), chord,
                                     scenario.reference.point_vehicles))
    if chord:  # placed at their road distance and path speed, the traffic keeping its rate in t
        insertions = [replace(v, position_m=float(road.road_m(v.position_m)), speed_mps=v.speed_mps * float(
            lane_speed_factor(road, slope, v.position_m, geometry.lane_offsets_m[v.lane]))) for v in insertions]
        kept = 0.0 if scenario.reference.point_vehicles else traffic.vehicle_length_m  # the point that keeps the rate: its centre or front
        controllers += [RateKeepingTraffic(vehicle_id, lane.speed_mps, kept, road, slope)
                        for vehicle_id, lane, _, _ in _traffic_starts(traffic)]
    elif scenario.output.traffic:
        controllers += [ObservedVehicle(v.vehicle_id, "traffic", "traffic") for v in insertions if v.vehicle_id not in starts]
    distance = scenario.stop.distance_m
    by_time = scenario.stop.steps(scenario.dt_s)
    steps = by_time if by_time is not None else MAX_STEPS_FACTOR * expected_steps(scenario)

    def stop(world, k: int) -> bool:
        return distance is not None and all(road.coordinate(world.position[v]) - s0 >= distance for v, s0 in starts.items())

    def prepare(session: SumoSession) -> None:
        if traffic.model == "constant":
            for vehicle in insertions:
                if vehicle.vehicle_id not in starts:
                    session.take_control(vehicle.vehicle_id)
                    session.command_speed(vehicle.vehicle_id, vehicle.speed_mps)
        for ego_id in starts:
            session.watch_neighbours(ego_id, settings.look_ahead_m, settings.look_behind_m)

    simulation = Simulation(setup.road.network, setup.road.edges, tuple(types), tuple(insertions), tuple(controllers), steps,
                            scenario.dt_s, setup.seed, setup.gui, stop=stop, prepare=prepare, road=geometry,
                            sumo_outputs=setup.sumo_outputs())
    accounting = replace(setup, vehicle=scenario.reference.fuel_vehicle(model))  # the reference's fuel quirks, when switched on
    result = KindResult.of(accounting, simulation, co_simulate(simulation, progress))
    if chord and not scenario.output.traffic:
        result = replace(result, timeseries=result.timeseries[result.timeseries["role"] != "traffic"].reset_index(drop=True))
    return result


def _start_positions(scenario: Scenario) -> dict[int, list[tuple[float, float, str, str]]]:
    """Per lane, every vehicle's start: (front bumper s [m], length [m], its id, the key that places it)."""
    traffic, lanes = scenario.traffic, {}
    for vehicle_id, lane, s_m, index in _traffic_starts(traffic):
        lanes.setdefault(lane.lane, []).append((s_m, traffic.vehicle_length_m, vehicle_id, f"traffic.lanes[{index}]"))
    for ego_id, s0 in ego_starts(scenario).items():
        lanes.setdefault(scenario.frenet.start_lane, []).append((s0, scenario.vehicle_model.sumo.length_m, ego_id, "frenet"))
    return lanes


def _check_start_gaps(scenario: Scenario) -> None:
    """No two vehicles of a lane start closer than the one ahead's length plus :data:`MIN_START_GAP_M`."""
    for lane, vehicles in _start_positions(scenario).items():
        vehicles.sort()
        for (s_back, _, back, back_key), (s_ahead, length, ahead, ahead_key) in zip(vehicles, vehicles[1:]):
            gap = s_ahead - length - s_back
            if gap >= MIN_START_GAP_M:
                continue
            apart = f"{gap:.2f} m apart (bumper to bumper)" if gap >= 0 else f"overlapping by {-gap:.2f} m"
            where = f"{back} (front at {s_back:g} m) and {ahead} (front at {s_ahead:g} m, {length:g} m long) in lane {lane} start {apart}"
            if back_key == ahead_key == "frenet":
                key = "frenet.ego_spacing_m"
            elif back_key == ahead_key:
                key = f"{back_key}.spacing_m"
            else:
                key = ahead_key if back_key == "frenet" else back_key
            raise InputError(f"{where}; vehicles start at least {MIN_START_GAP_M:g} m apart: space them by at least their "
                             f"length plus {MIN_START_GAP_M:g} m", key=key)


def _check_stream(scenario: Scenario) -> None:
    """A stream runs for a time, its keys are the stream's (the fixed traffic's and the egos' start
    keep their defaults), its measuring points lie in order on the road, and the road can insert its inflow."""
    traffic, settings, inflow = scenario.traffic, scenario.frenet, scenario.traffic.inflow
    stream_only = "with traffic.inflow the vehicles are the stream's"
    for key, given in (("traffic.lanes", traffic.lanes not in (PAPER_TRAFFIC, ())), ("traffic.model", traffic.model != "constant"),
                       ("frenet.egos", settings.egos != 1)):  # the defaults (a resolved scenario writes them) apply to no vehicle
        if given:
            raise InputError(f"{stream_only} (SUMO's driver of the sumo_driver block, a share frenet.penetration.share of them egos): "
                             f"leave {key} out", key=key)
    if scenario.stop.distance_m is not None or scenario.stop.time_s is None:
        raise InputError(f"a traffic stream runs for a time: set stop.time_s (e.g. {inflow.duration_s:g}) and leave stop.distance_m out",
                         key="stop.distance_m" if scenario.stop.distance_m is not None else "stop.time_s")
    if settings.penetration is not None and scenario.algorithm == SUMO_ALGORITHM:
        raise InputError(f"the stream's non-automated vehicles are algorithm {SUMO_ALGORITHM} already (the sumo_driver block); name the "
                         f"automated vehicles' algorithm: one of {', '.join(a for a in ALGORITHMS if a != SUMO_ALGORITHM)}", key="algorithm")
    length = road_length_m(scenario, STREAM_ROAD)
    upstream, downstream, leave = _section(scenario)
    if leave > length - REACH_MARGIN_M + 1e-9:
        raise InputError(f"{leave:g} m is beyond {length - REACH_MARGIN_M:.0f} m, the {length:.0f} m road less the {REACH_MARGIN_M:.0f} m "
                         "the planner looks ahead", key="traffic.inflow.leave_at_m")
    if not upstream < downstream < leave:
        key = "traffic.inflow.upstream_m" if upstream >= downstream else "traffic.inflow.downstream_m"
        raise InputError(f"the measuring points must lie in order before the vehicles leave: upstream {upstream:g} m < downstream "
                         f"{downstream:g} m < leave_at_m {leave:g} m", key=key)
    driver, length_m = scenario.sumo_driver, scenario.vehicle_model.sumo.length_m
    if not isinstance(inflow.depart_speed, str) and inflow.depart_speed > settings.v_desired_mps + 1e-9:
        raise InputError(f"{inflow.depart_speed:g} m/s is above the drivers' desired speed frenet.v_desired_mps = "
                         f"{settings.v_desired_mps:g} m/s, SUMO's maximum for them", key="traffic.inflow.depart_speed")
    speed = settings.v_desired_mps if isinstance(inflow.depart_speed, str) else inflow.depart_speed
    capacity = insertion_capacity_vph(speed, length_m, driver.min_gap_m, driver.tau_s)
    if inflow.vehicles_per_hour_per_lane > capacity:
        how = "the desired speed" if isinstance(inflow.depart_speed, str) else "the depart speed"
        raise InputError(f"{inflow.vehicles_per_hour_per_lane:g} veh/h per lane is more than the road's start can insert: at most "
                         f"3600 v / (length + min_gap + v tau) = 3600 x {speed:g} / ({length_m:g} + {driver.min_gap_m:g} + {speed:g} x "
                         f"{driver.tau_s:g}) = {capacity:.0f} veh/h per lane ({how} v, vehicle {scenario.vehicle_model.name}, "
                         "sumo_driver's min_gap_m and tau_s)", key="traffic.inflow.vehicles_per_hour_per_lane")


def check(scenario: Scenario) -> None:
    """The run ends (a distance or a time); the desired speed is one the vehicle can drive;
    vehicles start on the highway without overlapping; the egos' drive (and the planner's look
    ahead) stays on it. A stream: :func:`_check_stream`."""
    stop = scenario.stop
    if scenario.seed is not None:
        raise InputError(f"on the highway SUMO's random seed is traffic.seed: set traffic: {{seed: {scenario.seed}}} instead",
                         key="seed")
    if scenario.reference.point_vehicles and not scenario.reference.circle_only:
        raise InputError("reference.point_vehicles tests points, not bodies: it needs reference.circle_only: true (the footprint "
                         "test compares the bodies)", key="reference.point_vehicles")
    if scenario.frenet.penetration is not None and scenario.traffic.inflow is None:
        raise InputError("a share of automated vehicles is a share of the traffic stream: set traffic.inflow too (the fixed "
                         "traffic of traffic.lanes has no automated vehicles)", key="frenet.penetration")
    if scenario.traffic.inflow is not None:
        if scenario.reference.chord_coordinate:
            raise InputError("reference.chord_coordinate drives the paper's fixed traffic at a constant rate along the chord "
                             "parameter; a traffic stream is SUMO's drivers: leave one of them out", key="reference.chord_coordinate")
        check_desired_speed(scenario, "frenet")
        _check_stream(scenario)
        return
    if stop.time_s is None and stop.distance_m is None:
        raise InputError("a frenet run ends after stop.distance_m along the road or after stop.time_s: set one (e.g. "
                         "stop: {distance_m: 2200})", key="stop")
    check_desired_speed(scenario, "frenet")
    settings = scenario.frenet
    last_start = max(ego_starts(scenario).values())
    length = road_length_m(scenario, KIND.road)
    if scenario.reference.chord_coordinate:  # positions in units of the chord parameter t
        if scenario.traffic.model != "constant":
            raise InputError("reference.chord_coordinate drives the traffic at a constant rate along the chord parameter: it needs "
                             f"traffic: {{model: constant}}, not {scenario.traffic.model!r}", key="reference.chord_coordinate")
        length = ChordRoad.of(network.road_geometry(KIND.road, slope_profiles.load(scenario.slope))).length_m
    if scenario.reference.plane_point_kinematics and not scenario.reference.chord_coordinate:
        raise InputError("reference.plane_point_kinematics differentiates the reference's table of its chord parameter t: it needs "
                         "reference.chord_coordinate: true", key="reference.plane_point_kinematics")
    last = {index: (lane, s_m) for _, lane, s_m, index in _traffic_starts(scenario.traffic)}  # each entry's last vehicle
    for index, (lane, s_m) in last.items():
        if s_m > length:
            raise InputError(f"the last of the {lane.count} vehicles would start at {s_m:.0f} m, beyond the {length:.0f} m highway",
                             key=f"traffic.lanes[{index}]")
    _check_start_gaps(scenario)
    by_time = math.inf if stop.time_s is None else settings.v_desired_mps * stop.time_s
    drive = min(by_time, stop.distance_m if stop.distance_m is not None else math.inf)
    reach = last_start + drive + REACH_MARGIN_M
    if reach > length:
        key = "stop.time_s" if drive == by_time else ("stop.distance_m" if settings.egos == 1 else "frenet.egos")
        how = f"{stop.time_s:g} s at the desired {settings.v_desired_mps:g} m/s" if drive == by_time else "its distance"
        raise InputError(f"the egos would drive to {reach:.0f} m (start, {how} and the {REACH_MARGIN_M:.0f} m the planner looks "
                         f"ahead), beyond the {length:.0f} m highway", key=key)


def expected_steps(scenario: Scenario) -> int:
    """Steps to drive the distance at the desired speed, or up to the time limit if that comes first."""
    stop, dt = scenario.stop, scenario.dt_s
    if stop.distance_m is None or scenario.traffic.inflow is not None:
        return stop.steps(dt)
    return stop.steps_within(int(np.ceil(stop.distance_m / scenario.frenet.v_desired_mps / dt)), dt)


KIND = Kind(
    name="frenet",
    summary="the paper's curved three-lane highway with traffic",
    road="three_lane",
    section=FrenetScenario,
    algorithms=ALGORITHMS,
    defaults={"algorithm": "EMATO-FM", "weights": "holistic", "slope": "rolling", "stop": {"distance_m": 2200.0}, "horizon_s": 5.0},
    extra_sections={"traffic": Traffic, "reference": FrenetReference},
    simulate=simulate,
    expected_steps=expected_steps,
    check=check,
    custom_network=False,
    needs_geometry=True,
    road_of=road_name,
    adapt_sweep=lambda base, sweep: with_baseline(sweep, PENETRATION_SHARE,
                                                  base.frenet.penetration is None or base.frenet.penetration.baseline),
)
