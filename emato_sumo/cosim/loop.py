"""The co-simulation loop: observe -> predict -> plan -> actuate -> record, every step.

Controllers decide each vehicle's motion for the next step from what SUMO shows now:
drive-cycle leaders replay their cycle, planned egos run their planner and execute the
plan's first step (decision 3), SUMO-driven egos leave the step to SUMO's car following,
and highway egos (:mod:`emato_sumo.cosim.highway`) plan among the neighbours SUMO reports
and are placed on the plan's next point. The loop observes every vehicle before the step,
lets every controller act, steps SUMO and observes again; :func:`build_timeseries` turns
the observations into the output contract's rows with the shared physics (decision 2).
One loop serves every kind: on the highway positions are Frenet coordinates (``road``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from emato_sumo.cosim.session import SumoSession
from emato_sumo.cycles import LeaderProfile
from emato_sumo.geometry import RoadGeometry
from emato_sumo.planning.emato import SlopeLookup
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.types import (
    EgoState,
    Plan,
    Prediction,
    constant_acceleration_prediction,
)
from emato_sumo.vehicles import VehicleModel


@dataclass
class StepInfo:
    """What a planned ego's controller reports for one step."""

    solve_ms: float = float("nan")
    iterations: int = 0
    status: str = ""
    fallback: bool = False
    planned_s_m: float = float("nan")  # where the plan puts the vehicle after the step
    planned_d_m: float = 0.0
    closest_m: float = float("nan")  # centre distance to the nearest other vehicle now
    gap_m: float | None = None  # bumper gap to the vehicle ahead, when the controller knows it
    leader_id: str | None = None
    overlap: bool = False  # the body overlaps another vehicle's now (true geometry)
    plan_ms: float = float("nan")  # time spent generating and checking candidates


class World:
    """SUMO's current state as the controllers see it: positions, speeds, accelerations.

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
        for vid in vehicle_ids:
            reading = self.session.reading(vid)
            self.speed[vid], self.xyz[vid], self.lane_index[vid] = reading.speed_mps, reading.xyz_m, reading.lane_index
            self.sumo_fuel_mgps[vid] = reading.fuel_mgps
            if self.road is None:
                self.position[vid], self.lateral[vid] = reading.lane_position_m, 0.0
        if self.road is None:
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

    def predict(self, vehicle_id: str, n: int) -> Prediction:
        """Constant-acceleration prediction of a vehicle over ``n`` samples (decision 7)."""
        return constant_acceleration_prediction(self.position[vehicle_id], self.speed[vehicle_id], self.accel[vehicle_id], n, self.dt_s)


class CycleLeader:
    """Replays a drive cycle: commands the cycle's speed of the next sample every step."""

    role = "leader"

    def __init__(self, vehicle_id: str, profile: LeaderProfile):
        self.vehicle_id, self.profile = vehicle_id, profile
        self.algorithm = f"cycle:{profile.name}"
        self.leader_id: str | None = None
        self.initial_accel = float(profile.a_mps2[0])

    def act(self, world: World, k: int) -> StepInfo | None:
        world.session.command_speed(self.vehicle_id, float(self.profile.v_mps[k + 1]))
        return None


class PlannedEgo:
    """An ego driven by a planner: ``planner.plan(ego, leader prediction, slope) -> Plan``."""

    role = "ego"

    def __init__(self, vehicle_id: str, algorithm: str, vehicle: VehicleModel, planner, horizon: int,
                 slope: SlopeLookup, leader_id: str | None, initial_accel: float = 0.0):
        self.vehicle_id, self.algorithm, self.vehicle, self.planner = vehicle_id, algorithm, vehicle, planner
        self.horizon, self.slope, self.leader_id = horizon, slope, leader_id
        self.initial_accel = initial_accel
        self._accel = initial_accel  # the plan-integrated acceleration state (decision 3)
        self._applied: float | None = None

    def act(self, world: World, k: int) -> StepInfo:
        ego = EgoState(world.position[self.vehicle_id], world.speed[self.vehicle_id], self._accel)
        leader = world.predict(self.leader_id, self.horizon + 1) if self.leader_id else None
        plan: Plan = self.planner.plan(ego, leader, self.slope)
        state, self._applied, _ = execute_first_step(ego, plan, self._applied, self.vehicle.limits.jerk_max_mps3, world.dt_s)
        self._accel = state.a_mps2
        world.session.command_speed(self.vehicle_id, state.v_mps)
        return StepInfo(plan.solve_ms, plan.iterations, plan.status, plan.fallback, state.s_m)


class SumoDrivenEgo:
    """An ego driven by SUMO's own car-following model (recorded and scored the same way)."""

    role = "ego"

    def __init__(self, vehicle_id: str, algorithm: str, leader_id: str | None):
        self.vehicle_id, self.algorithm, self.leader_id = vehicle_id, algorithm, leader_id
        self.initial_accel = 0.0

    def act(self, world: World, k: int) -> StepInfo | None:
        return None


