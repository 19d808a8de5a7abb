"""Running scenarios: one run = one SUMO co-simulation per drive cycle, then the CSVs.

``results/<scenario>/<run_id>/`` receives ``scenario.yaml`` (the fully resolved scenario
plus SUMO version, emission class and seed), ``timeseries.csv`` and ``summary.csv``; a
sweep also writes ``results/<scenario>/summary.csv`` with every run's rows.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from emato_sumo import cycles, network, road, vehicles
from emato_sumo.cosim.highway import FrenetEgo
from emato_sumo.cosim.loop import (
    CycleLeader,
    PlannedEgo,
    SumoDrivenEgo,
    build_timeseries,
    simulate,
)
from emato_sumo.cosim.session import Insertion, SumoSession, VehicleType
from emato_sumo.errors import InputError
from emato_sumo.geometry import RoadGeometry
from emato_sumo.planning.acc import AccSpacing, EmatoAcc, QuinticAcc
from emato_sumo.planning.frenet import FrenetConfig, FrenetState, QuinticFrenetPlanner
from emato_sumo.planning.frenet_emato import EmatoFrenet, HighwayPolicy
from emato_sumo.planning.png import (
    EmatoPng,
    Segment,
    SegmentedPlanner,
    cruise_plan,
    energy_quintic,
)
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.io import write_csv_atomic, write_text_atomic
from emato_sumo.results import SUMMARY_COLUMNS, concatenate_summaries, ego_summary
from emato_sumo.scenario import Run, Scenario, ScenarioFile
from emato_sumo.vehicles import VehicleModel

log = logging.getLogger(__name__)

PNG_START_M = 100.0
DEFAULT_SEED = 42
FRENET_MAX_STEPS_FACTOR = 4  # a highway run stops after this many times its nominal duration
FRENET_REACH_MARGIN_M = 150.0  # candidates end up to v_d T + 50 m ahead of the ego
SUMO_DRIVEN = {"SUMO-IDM": "IDM", "SUMO-ACC": "ACC"}
TRAFFIC_EMISSION_CLASS = "HBEFA4/PC_petrol_Euro-4"
TRAFFIC_SIGMA = 0.5  # SUMO's default driver imperfection, for traffic driven by SUMO's models
Progress = Callable[[int], None]


@dataclass(frozen=True)
class RoadContext:
    """The network of a run and the slope read back from it (by lane position)."""

    network: Path
    slope: Callable[[np.ndarray], np.ndarray]
    length_m: float


def road_context(scenario: Scenario) -> RoadContext:
    """The network (standard, custom, or built for a CSV profile) and its slope look-up."""
    kind = "three_lane" if scenario.kind == "frenet" else "single_lane"
    if scenario.network is not None:
        net = Path(scenario.network)
    elif scenario.slope in road.PROFILE_NAMES:
        net = network.network_path(kind, scenario.slope)
        if not net.is_file():
            net = network.build_network(network.road_geometry(kind, road.named(scenario.slope)), net)
    else:
        profile = road.load(scenario.slope)
        net = network.cached_network(kind, profile)
    lane = network.lane_slope_profile(net, network.reference_lane_id(kind))
    return RoadContext(net, lane.slope_rad_held, lane.length_m)


def vehicle_type(model: VehicleModel, type_id: str, car_following: str = "Krauss", spacing: AccSpacing | None = None) -> VehicleType:
    """The SUMO vType of a vehicle model; SUMO-driven egos get the ACC spacing as IDM/ACC
    parameters (time gap ``tau`` = headway, ``minGap`` = d_min minus the leader's length)."""
    limits = model.limits
    if car_following == "Krauss":
        return VehicleType(type_id, model.sumo.length_m, model.sumo.width_m, model.sumo.emission_class, 60.0)
    return VehicleType(
        type_id, model.sumo.length_m, model.sumo.width_m, model.sumo.emission_class, limits.v_mps[1],
        accel_mps2=limits.a_mps2[1], decel_mps2=-limits.a_mps2[0], car_following=car_following,
        tau_s=spacing.time_headway_s, min_gap_m=max(spacing.d_min_m - model.sumo.length_m, 0.0),
    )


def weights_of(scenario: Scenario) -> ObjectiveWeights:
    """The scenario's objective weights as the planners take them."""
    return ObjectiveWeights(**scenario.weights.model_dump(exclude={"preset"}))


def window_of(scenario: Scenario, profile: cycles.LeaderProfile) -> cycles.LeaderProfile:
    """The scenario's window of a resampled cycle."""
    if scenario.window == "paper":
        return profile.paper_window()
    if scenario.window == "full":
        return profile
    return profile.window(*scenario.window)


def _acc_planner(scenario: Scenario, model: VehicleModel, spacing: AccSpacing):
    n = scenario.horizon_steps
    if scenario.algorithm == "Quintic":
        return QuinticAcc(model, spacing, n, scenario.dt_s)
    return EmatoAcc(model, scenario.algorithm, spacing, weights_of(scenario), n, scenario.dt_s, scenario.solver,
                    speed_tracking_weight=scenario.acc.speed_tracking_weight)


def run_acc_cycle(scenario: Scenario, model: VehicleModel, ctx: RoadContext, leader: cycles.LeaderProfile,
                  gui: bool, progress: Progress | None) -> tuple[pd.DataFrame, dict[str, int], str]:
    """One drive cycle: the leader replays it, ``platoon_size`` egos follow in a row.

    The leader starts at the cycle's own position (its distance since the cycle start), so
    the paper windows meet the same slopes as the reference; when the egos would then start
    before the road begins, the whole run moves forward by the missing distance.
    """
    settings = scenario.acc
    spacing = AccSpacing(settings.d_min_m, settings.d_max_m, settings.time_headway_s, settings.end_relax_m)
    gap = cycles.PAPER_INITIAL_GAPS_M[leader.name.upper()] if settings.initial_gap_m == "paper" else float(settings.initial_gap_m)
    steps = leader.n_steps if scenario.stop.time_s is None else min(leader.n_steps, int(round(scenario.stop.time_s / scenario.dt_s)))
    offset = max(0.0, settings.platoon_size * gap + model.sumo.length_m - float(leader.s_m[0]))
    horizon_reach = leader.s_m[-1] + offset + model.limits.v_mps[1] * scenario.horizon_s
    if horizon_reach > ctx.length_m:
        raise InputError(f"the cycle window reaches {horizon_reach:.0f} m, beyond the {ctx.length_m:.0f} m road of {ctx.network.name}", key="cycle")
    start_speed = float(leader.v_mps[0])
    types = [vehicle_type(model, "leader")]
    insertions = [Insertion("leader", "leader", float(leader.s_m[0]) + offset, start_speed)]
    controllers: list = [CycleLeader("leader", leader)]
    driven_by_sumo = scenario.algorithm in SUMO_DRIVEN
    types.append(vehicle_type(model, "ego", SUMO_DRIVEN.get(scenario.algorithm, "Krauss"), spacing))
    if driven_by_sumo and start_speed > model.limits.v_mps[1]:
        raise InputError(f"the leader starts at {start_speed:.2f} m/s, above the ego's maximum {model.limits.v_mps[1]:g} m/s", key="window")
    ahead = "leader"
    for i in range(settings.platoon_size):
        ego_id = f"ego{i}" if settings.platoon_size > 1 else "ego"
        position = float(leader.s_m[0]) + offset - (i + 1) * gap
        insertions.append(Insertion(ego_id, "ego", position, start_speed))
        if driven_by_sumo:
            controllers.append(SumoDrivenEgo(ego_id, scenario.algorithm, ahead))
        else:
            controllers.append(PlannedEgo(ego_id, scenario.algorithm, model, _acc_planner(scenario, model, spacing),
                                          scenario.horizon_steps, ctx.slope, ahead, initial_accel=float(leader.a_mps2[0])))
        ahead = ego_id
    return _co_simulate(scenario, model, ctx, types, insertions, controllers, steps, leader.name, gui, progress)


def _co_simulate(scenario: Scenario, model: VehicleModel, ctx: RoadContext, types: list[VehicleType],
                 insertions: list[Insertion], controllers: list, steps: int, cycle: str, gui: bool,
                 progress: Progress | None, stop=None, prepare: Callable[[SumoSession], None] | None = None,
                 road_geometry: RoadGeometry | None = None) -> tuple[pd.DataFrame, dict[str, int], str]:
    """Start SUMO with the run's vehicles, hand the non-SUMO-driven ones to their controllers,
    ``prepare`` the rest, run the loop; returns the timeseries, the collisions per vehicle
    and SUMO's version."""
    with SumoSession(ctx.network, (network.EDGE_ID,), types, insertions, scenario.dt_s, gui, seed=_seed(scenario)) as session:
        for c in controllers:
            if not isinstance(c, SumoDrivenEgo):
                session.take_control(c.vehicle_id)
        if prepare is not None:
            prepare(session)
        observed = simulate(session, controllers, steps, scenario.dt_s, stop=stop, progress=progress, road=road_geometry)
        collisions, version = dict(session.collisions), session.sumo_version()
    return build_timeseries(observed, controllers, model, ctx.slope, "", cycle), collisions, version


def _seed(scenario: Scenario) -> int:
    """SUMO's random seed: the traffic's on the highway, 42 elsewhere."""
    return scenario.traffic.seed if scenario.traffic is not None else DEFAULT_SEED


def _png_segment_planner(scenario: Scenario, model: VehicleModel) -> Callable:
    settings = scenario.png
    segment = Segment(settings.segment_m, settings.v_desired_mps)
    if scenario.algorithm == "CC":
        return lambda start, slope: cruise_plan(model, start, segment, scenario.dt_s, slope)
    if scenario.algorithm == "Quintic-E":
        return lambda start, slope: energy_quintic(model, start, segment, scenario.dt_s, slope, settings.duration_factors, settings.duration_step_s)
    emato = EmatoPng(model, segment, weights_of(scenario), scenario.dt_s, scenario.solver, settings.emato_jerk_max_mps3, settings.emato_accel_bounds_mps2)
    return emato.plan


def run_png(scenario: Scenario, model: VehicleModel, ctx: RoadContext, gui: bool, progress: Progress | None) -> tuple[pd.DataFrame, dict[str, int], str]:
    """Pulse and glide / cruise control: one ego, ``stop.distance_m`` in segments."""
    settings = scenario.png
    distance = scenario.stop.distance_m
    segment_steps = int(np.ceil(settings.duration_factors[1] * settings.segment_m / settings.v_desired_mps / scenario.dt_s)) + 1
    steps = int(np.ceil(distance / settings.segment_m)) * segment_steps
    planner = SegmentedPlanner(_png_segment_planner(scenario, model))
    ego = PlannedEgo("ego", scenario.algorithm, model, planner, scenario.horizon_steps, ctx.slope, None)
    insertions = [Insertion("ego", "ego", PNG_START_M, settings.v_desired_mps)]
    return _co_simulate(scenario, model, ctx, [vehicle_type(model, "ego")], insertions, [ego], steps, "none", gui, progress,
                        stop=lambda world, k: world.position["ego"] - PNG_START_M >= distance - 1e-6)


def frenet_config(scenario: Scenario) -> FrenetConfig:
    """The candidate planner's settings from a ``kind: frenet`` scenario."""
    f = scenario.frenet
    return FrenetConfig(
        v_desired_mps=f.v_desired_mps, horizon_s=scenario.horizon_s, dt_s=scenario.dt_s,
        lateral_offsets_m=tuple(f.lateral_offsets_m), acc_d_min_m=f.acc_d_min_m, acc_time_headway_s=f.acc_time_headway_s,
        acc_min_gap_m=f.acc_min_gap_m, safety_radius_m=f.safety_radius_m, min_gap_m=f.min_gap_m,
        max_curvature_per_m=f.max_curvature_per_m, jerk_sum_limit=f.jerk_sum_limit, look_ahead_m=f.look_ahead_m,
        look_behind_m=f.look_behind_m,
    )


def _highway_policy(scenario: Scenario, model: VehicleModel, geometry: RoadGeometry, ctx: RoadContext) -> HighwayPolicy:
    cost = "QF-" + scenario.algorithm[-1]
    planner = QuinticFrenetPlanner(model, geometry, ctx.slope, cost, frenet_config(scenario))
    emato = EmatoFrenet(planner, weights_of(scenario), scenario.solver) if scenario.algorithm.startswith("EMATO") else None
    return HighwayPolicy(planner, emato)


def traffic_insertions(scenario: Scenario) -> tuple[list[VehicleType], list[Insertion]]:
    """The highway traffic: one vType per lane (its speed), vehicles evenly spaced.

    A vehicle's ``first_s_m + i spacing_m`` is its front bumper's lane position (at least
    its length, so it starts on the road).
    """
    traffic = scenario.traffic
    driven_by_sumo = traffic.model == "sumo"
    types, insertions = [], []
    for lane in traffic.lanes:
        speed = lane.speed_kmh / 3.6
        type_id = f"traffic{lane.lane}"
        types.append(VehicleType(type_id, traffic.vehicle_length_m, traffic.vehicle_width_m, TRAFFIC_EMISSION_CLASS,
                                 speed if driven_by_sumo else network.SPEED_LIMIT_MPS, sigma=TRAFFIC_SIGMA if driven_by_sumo else 0.0))
        for i in range(lane.count):
            position = max(lane.first_s_m + i * lane.spacing_m, traffic.vehicle_length_m)
            insertions.append(Insertion(f"lane{lane.lane}.{i}", type_id, position, speed, lane.lane))
    return types, insertions


def run_frenet(scenario: Scenario, model: VehicleModel, ctx: RoadContext, gui: bool,
               progress: Progress | None) -> tuple[pd.DataFrame, dict[str, int], str]:
    """The highway: traffic in its lanes, ``frenet.egos`` egos from ``start_s_m``, until every
    ego has travelled ``stop.distance_m`` along the road (or ``stop.time_s`` has passed)."""
    settings, traffic = scenario.frenet, scenario.traffic
    geometry = network.road_geometry("three_lane", road.load(scenario.slope))
    last_start = settings.start_s_m + (settings.egos - 1) * settings.ego_spacing_m
    reach = last_start + (scenario.stop.distance_m or 0.0) + FRENET_REACH_MARGIN_M
    if reach > geometry.length_m:
        raise InputError(f"the egos would drive to {reach:.0f} m (start, distance and the 150 m the planner looks ahead), "
                         f"beyond the {geometry.length_m:.0f} m highway", key="stop.distance_m")
    types, insertions = traffic_insertions(scenario)
    types.append(vehicle_type(model, "ego"))
    lane_offset = geometry.lane_offsets_m[settings.start_lane]
    controllers = []
    for i in range(settings.egos):
        ego_id = "ego" if settings.egos == 1 else f"ego{i}"
        s0 = settings.start_s_m + i * settings.ego_spacing_m
        insertions.append(Insertion(ego_id, "ego", s0, settings.v_desired_mps, settings.start_lane))
        start = FrenetState(s0, settings.v_desired_mps, 0.0, lane_offset)
        controllers.append(FrenetEgo(ego_id, scenario.algorithm, model, _highway_policy(scenario, model, geometry, ctx), geometry, start))
    starts = {c.vehicle_id: c.state.s_m for c in controllers}
    nominal = expected_steps(scenario)
    steps = int(round(scenario.stop.time_s / scenario.dt_s)) if scenario.stop.time_s is not None else FRENET_MAX_STEPS_FACTOR * nominal
    distance = scenario.stop.distance_m

    def stop(world, k: int) -> bool:
        return distance is not None and all(world.position[v] - s0 >= distance for v, s0 in starts.items())

    def prepare(session: SumoSession) -> None:
        if traffic.model == "constant":
            for vehicle in insertions:
                if vehicle.vehicle_id not in starts:
                    session.take_control(vehicle.vehicle_id)
                    session.command_speed(vehicle.vehicle_id, vehicle.speed_mps)
        for ego_id in starts:
            session.watch_neighbours(ego_id, settings.look_ahead_m, settings.look_behind_m)

    return _co_simulate(scenario, model, ctx, types, insertions, controllers, steps, "none", gui, progress, stop=stop,
                        prepare=prepare, road_geometry=geometry)


def expected_steps(scenario: Scenario) -> int | None:
    """Steps a run will take (for progress bars), when known in advance (nominal for the highway)."""
    if scenario.kind == "acc" and scenario.stop.time_s is None and all(n.upper() in cycles.PAPER_WINDOWS_S for n in scenario.cycle_names) and scenario.window == "paper":
        return sum(int(round((te - ts) / scenario.dt_s)) for ts, te in (cycles.PAPER_WINDOWS_S[n.upper()] for n in scenario.cycle_names))
    if scenario.kind == "png":
        return int(round(scenario.stop.distance_m / scenario.png.v_desired_mps / scenario.dt_s))
    if scenario.kind == "frenet":
        if scenario.stop.time_s is not None:
            return int(round(scenario.stop.time_s / scenario.dt_s))
        return int(np.ceil(scenario.stop.distance_m / scenario.frenet.v_desired_mps / scenario.dt_s))
    return None


def execute(run: Run, scenario_name: str, out_root: Path, gui: bool = False, progress: Progress | None = None) -> pd.DataFrame:
    """Run one scenario run, write its folder and return its summary rows."""
    scenario = run.scenario
    started = time.perf_counter()
    model = vehicles.load(scenario.vehicle)
    ctx = road_context(scenario)
    collisions: dict[str, int] = {}
    if scenario.kind == "acc":
        parts = []
        for name in scenario.cycle_names:
            leader = window_of(scenario, cycles.load(name).resample(scenario.dt_s))
            frame, hits, version = run_acc_cycle(scenario, model, ctx, leader, gui, progress)
            parts.append(frame)
            for vid, count in hits.items():
                collisions[vid] = collisions.get(vid, 0) + count
        timeseries = pd.concat(parts, ignore_index=True)
    elif scenario.kind == "png":
        timeseries, collisions, version = run_png(scenario, model, ctx, gui, progress)
    else:
        timeseries, collisions, version = run_frenet(scenario, model, ctx, gui, progress)
    timeseries["run_id"] = run.run_id
    wall = time.perf_counter() - started
    rows = []
    for vid, ego_rows in timeseries[timeseries["role"] == "ego"].groupby("vehicle_id", sort=False):
        row = {
            "run_id": run.run_id, "scenario": scenario_name, "kind": scenario.kind, "vehicle": model.name,
            "slope": Path(scenario.slope).stem, "algorithm": scenario.algorithm,
            "cycle": "+".join(Path(c).stem for c in scenario.cycle_names) or "none", "vehicle_id": vid,
            **ego_summary(ego_rows, scenario.dt_s, model.sumo.fuel_density_g_per_l),
            "collisions": collisions.get(vid, 0), "wall_s": wall,
        }
        rows.append(row)
    summary = pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
    for key, value in run.sweep_values.items():
        summary[key] = value if not isinstance(value, (dict, list)) else yaml.safe_dump(value, default_flow_style=True).strip()
    run_dir = out_root / scenario_name / run.run_id
    resolved = scenario.resolved() | {"run": {"run_id": run.run_id, "sweep_values": run.sweep_values, "sumo_version": version,
                                              "emission_class": model.sumo.emission_class, "network": str(ctx.network), "seed": _seed(scenario)}}
    write_text_atomic(yaml.safe_dump(resolved, sort_keys=False), run_dir / "scenario.yaml")
    if scenario.output.timeseries:
        write_csv_atomic(timeseries, run_dir / "timeseries.csv")
    write_csv_atomic(summary, run_dir / "summary.csv")
    return summary


def execute_file(loaded: ScenarioFile, out_root: Path | None = None, gui: bool = False, progress_factory=None) -> pd.DataFrame:
    """Run every run of a scenario file one after another; returns all summary rows."""
    base = loaded.base
    root = Path(out_root or base.output.dir)
    summaries = []
    for i, run in enumerate(loaded.runs, start=1):
        log.info("run %d/%d: %s", i, len(loaded.runs), run.run_id)
        progress = progress_factory(run, i, len(loaded.runs)) if progress_factory else None
        try:
            summaries.append(execute(run, base.name, root, gui, progress))
        finally:
            if progress is not None and hasattr(progress, "close"):
                progress.close()
    if len(loaded.runs) > 1:
        combined = concatenate_summaries(root / base.name / run.run_id / "summary.csv" for run in loaded.runs)
        write_csv_atomic(combined, root / base.name / "summary.csv")
    return pd.concat(summaries, ignore_index=True)
