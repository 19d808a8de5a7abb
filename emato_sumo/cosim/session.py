"""A SUMO simulation embedded through libsumo (or traci + sumo-gui on request).

This is the only module that talks to SUMO. It writes the vehicle types and vehicles of a
run into a route file, starts SUMO with the settings exact external control needs (the
run's step, the ballistic position update so that SUMO's position equals the plan's,
collisions counted but not acted on, no teleports) and offers the few calls the
co-simulation needs. One SUMO simulation per process: libsumo is a singleton.
"""

from __future__ import annotations

import logging
import math
import os
import re
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import NamedTuple
from xml.etree import ElementTree
from xml.sax.saxutils import quoteattr

import numpy as np

from emato_sumo.core.io import scratch_dir
from emato_sumo.errors import InputError
from emato_sumo.world.geometry import boxes_overlap
from emato_sumo.world.network import EdgeChain

log = logging.getLogger(__name__)

SPEED_MODE_EXTERNAL = 0  # bypass every SUMO speed check: the planner owns the speed
LANE_CHANGE_MODE_NONE = 0
DEFAULT_LANE_CHANGE = "LC2013"  # SUMO's lane-change model without the sublane model
SUBLANE_MODEL = "SL2015"  # the lane-change model that needs SUMO's sublane model (and SUMO's default with it)
LATERAL_RESOLUTION_M = 0.8  # the sublane width when a vType uses it (SUMO's documented example value)
SUMO_OUTPUTS = {"fcd": "--fcd-output", "emission": "--emission-output", "collision": "--collision-output"}
"""SUMO's own output files a run can ask for (``output.sumo``), by name: the option that writes it."""


class VehicleReading(NamedTuple):
    """What SUMO reports of a vehicle after a step."""

    speed_mps: float
    xyz_m: tuple[float, float, float]  # front-bumper position
    heading_rad: float  # direction of travel [rad, counter-clockwise from +x]
    position_m: float  # front bumper along the route: its edge's start plus its lane position
    lane_index: int  # 0 = rightmost
    fuel_mgps: float  # SUMO's fuel consumption over the step (HBEFA/PHEM model of the vType)


@dataclass(frozen=True)
class VehicleType:
    """A SUMO vType. ``car_following`` and ``lane_change`` are SUMO's model names (Krauss and
    LC2013, SUMO's defaults, for externally driven vehicles); ``sigma`` is Krauss's driver
    imperfection (the other car-following models have none and ignore it). LC2013 is left to
    SUMO's default, which is SL2015 once a vType switches on the sublane model (LC2013 cannot
    run there)."""

    type_id: str
    length_m: float
    width_m: float
    emission_class: str
    max_speed_mps: float
    accel_mps2: float = 3.0
    decel_mps2: float = 5.0
    car_following: str = "Krauss"
    tau_s: float = 1.0
    min_gap_m: float = 0.0
    sigma: float = 0.0  # SUMO's driver imperfection (0: deterministic)
    lane_change: str = DEFAULT_LANE_CHANGE

    def xml(self) -> str:
        """The ``<vType>`` element."""
        return (
            f'<vType id={quoteattr(self.type_id)} length="{self.length_m:g}" width="{self.width_m:g}" '
            f'emissionClass={quoteattr(self.emission_class)} maxSpeed="{self.max_speed_mps:g}" '
            f'accel="{self.accel_mps2:g}" decel="{self.decel_mps2:g}" emergencyDecel="{max(self.decel_mps2, 9.0):g}" '
            f'carFollowModel={quoteattr(self.car_following)} tau="{self.tau_s:g}" minGap="{self.min_gap_m:g}" '
            f'sigma="{self.sigma:g}" {self._lane_change_xml()}speedFactor="1" speedDev="0"/>'
        )


    def _lane_change_xml(self) -> str:
        return "" if self.lane_change == DEFAULT_LANE_CHANGE else f"laneChangeModel={quoteattr(self.lane_change)} "