@dataclass
class Observations:
    """Raw per-step observations: one record (field name -> value) per vehicle and step."""

    dt_s: float
    records: dict[str, list[dict]] = field(default_factory=dict)

    def add(self, vehicle_id: str, record: dict) -> None:
        """Append one step's record of a vehicle."""
        self.records.setdefault(vehicle_id, []).append(record)

    def table(self, vehicle_id: str) -> pd.DataFrame:
        """A vehicle's records as columns."""
        return pd.DataFrame.from_records(self.records[vehicle_id])


def simulate(
    session: SumoSession,
    controllers: Sequence,
    steps: int,
    dt_s: float,
    stop: Callable[[World, int], bool] | None = None,
    progress: Callable[[int], None] | None = None,
    road: RoadGeometry | None = None,
) -> Observations:
    """Run up to ``steps`` steps (or until ``stop(world, k)``) and return the observations.

    ``road``: the multi-lane road geometry, when positions are Frenet coordinates (see :class:`World`).
    """
    world = World(session, dt_s, {c.vehicle_id: c.initial_accel for c in controllers}, road)
    observed = Observations(dt_s)
    for k in range(steps):
        before = {}
        for c in controllers:
            vid = c.vehicle_id
            x, y, z = world.xyz[vid]
            before[vid] = dict(time_s=k * dt_s, s_m=world.position[vid], d_m=world.lateral[vid], v_mps=world.speed[vid],
                               x_m=x, y_m=y, z_m=z, lane_index=world.lane_index[vid])
        infos = {c.vehicle_id: c.act(world, k) for c in controllers}
        session.step()
        world.refresh()
        for c in controllers:
            vid = c.vehicle_id
            info = infos[vid] or StepInfo()
            gap = world_gap(before, c.leader_id, vid) if info.gap_m is None else info.gap_m
            leader_id = c.leader_id if info.leader_id is None else info.leader_id
            plan_error = np.hypot(world.position[vid] - info.planned_s_m, world.lateral[vid] - info.planned_d_m)
            record = before[vid]
            record.update(v_next_mps=world.speed[vid], sumo_fuel_mgps=world.sumo_fuel_mgps[vid], gap_m=gap,
                          leader_id=leader_id or "", closest_m=info.closest_m, overlap=info.overlap, plan_ms=info.plan_ms,
                          solve_ms=info.solve_ms, solver_iterations=info.iterations, solver_status=info.status,
                          fallback=info.fallback, plan_error_m=plan_error)
            observed.add(vid, record)
        if progress is not None:
            progress(k)
        if stop is not None and stop(world, k):
            break
    return observed


def world_gap(before: dict[str, dict], leader_id: str | None, vehicle_id: str) -> float:
    """Leader position minus own position at the start of the step [m] (front to front)."""
    if not leader_id:
        return float("nan")
    return before[leader_id]["s_m"] - before[vehicle_id]["s_m"]


def build_timeseries(
    observed: Observations,
    controllers: Sequence,
    vehicle: VehicleModel,
    slope: SlopeLookup,
    run_id: str,
    cycle: str,
) -> pd.DataFrame:
    """The output contract's rows from the observations, with the shared physics.

    Acceleration = SUMO's realised speed change over the step; jerk = its change (0 first);
    fuel rate at the start of the step by the vehicle's executed-motion accounting
    (``a_t = max(0, a + a_r)`` and the idle clamp, or the fuel cut of fitted SUMO classes);
    ``fuel_ml`` = fuel used before the row's time (forward Euler, decision 2).
    """
    frames = []
    dt = observed.dt_s
    for c in controllers:
        data = {key: column.to_numpy() for key, column in observed.table(c.vehicle_id).items()}
        v = data["v_mps"]
        a = (data["v_next_mps"] - v) / dt
        jerk = np.concatenate(([0.0], np.diff(a) / dt))
        theta = slope(data["s_m"])
        a_t, a_b, a_r = vehicle.traction_brake(v, a, theta)
        rate = vehicle.executed_fuel_rate(v, a, theta)
        frame = pd.DataFrame({
            "run_id": run_id, "cycle": cycle, "time_s": np.round(data["time_s"], 9), "vehicle_id": c.vehicle_id,
            "role": c.role, "algorithm": c.algorithm, "lane_index": data["lane_index"], "s_m": data["s_m"],
            "d_m": data["d_m"], "x_m": data["x_m"], "y_m": data["y_m"], "z_m": data["z_m"], "v_mps": v, "a_mps2": a,
            "jerk_mps3": jerk, "a_traction_mps2": a_t, "a_brake_mps2": a_b, "a_resist_mps2": a_r, "slope_rad": theta,
            "fuel_rate_mlps": rate, "fuel_ml": np.concatenate(([0.0], np.cumsum(rate[:-1] * dt))),
            "sumo_fuel_mgps": data["sumo_fuel_mgps"], "gap_m": data["gap_m"], "leader_id": data["leader_id"],
            "closest_m": data["closest_m"], "overlap": data["overlap"], "plan_ms": data["plan_ms"],
            "solve_ms": data["solve_ms"], "solver_iterations": data["solver_iterations"],
            "solver_status": data["solver_status"], "fallback": data["fallback"],
            "plan_error_m": data["plan_error_m"],
        })
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)
