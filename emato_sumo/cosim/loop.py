"""The co-simulation loop: observe -> predict -> plan -> actuate -> record, every step.

One loop serves every kind. :func:`co_simulate` starts SUMO with a :class:`Simulation`'s
vehicles, hands the externally driven ones to their controllers and runs :func:`simulate`:
every step it records each controlled vehicle's state, lets every controller act
(:mod:`emato_sumo.cosim.controllers`), steps SUMO and observes again. The raw records become
the output contract's rows in :func:`emato_sumo.metrics.records.timeseries_frame`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, NamedTuple

from emato_sumo.core.callbacks import Progress
from emato_sumo.core.io import atomic_path
from emato_sumo.core.phases import lap
from emato_sumo.cosim.controllers import RECORDED, Controller, StepInfo
from emato_sumo.cosim.session import Departure, Insertion, SumoSession, VehicleType
from emato_sumo.cosim.world import World
from emato_sumo.world.geometry import RoadGeometry
from emato_sumo.world.network import EdgeChain


@dataclass(frozen=True)
class Entries:
    """Vehicles that enter during the run (a traffic stream). ``departures`` go into SUMO's
    route file; each vehicle SUMO inserts is observed from then on and driven and recorded by
    ``controller(world, vehicle_id)`` (called in SUMO's order of insertion, once the world
    observes it). A vehicle leaves the run once its front bumper has passed ``leave_at_m``
    along the road [m]: its state then is its last record and SUMO removes it."""

    departures: tuple[Departure, ...]
    controller: Callable[[World, str], Controller]
    leave_at_m: float


@dataclass(frozen=True)
class Simulation:
    """Everything one SUMO co-simulation needs.

    ``edges`` is the route every vehicle takes (positions along it are the insertions' and
    the world's ``s`` on a single-lane road); ``steps`` the most steps to run; ``stop(world,
    k)`` ends the run earlier; ``prepare(session)`` runs once after the insertion (watch
    neighbours, command traffic); ``road``: the multi-lane road geometry, when positions are
    Frenet coordinates (see :class:`~emato_sumo.cosim.world.World`); ``sumo_outputs``: SUMO's
    own output files to write (a name of :data:`~emato_sumo.cosim.session.SUMO_OUTPUTS` -> path);
    ``entries``: the vehicles that enter during the run (:class:`Entries`).
    """

    network: Path
    edges: EdgeChain
    vehicle_types: tuple[VehicleType, ...]
    insertions: tuple[Insertion, ...]
    controllers: tuple[Controller, ...]
    steps: int
    dt_s: float
    seed: int
    gui: bool = False
    stop: Callable[[World, int], bool] | None = None
    prepare: Callable[[SumoSession], None] | None = None
    road: RoadGeometry | None = None
    sumo_outputs: Mapping[str, Path] = field(default_factory=dict)
    entries: Entries | None = None


class State(NamedTuple):
    """A vehicle's state as SUMO shows it at ``time_s`` [s]: position ``s_m``, ``d_m`` [m] (along
    the route, or Frenet coordinates), speed [m/s], position ``x_m``, ``y_m``, ``z_m`` [m] and lane."""

    time_s: float
    s_m: float
    d_m: float
    v_mps: float
    x_m: float
    y_m: float
    z_m: float
    lane_index: int


RECORD_FIELDS = (*State._fields, *RECORDED, "v_next_mps", "sumo_fuel_mgps", "gap_m", "leader_id", "plan_error_m")
"""The fields of a record (:func:`step_record`), in order: the state at the start of the step, what
its controller reported, the speed after the step [m/s], SUMO's fuel rate over it [mg/s], the gap
[m] to the leader (front to front, or as the controller reported it), the leader's id and the
distance [m] from the position the plan had for the end of the step."""


def step_record(state: State, info: StepInfo, v_next_mps: float, sumo_fuel_mgps: float, gap_m: float, leader_id: str,
                plan_error_m: float) -> tuple:
    """One vehicle's record of one step: the values of :data:`RECORD_FIELDS` (a tuple: a record a
    vehicle and step is made a few hundred thousand times a run, and a tuple costs a fraction of a dict)."""
    return (*state, *info.record(), v_next_mps, sumo_fuel_mgps, gap_m, leader_id, plan_error_m)


@dataclass
class Observations:
    """Raw per-step observations: one record (:func:`step_record`) per vehicle and step, and the number of steps."""

    dt_s: float
    records: dict[str, list[tuple]] = field(default_factory=dict)
    steps: int = 0  # steps simulated
    FIELDS: ClassVar[tuple[str, ...]] = RECORD_FIELDS  # the names of a record's values

    def add(self, vehicle_id: str, record: tuple) -> None:
        """Append one step's record of a vehicle."""
        self.records.setdefault(vehicle_id, []).append(record)


@dataclass(frozen=True)
class SimulationResult:
    """What a co-simulation produced: the observations, the collisions SUMO reported per
    vehicle (steps) and SUMO's version."""

    observations: Observations
    collisions: dict[str, int]
    sumo_version: str
    sumo_only_collisions: dict[str, int] = field(default_factory=dict)  # reports whose bodies do not overlap
    controllers: tuple[Controller, ...] = ()  # every vehicle's controller, the entering vehicles' included


def co_simulate(simulation: Simulation, progress: Progress | None = None) -> SimulationResult:
    """Start SUMO with ``simulation``'s vehicles, run the loop, close SUMO. SUMO's own output
    files are written under temporary names and renamed once SUMO has closed them (removed
    when the run fails)."""
    with ExitStack() as files:
        outputs = {name: files.enter_context(atomic_path(path)) for name, path in simulation.sumo_outputs.items()}
        return _run_session(simulation, outputs, progress)