@dataclass(frozen=True)
class Insertion:
    """A vehicle placed at the start: position along the route [m], speed [m/s], lane index."""

    vehicle_id: str
    type_id: str
    position_m: float
    speed_mps: float
    lane: int = 0

    def xml(self, route_id: str, edges: EdgeChain) -> str:
        """The ``<vehicle>`` element on route ``route_id`` along ``edges`` (inserted at t = 0
        on the edge its position lies on, without SUMO's safety checks)."""
        edge_index, lane_position = edges.locate(self.position_m)
        return (
            f'<vehicle id={quoteattr(self.vehicle_id)} type={quoteattr(self.type_id)} route={quoteattr(route_id)} '
            f'depart="0" departEdge="{edge_index}" departPos="{lane_position:.6f}" departSpeed="{self.speed_mps:.6f}" '
            f'departLane="{self.lane}" insertionChecks="none"/>'
        )


@dataclass(frozen=True)
class Departure:
    """A vehicle that enters during the run at the road's start: its depart time [s] and
    SUMO's ``departLane`` and ``departSpeed`` (a lane index or number, or one of SUMO's rules
    such as ``free`` or ``max``). SUMO inserts it at ``depart_s`` or, while the lane's start
    is too crowded to insert it safely, later."""

    vehicle_id: str
    type_id: str
    depart_s: float
    depart_lane: str
    depart_speed: str

    def xml(self, route_id: str) -> str:
        """The ``<vehicle>`` element on route ``route_id`` (at the first edge's start, SUMO's default position)."""
        return (f'<vehicle id={quoteattr(self.vehicle_id)} type={quoteattr(self.type_id)} route={quoteattr(route_id)} '
                f'depart="{self.depart_s:.3f}" departLane={quoteattr(self.depart_lane)} departSpeed={quoteattr(self.depart_speed)}/>')


@dataclass(frozen=True)
class Neighbour:
    """A vehicle near an ego: front-bumper position ``(x, y)`` [m], heading [rad, counter-clockwise
    from +x], speed [m/s], lane index, length and width [m]."""

    vehicle_id: str
    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    lane: int
    length_m: float
    width_m: float


def _heading_rad(sumo_angle_deg: float) -> float:
    """SUMO's angle (degrees clockwise from north) as a heading [rad, counter-clockwise from +x]."""
    return math.radians(90.0 - sumo_angle_deg)


def check_display() -> None:
    """Raise :class:`InputError` unless an X server answers on ``$DISPLAY`` (sumo-gui needs one;
    without it traci would retry for a minute). Connects to the server's socket, nothing more."""
    display = os.environ.get("DISPLAY", "").strip()
    if not display:
        raise InputError("needs a display: DISPLAY is not set (run under an X session or Xvfb)", source="--gui")
    match = re.fullmatch(r"(?:(?P<host>[^:]*)/)?(?P<hostname>[^:]*):(?P<number>\d+)(?:\.\d+)?", display)
    if match is None:
        raise InputError(f"needs a display: DISPLAY={display!r} is not of the form [host]:number[.screen]", source="--gui")
    host, number = match.group("hostname"), int(match.group("number"))
    addresses = ([(socket.AF_UNIX, f"\0/tmp/.X11-unix/X{number}"), (socket.AF_UNIX, f"/tmp/.X11-unix/X{number}")]
                 if host in ("", "unix") else [(socket.AF_INET, (host, 6000 + number))])
    for family, address in addresses:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.settimeout(2.0)
            try:
                probe.connect(address)
                return
            except OSError:
                continue
    hint = f" (start one, e.g. Xvfb :{number} &)" if host in ("", "unix") else ""
    raise InputError(f"needs a display: no X server answers on DISPLAY={display}{hint}", source="--gui")


def _sumo_module(gui: bool) -> ModuleType:
    if not gui:
        import libsumo

        return libsumo
    check_display()
    import traci

    return traci


