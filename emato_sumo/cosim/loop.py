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
from emato_sumo.cosim.session import Insertion, SumoSession, VehicleType
from emato_sumo.cosim.world import World
from emato_sumo.world.geometry import RoadGeometry
from emato_sumo.world.network import EdgeChain


@dataclass(frozen=True)
class Simulation:
    """Everything one SUMO co-simulation needs.

    ``edges`` is the route every vehicle takes (positions along it are the insertions' and
    the world's ``s`` on a single-lane road); ``steps`` the most steps to run; ``stop(world,
    k)`` ends the run earlier; ``prepare(session)`` runs once after the insertion (watch
    neighbours, command traffic); ``road``: the multi-lane road geometry, when positions are
    Frenet coordinates (see :class:`~emato_sumo.cosim.world.World`); ``sumo_outputs``: SUMO's
    own output files to write (a name of :data:`~emato_sumo.cosim.session.SUMO_OUTPUTS` -> path).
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
                     simulation.gui, seed=simulation.seed, outputs=outputs) as session:
        for controller in simulation.controllers:
            if controller.takes_control:
                session.take_control(controller.vehicle_id)
        if simulation.prepare is not None:
            simulation.prepare(session)
        lap("insert", f"{len(simulation.insertions)} vehicles")
        observed = simulate(session, simulation.controllers, simulation.steps, simulation.dt_s, simulation.stop, progress,
                            simulation.road)
        lap("steps", f"{observed.steps} steps")
        return SimulationResult(observed, dict(session.collisions), session.sumo_version(), dict(session.sumo_only_collisions))


def simulate(session: SumoSession, controllers: Sequence[Controller], steps: int, dt_s: float,
             stop: Callable[[World, int], bool] | None = None, progress: Progress | None = None,
             road: RoadGeometry | None = None) -> Observations:
    """Run up to ``steps`` steps (or until ``stop(world, k)``) and return the observations."""
    world = World(session, dt_s, {c.vehicle_id: c.initial_accel_mps2 for c in controllers}, road)
    observed = Observations(dt_s)
    k = -1
    for k in range(steps):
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
        if progress is not None:
            progress(k)
        if stop is not None and stop(world, k):
            break
    observed.steps = k + 1
    present = [c for c in controllers if c.vehicle_id in world.speed]
    final = _states(world, present, (k + 1) * dt_s)
    # The last record: the state after the last step, where no step starts (so the distance and
    # the fuel between the first and the last record cover every step).
    for c in present:
        gap = world_gap(final, c.leader_id, c.vehicle_id) if c.leader_id in final else math.nan
        observed.add(c.vehicle_id, step_record(final[c.vehicle_id], StepInfo(), math.nan, math.nan, gap, c.leader_id or "", math.nan))
    return observed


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
