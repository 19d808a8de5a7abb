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

import numpy as np

from emato_sumo.core.callbacks import Progress
from emato_sumo.core.io import atomic_path
from emato_sumo.core.phases import lap
from emato_sumo.cosim.controllers import Controller, StepInfo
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


@dataclass
class Observations:
    """Raw per-step observations: one record (field name -> value) per vehicle and step, and the number of steps."""

    dt_s: float
    records: dict[str, list[dict]] = field(default_factory=dict)
    steps: int = 0  # steps simulated

    def add(self, vehicle_id: str, record: dict) -> None:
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
            record = before[vid]
            record.update(info.record(), v_next_mps=world.speed[vid], sumo_fuel_mgps=world.sumo_fuel_mgps[vid], gap_m=gap,
                          leader_id=leader_id or "", plan_error_m=plan_error)
            observed.add(vid, record)
        if progress is not None:
            progress(k)
        if stop is not None and stop(world, k):
            break
    observed.steps = k + 1
    present = [c for c in controllers if c.vehicle_id in world.speed]
    final = _states(world, present, (k + 1) * dt_s)
    for c in present:
        record = final[c.vehicle_id]
        gap = world_gap(final, c.leader_id, c.vehicle_id) if c.leader_id in final else float("nan")
        record.update(FINAL_RECORD, gap_m=gap, leader_id=c.leader_id or "")
        observed.add(c.vehicle_id, record)
    return observed


# The last record of every vehicle: its state after the last step, where no step starts (so
# the distance and the fuel between the first and the last record cover every step).
FINAL_RECORD = StepInfo().record() | dict(v_next_mps=np.nan, sumo_fuel_mgps=np.nan, plan_error_m=np.nan)


def _states(world: World, controllers: Sequence[Controller], time_s: float) -> dict[str, dict]:
    """Each vehicle's state as SUMO shows it now (the record's state columns)."""
    states = {}
    for c in controllers:
        vid = c.vehicle_id
        x, y, z = world.xyz[vid]
        states[vid] = dict(time_s=time_s, s_m=world.position[vid], d_m=world.lateral[vid], v_mps=world.speed[vid],
                           x_m=x, y_m=y, z_m=z, lane_index=world.lane_index[vid])
    return states


def world_gap(before: dict[str, dict], leader_id: str | None, vehicle_id: str) -> float:
    """Leader position minus own position at the start of the step [m] (front to front)."""
    if not leader_id:
        return float("nan")
    return before[leader_id]["s_m"] - before[vehicle_id]["s_m"]