class SumoSession:
    """One running SUMO simulation with the run's vehicles inserted (a context manager)."""

    def __init__(
        self,
        network: Path,
        edges: EdgeChain,
        types: list[VehicleType],
        insertions: list[Insertion],
        dt_s: float,
        gui: bool = False,
        *,
        seed: int,
        outputs: Mapping[str, Path] | None = None,
        departures: tuple[Departure, ...] = (),
    ):
        """Every vehicle drives along ``edges`` (the route; positions along it are its edges'
        starts plus the lane positions). ``seed`` is SUMO's random seed (the scenario's, see
        :data:`~emato_sumo.kinds.base.DEFAULT_SEED`); ``outputs`` maps names of
        :data:`SUMO_OUTPUTS` to the files SUMO writes them to; ``departures``: the vehicles
        that enter later (in the order of their depart times)."""
        import sumolib

        self.dt_s, self.edges = dt_s, edges
        self._sumo = _sumo_module(gui)
        self._workdir = scratch_dir("sumo")
        routes = Path(self._workdir.name) / "run.rou.xml"
        route_id = "route"
        body = ([t.xml() for t in types] + [f'<route id="{route_id}" edges="{" ".join(edges.edge_ids)}"/>']
                + [v.xml(route_id, edges) for v in insertions]
                + [v.xml(route_id) for v in sorted(departures, key=lambda v: v.depart_s)])
        routes.write_text("<routes>\n    " + "\n    ".join(body) + "\n</routes>\n")
        command = [
            sumolib.checkBinary("sumo-gui" if gui else "sumo"),
            "--net-file", str(network),
            "--route-files", str(routes),
            "--step-length", f"{dt_s:g}",
            "--step-method.ballistic", "true",
            "--collision.mingap-factor", "0",
            "--collision.action", "warn",
            "--collision.check-junctions", "true",
            "--time-to-teleport", "-1",
            "--seed", str(seed),
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]
        if any(t.lane_change == SUBLANE_MODEL for t in types):
            command += ["--lateral-resolution", f"{LATERAL_RESOLUTION_M:g}"]
        for name, path in (outputs or {}).items():
            command += [SUMO_OUTPUTS[name], str(path)]
        log.info("starting %s (%d vehicles to insert)", " ".join(command), len(insertions))
        self._sumo.start(command)
        self._sumo.simulationStep()  # inserts the vehicles (they move from the next step on)
        problem = self._misplaced(insertions)
        if problem:
            self.close()
            raise RuntimeError(problem)
        self.collisions: dict[str, int] = {}  # reports whose two bodies overlap in the plane (true geometry)
        self.sumo_only_collisions: dict[str, int] = {}  # reports where they do not (see :meth:`step`)
        self._overlapping: set[tuple[str, str]] = set()  # the pairs SUMO reported in the last step
        self._watched: dict[str, None] = {}  # the vehicles whose neighbours are watched (a context subscription), in order

    def _misplaced(self, insertions: list[Insertion]) -> str:
        """What went wrong with the insertion ("" when every vehicle is where it was asked to be:
        SUMO moves a position beyond the lane to its end without complaint)."""
        present = set(self._sumo.vehicle.getIDList())
        missing = sorted({v.vehicle_id for v in insertions} - present)
        if missing:
            return f"SUMO did not insert {missing}"
        vehicle = self._sumo.vehicle
        for v in insertions:
            placed = self.edges.start_m(vehicle.getRoadID(v.vehicle_id)) + vehicle.getLanePosition(v.vehicle_id)
            if abs(placed - v.position_m) > 1e-3:
                return f"SUMO placed {v.vehicle_id} at {placed:.3f} m instead of {v.position_m:.3f} m (beyond the road?)"
        return ""

    # -- lifecycle ----------------------------------------------------------------------------

    def close(self) -> None:
        """Stop SUMO and remove the run's temporary files."""
        try:
            self._sumo.close()
        finally:
            self._workdir.cleanup()

    def __enter__(self) -> "SumoSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def step(self) -> None:
        """Advance one step and count the collisions SUMO reports for each vehicle involved
        (once per collision, however many steps the overlap lasts).

        A report counts as a collision when the two bodies (rectangles behind the front
        bumpers, SUMO's positions, headings and sizes) overlap in the plane; otherwise as a
        SUMO-only report: on a curved multi-lane edge each lane's positions run along its own
        shape, and a body straddling a lane boundary is compared with the other lane's
        vehicles at misaligned positions (frenet_3lane.yaml: the truck at d = 2.1 m, a car
        5.7 m ahead of its front bumper in lane 1; lane 2's position of the truck is 5.7 m
        ahead of its position along the reference line there)."""
        self._sumo.simulationStep()
        overlapping = {(c.collider, c.victim) for c in self._sumo.simulation.getCollisions()}  # every step of an overlap
        for pair in overlapping - self._overlapping:  # one report per collision
            counts = self.collisions if self._bodies_overlap(*pair) else self.sumo_only_collisions
            for vehicle_id in pair:
                counts[vehicle_id] = counts.get(vehicle_id, 0) + 1
        self._overlapping = overlapping

    def _bodies_overlap(self, first: str, second: str) -> bool:
        """Whether the two vehicles' bodies overlap in the plane now (True when one has left)."""
        vehicle = self._sumo.vehicle
        try:
            bodies = [(vehicle.getPosition(v), _heading_rad(vehicle.getAngle(v)), vehicle.getLength(v), vehicle.getWidth(v))
                      for v in (first, second)]
        except self._sumo.TraCIException:
            return True
        (front_a, heading_a, length_a, width_a), (front_b, heading_b, length_b, width_b) = bodies
        return bool(boxes_overlap(front_a, heading_a, length_a, width_a, np.array([front_b]), np.array([heading_b]),
                                  np.array([length_b]), np.array([width_b]))[0])

    # -- control ------------------------------------------------------------------------------

    def take_control(self, vehicle_id: str) -> None:
        """The vehicle follows commanded speeds exactly and never changes lane by itself."""
        self._sumo.vehicle.setSpeedMode(vehicle_id, SPEED_MODE_EXTERNAL)
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, LANE_CHANGE_MODE_NONE)

    def command_speed(self, vehicle_id: str, speed_mps: float) -> None:
        """Speed at the end of the next step [m/s]."""
        self._sumo.vehicle.setSpeed(vehicle_id, speed_mps)

    def move_to(self, vehicle_id: str, x_m: float, y_m: float, heading_rad: float, lane: int) -> None:
        """Place the front bumper at ``(x, y)`` [m] with direction of travel ``heading_rad``
        [rad, counter-clockwise from +x] on lane ``lane`` at the next step (exact position,
        SUMO does not snap it to the lane centre)."""
        angle_deg = 90.0 - math.degrees(heading_rad)  # the inverse of _heading_rad
        self._sumo.vehicle.moveToXY(vehicle_id, self._edge_of(vehicle_id), lane, x_m, y_m, angle_deg, keepRoute=2)

    def change_type(self, vehicle_id: str, type_id: str) -> None:
        """From now on the vehicle is of vType ``type_id`` (one of the run's)."""
        self._sumo.vehicle.setType(vehicle_id, type_id)

    def remove(self, vehicle_id: str) -> None:
        """Take the vehicle off the road now (it is no longer reported; its subscriptions end)."""
        vehicle = self._sumo.vehicle
        vehicle.unsubscribe(vehicle_id)
        if vehicle_id in self._watched:
            vehicle.unsubscribeContext(vehicle_id, self._sumo.constants.CMD_GET_VEHICLE_VARIABLE, 0.0)
            del self._watched[vehicle_id]
        vehicle.remove(vehicle_id, self._sumo.constants.REMOVE_ARRIVED)

    def _edge_of(self, vehicle_id: str) -> str:
        return self._sumo.vehicle.getRoadID(vehicle_id)

    def watch_neighbours(self, vehicle_id: str, ahead_m: float, behind_m: float) -> None:
        """From now on, :meth:`neighbours` reports the vehicles on the vehicle's own and the two
        lanes either side, from ``behind_m`` behind to ``ahead_m`` ahead of it (along the lanes)."""
        constants = self._sumo.constants
        variables = [constants.VAR_POSITION, constants.VAR_SPEED, constants.VAR_ANGLE, constants.VAR_LANE_INDEX,
                     constants.VAR_LENGTH, constants.VAR_WIDTH]
        self._sumo.vehicle.subscribeContext(vehicle_id, constants.CMD_GET_VEHICLE_VARIABLE, max(ahead_m, behind_m) + 50.0, variables)
        self._sumo.vehicle.addSubscriptionFilterLanes([-2, -1, 0, 1, 2], noOpposite=True, downstreamDist=ahead_m, upstreamDist=behind_m)
        self._watched[vehicle_id] = None

    def watched(self) -> list[str]:
        """The vehicles whose neighbours are watched (:meth:`watch_neighbours`), in the order they were first watched."""
        return list(self._watched)

    def neighbours(self, vehicle_id: str) -> list[Neighbour]:
        """The vehicles :meth:`watch_neighbours` covers, as of the last step (the vehicle itself excluded)."""
        constants = self._sumo.constants
        found = []
        for other, values in self._sumo.vehicle.getContextSubscriptionResults(vehicle_id).items():
            if other == vehicle_id:
                continue
            x, y = values[constants.VAR_POSITION]
            found.append(Neighbour(other, x, y, _heading_rad(values[constants.VAR_ANGLE]), values[constants.VAR_SPEED],
                                   values[constants.VAR_LANE_INDEX], values[constants.VAR_LENGTH], values[constants.VAR_WIDTH]))
        return found

    # -- observation --------------------------------------------------------------------------

    def length_m(self, vehicle_id: str) -> float:
        """The vehicle's length [m]."""
        return self._sumo.vehicle.getLength(vehicle_id)

    def departed(self) -> list[str]:
        """The vehicles SUMO inserted in the last step, in SUMO's order of insertion."""
        return list(self._sumo.simulation.getDepartedIDList())

    def leader(self, vehicle_id: str, within_m: float) -> str:
        """The vehicle ahead in ``vehicle_id``'s lane (and the lanes it continues on) within
        ``within_m`` [m] as SUMO sees it now, or "" when there is none."""
        found = self._sumo.vehicle.getLeader(vehicle_id, within_m)
        return found[0] if found and found[0] else ""

    def track(self, vehicle_id: str) -> None:
        """From now on, :meth:`reading` reports the vehicle (one SUMO call instead of six)."""
        constants = self._sumo.constants
        self._sumo.vehicle.subscribe(vehicle_id, [constants.VAR_SPEED, constants.VAR_POSITION3D, constants.VAR_ANGLE,
                                                  constants.VAR_ROAD_ID, constants.VAR_LANEPOSITION, constants.VAR_LANE_INDEX,
                                                  constants.VAR_FUELCONSUMPTION])

    def reading(self, vehicle_id: str) -> VehicleReading | None:
        """The tracked vehicle as of the last step (see :meth:`track`); ``None`` once it has
        left the simulation (reached the end of the road)."""
        values = self._sumo.vehicle.getSubscriptionResults(vehicle_id)
        if not values:
            return None
        constants = self._sumo.constants
        position = self.edges.start_m(values[constants.VAR_ROAD_ID]) + values[constants.VAR_LANEPOSITION]
        return VehicleReading(values[constants.VAR_SPEED], values[constants.VAR_POSITION3D], _heading_rad(values[constants.VAR_ANGLE]),
                              position, values[constants.VAR_LANE_INDEX], values[constants.VAR_FUELCONSUMPTION])

    def vehicle_type(self, vehicle_id: str) -> VehicleType:
        """The vType of ``vehicle_id`` as SUMO holds it: its values from the vehicletype getters
        (``sigma`` is -1 for a car-following model without driver imperfection), the two model
        names, which no getter reports, from SUMO's saved state."""
        get = self._sumo.vehicletype
        type_id = self._sumo.vehicle.getTypeID(vehicle_id)
        state = Path(self._workdir.name) / "state.xml"
        self._sumo.simulation.saveState(str(state))
        element = ElementTree.parse(state).getroot().find(f"vType[@id={quoteattr(type_id)}]")
        return VehicleType(type_id, get.getLength(type_id), get.getWidth(type_id), get.getEmissionClass(type_id), get.getMaxSpeed(type_id),
                           get.getAccel(type_id), get.getDecel(type_id), element.get("carFollowModel", "Krauss"), get.getTau(type_id),
                           get.getMinGap(type_id), get.getImperfection(type_id), element.get("laneChangeModel", DEFAULT_LANE_CHANGE))

    def sumo_version(self) -> str:
        """SUMO's version string."""
        return self._sumo.getVersion()[1]