def _run_session(simulation: Simulation, outputs: Mapping[str, Path], progress: Progress | None) -> SimulationResult:
    lap("build", "planners and controllers")
    with SumoSession(simulation.network, simulation.edges, simulation.vehicle_types, simulation.insertions, simulation.dt_s,
                     simulation.gui, seed=simulation.seed, outputs=outputs,
                     departures=simulation.entries.departures if simulation.entries is not None else ()) as session:
        for controller in simulation.controllers:
            if controller.takes_control:
                session.take_control(controller.vehicle_id)
        if simulation.prepare is not None:
            simulation.prepare(session)
        lap("insert", f"{len(simulation.insertions)} vehicles")
        controllers = list(simulation.controllers)  # the entering vehicles' are added as they enter
        observed = simulate(session, controllers, simulation.steps, simulation.dt_s, simulation.stop, progress,
                            simulation.road, simulation.entries)
        lap("steps", f"{observed.steps} steps")
        return SimulationResult(observed, dict(session.collisions), session.sumo_version(), dict(session.sumo_only_collisions),
                                tuple(controllers))


def simulate(session: SumoSession, controllers: list[Controller], steps: int, dt_s: float,
             stop: Callable[[World, int], bool] | None = None, progress: Progress | None = None,
             road: RoadGeometry | None = None, entries: Entries | None = None) -> Observations:
    """Run up to ``steps`` steps (or until ``stop(world, k)``) and return the observations;
    the controllers of entering vehicles are appended to ``controllers``."""
    world = World(session, dt_s, {c.vehicle_id: c.initial_accel_mps2 for c in controllers}, road)
    observed = Observations(dt_s)
    if entries is not None:
        _enter(world, session, controllers, entries)  # those SUMO inserted in its first step
    k = -1
    for k in range(steps):
        if entries is not None:
            _leave(world, session, controllers, entries.leave_at_m, observed, k * dt_s)
        present = [c for c in controllers if c.vehicle_id in world.speed]  # recorded traffic may leave the road
        before = _states(world, present, k * dt_s)
        infos = {c.vehicle_id: c.act(world, k) for c in present}
        session.step()
        world.refresh()
        for c in present:
            vid = c.vehicle_id
            if vid not in world.speed:  # it left the road during the step
                continue
            info = infos[vid] or StepInfo()
            gap = world_gap(before, c.leader_id, vid) if info.gap_m is None else info.gap_m
            leader_id = c.leader_id if info.leader_id is None else info.leader_id
            plan_error = math.hypot(world.position[vid] - info.planned_s_m, world.lateral[vid] - info.planned_d_m)
            observed.add(vid, step_record(before[vid], info, world.speed[vid], world.sumo_fuel_mgps[vid], gap, leader_id or "", plan_error))
        if entries is not None:
            _enter(world, session, controllers, entries)
        if progress is not None:
            progress(k)
        if stop is not None and stop(world, k):
            break
    observed.steps = k + 1
    _add_final(world, [c for c in controllers if c.vehicle_id in world.speed], observed, (k + 1) * dt_s)
    return observed


def _add_final(world: World, controllers: Sequence[Controller], observed: Observations, time_s: float) -> None:
    """The last record of each of ``controllers``' vehicles: the state after its last step, where
    no step starts (so the distance and the fuel between its first and last record cover every step)."""
    final = _states(world, controllers, time_s)
    for c in controllers:
        gap = world_gap(final, c.leader_id, c.vehicle_id) if c.leader_id in final else math.nan
        observed.add(c.vehicle_id, step_record(final[c.vehicle_id], StepInfo(), math.nan, math.nan, gap, c.leader_id or "", math.nan))


def _enter(world: World, session: SumoSession, controllers: list[Controller], entries: Entries) -> None:
    """Observe the vehicles SUMO inserted in the last step and append their controllers."""
    for vehicle_id in session.departed():
        if vehicle_id in world.speed:  # inserted at the start: it has its controller
            continue
        world.add(vehicle_id)
        controller = entries.controller(world, vehicle_id)
        if controller.takes_control:
            session.take_control(vehicle_id)
        controllers.append(controller)


def _leave(world: World, session: SumoSession, controllers: Sequence[Controller], leave_at_m: float, observed: Observations,
           time_s: float) -> None:
    """The vehicles whose front bumper has passed ``leave_at_m`` [m]: their last record, then off the road."""
    leaving = [c for c in controllers if world.position.get(c.vehicle_id, -math.inf) >= leave_at_m]
    _add_final(world, leaving, observed, time_s)
    for c in leaving:
        session.remove(c.vehicle_id)
        world.forget(c.vehicle_id)


def _states(world: World, controllers: Sequence[Controller], time_s: float) -> dict[str, State]:
    """Each vehicle's state as SUMO shows it now (the record's state columns)."""
    states = {}
    for c in controllers:
        vid = c.vehicle_id
        x, y, z = world.xyz[vid]
        states[vid] = State(time_s, world.position[vid], world.lateral[vid], world.speed[vid], x, y, z, world.lane_index[vid])
    return states


def world_gap(before: dict[str, State], leader_id: str | None, vehicle_id: str) -> float:
    """Leader position minus own position at the start of the step [m] (front to front)."""
    if not leader_id:
        return float("nan")
    return before[leader_id].s_m - before[vehicle_id].s_m
