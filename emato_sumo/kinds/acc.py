"""Kind ``acc``: car following behind a drive-cycle leader on the single-lane road.

Each cycle of the scenario is simulated on its own (its window, its own start): the leader
replays the cycle, ``platoon_size`` egos follow it in a row, each planned by the scenario's
algorithm (or driven by SUMO's own models, scored the same way: ``SUMO`` with the
``sumo_driver`` block, ``SUMO-IDM`` / ``SUMO-ACC`` with the ACC spacing). With
``acc.penetration`` the platoon is mixed (:mod:`emato_sumo.kinds.penetration`): its automated
vehicles (role ``ego``) are driven by the algorithm, the others (role ``human``) by SUMO's
driver of the ``sumo_driver`` block, each following the vehicle in front of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import Field

from emato_sumo.core.callbacks import Progress
from emato_sumo.cosim.controllers import CycleLeader, ObservedVehicle, PlannedEgo
from emato_sumo.cosim.loop import Simulation, co_simulate
from emato_sumo.cosim.session import Insertion
from emato_sumo.errors import InputError
from emato_sumo.kinds.base import SUMO, Algorithm, Kind, KindResult, RunSetup, road_length_m, vehicle_type
from emato_sumo.kinds.drivers import SUMO_ALGORITHM, acc_spacing_driver, driver_type
from emato_sumo.kinds.penetration import HUMAN_ROLE, SHARE_KEY, Penetration, with_baseline
from emato_sumo.planning.acc import EmatoAcc, QuinticAcc
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import Variant
from emato_sumo.world import cycles, network
from emato_sumo.world.vehicles import VehicleModel

if TYPE_CHECKING:
    from emato_sumo.study.scenario import Scenario


@dataclass(frozen=True)
class AccScenario(AccSettings):
    """The ``acc:`` block: the planners' :class:`AccSettings` plus the start of the run."""

    initial_gap_m: Annotated[Annotated[float, Field(gt=0, le=1000)] | Literal["paper", "target"], Field(
        description="the start gap behind the leader, front to front [m]; 'paper': the reference's effective gap of each paper "
                    "cycle; 'target': the ACC spacing at the leader's start speed, d_min_m + time_headway_s v_leader(0) "
                    "(the default for other cycles)")] = "paper"
    platoon_size: Annotated[int, Field(ge=1, le=50, description="egos in a row behind the leader (with penetration: the platoon's "
                                       "vehicles, automated or SUMO's drivers)")] = 1
    penetration: Annotated[Penetration | None, Field(
        description="a mixed platoon: a share of its platoon_size vehicles driven by the scenario's algorithm, the others by SUMO's "
                    "driver of the sumo_driver block (null: every vehicle by the algorithm)")] = None


def _emato(variant: Variant):
    def build(setup: RunSetup) -> EmatoAcc:
        scenario = setup.scenario
        return EmatoAcc(setup.vehicle, variant, scenario.acc, scenario.weights, setup.horizon, scenario.solver)
    return build


def _acc_spacing(car_follow_model: str):
    def driver(scenario: Scenario):
        return acc_spacing_driver(car_follow_model, scenario.vehicle_model, scenario.acc)
    return driver


ALGORITHMS = {
    "Quintic": Algorithm("the paper's single quintic to the ACC target, replanned every step (jerk not bounded)",
                         lambda setup: QuinticAcc(setup.vehicle, setup.scenario.acc, setup.horizon)),
    "EMATO-B": Algorithm("EMATO NLP, end state = the ACC target", _emato(Variant.B)),
    "EMATO-R": Algorithm("EMATO NLP, end position within end_relax_m of the ACC target", _emato(Variant.R)),
    "EMATO-V": Algorithm("EMATO NLP, no end constraint, tracks the leader's speed, start acceleration free", _emato(Variant.V)),
    SUMO_ALGORITHM: SUMO,
    "SUMO-IDM": Algorithm("SUMO's IDM car following with the ACC spacing (scored the same way)", driver=_acc_spacing("IDM")),
    "SUMO-ACC": Algorithm("SUMO's ACC car-following model with the ACC spacing (scored the same way)", driver=_acc_spacing("ACC")),
}


def adapt_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """The defaults that follow from the cycles: the paper's window and start gap for the
    paper's cycles; the whole cycle (``window: full``) and the ACC spacing (``initial_gap_m:
    target``) once any other cycle is in the list."""
    names = data.get("cycle", KIND.top_level["cycle"])
    names = [names] if isinstance(names, str) else names
    if not isinstance(names, list) or all(isinstance(n, str) and cycles.paper_cycle(n) for n in names):
        return data
    data.setdefault("window", "full")
    block = data.get("acc")
    if block is None or isinstance(block, dict):
        data["acc"] = {"initial_gap_m": "target", **(block or {})}
    return data


def initial_gap_m(scenario: Scenario, leader: cycles.LeaderProfile) -> float:
    """The ego's start gap behind ``leader`` (front to front) [m]."""
    gap = scenario.acc.initial_gap_m
    if gap == "paper":
        return cycles.PAPER_INITIAL_GAPS_M[cycles.paper_cycle(leader.name)]
    if gap == "target":
        return float(scenario.acc.spacing_m(float(leader.v_mps[0])))
    return float(gap)


def leader_profile(scenario: Scenario, cycle_name: str) -> cycles.LeaderProfile:
    """The leader's motion over the scenario's window of ``cycle_name``, on the step grid."""
    return _window(scenario, _whole_cycle(scenario, cycle_name))


def _whole_cycle(scenario: Scenario, cycle_name: str) -> cycles.LeaderProfile:
    """The leader's motion over the whole of ``cycle_name``, on the step grid."""
    return cycles.load(cycle_name).resample(scenario.dt_s)


def _window(scenario: Scenario, profile: cycles.LeaderProfile) -> cycles.LeaderProfile:
    """The scenario's window of ``profile``."""
    if scenario.window == "paper":
        return profile.paper_window()
    if scenario.window == "full":
        return profile
    return profile.window(*scenario.window)


def _start_offset_m(scenario: Scenario, model: VehicleModel, leader: cycles.LeaderProfile, gap_m: float) -> float:
    """How far the run moves forward so that every ego starts on the road: the leader starts
    at the cycle's own position (so the paper windows meet the reference's slopes) unless the
    platoon behind it would then start before the road begins."""
    return max(0.0, scenario.acc.platoon_size * gap_m + model.sumo.length_m - float(leader.s_m[0]))


def _steps(scenario: Scenario, leader: cycles.LeaderProfile) -> int:
    """Steps of the run behind ``leader``: its whole window, or up to ``stop.time_s``."""
    return scenario.stop.steps_within(leader.n_steps, scenario.dt_s)


PENETRATION_SHARE = f"acc.penetration.{SHARE_KEY}"  # the dotted key of p


def platoon_ids(scenario: Scenario) -> list[str]:
    """The vehicle ids of the platoon, first behind the leader first: ``ego`` alone, ``ego0``...
    in a platoon of egos, ``veh0``... in a mixed one."""
    n = scenario.acc.platoon_size
    if scenario.acc.penetration is not None:
        return [f"veh{i}" for i in range(n)]
    return [f"ego{i}" for i in range(n)] if n > 1 else ["ego"]


def automated(scenario: Scenario) -> tuple[bool, ...]:
    """Whether each vehicle of the platoon is driven by the scenario's algorithm (all of them
    without a penetration block)."""
    penetration = scenario.acc.penetration
    n = scenario.acc.platoon_size
    return penetration.automated(n) if penetration is not None else (True,) * n


def _simulation(setup: RunSetup, leader: cycles.LeaderProfile) -> Simulation:
    scenario, model = setup.scenario, setup.vehicle
    algorithm = ALGORITHMS[scenario.algorithm]
    gap = initial_gap_m(scenario, leader)
    steps = _steps(scenario, leader)
    offset = _start_offset_m(scenario, model, leader, gap)
    start_speed = float(leader.v_mps[0])
    types = [vehicle_type(model, "leader"), algorithm.ego_type(setup, model.limits.v_mps[1])]
    if scenario.acc.penetration is not None:
        types.append(driver_type(model, scenario.sumo_driver, HUMAN_ROLE, model.limits.v_mps[1]))
    insertions = [Insertion("leader", "leader", float(leader.s_m[0]) + offset, start_speed)]
    controllers: list = [CycleLeader("leader", leader)]
    ahead = "leader"
    for i, (vehicle_id, is_automated) in enumerate(zip(platoon_ids(scenario), automated(scenario), strict=True)):
        role = "ego" if is_automated else HUMAN_ROLE  # also the vType's id
        insertions.append(Insertion(vehicle_id, role, float(leader.s_m[0]) + offset - (i + 1) * gap, start_speed))
        if not is_automated:
            controllers.append(ObservedVehicle(vehicle_id, HUMAN_ROLE, SUMO_ALGORITHM, ahead))
        elif algorithm.planner is None:
            controllers.append(ObservedVehicle(vehicle_id, "ego", scenario.algorithm, ahead))
        else:
            controllers.append(PlannedEgo(vehicle_id, scenario.algorithm, model, algorithm.planner(setup), setup.horizon,
                                          setup.road.slope, ahead, initial_accel_mps2=float(leader.a_mps2[0])))
        ahead = vehicle_id
    return Simulation(setup.road.network, setup.road.edges, tuple(types), tuple(insertions),
                      tuple(controllers), steps, scenario.dt_s, setup.seed, setup.gui, sumo_outputs=setup.sumo_outputs(leader.name))


def simulate(setup: RunSetup, progress: Progress | None) -> KindResult:
    """Every cycle of the scenario, one SUMO co-simulation each; the rows of all of them."""
    parts = []
    for name in setup.scenario.cycle_names:
        leader = leader_profile(setup.scenario, name)
        simulation = _simulation(setup, leader)
        parts.append(KindResult.of(setup, simulation, co_simulate(simulation, progress), leader.name))
    return KindResult.combined(parts)


def check(scenario: Scenario) -> None:
    """The paper's window and gap are asked for the paper's cycles only; each cycle loads, its
    speeds stay below the road's limit, the egos start behind the leader without overlapping
    it, the window (plus a horizon at the top speed) stays on the road, and a SUMO-driven ego
    can start at the leader's speed."""
    model = scenario.vehicle_model
    length = road_length_m(scenario, KIND.road)
    if scenario.acc.penetration is not None and scenario.algorithm == SUMO_ALGORITHM:
        raise InputError(f"a mixed platoon's SUMO-driven vehicles are algorithm {SUMO_ALGORITHM} already (the sumo_driver block); name "
                         f"the automated vehicles' algorithm: one of {', '.join(a for a in ALGORITHMS if a != SUMO_ALGORITHM)}",
                         key="algorithm")
    if scenario.stop.distance_m is not None:
        raise InputError(KIND.refused_keys["stop.distance_m"], key="stop.distance_m")
    for name in scenario.cycle_names:
        paper = cycles.paper_cycle(name)
        if scenario.window == "paper" and paper is None:
            raise InputError(f"'paper' is the paper's window of its own cycles ({', '.join(cycles.CYCLE_NAMES)}); for cycle {name} "
                             "set window: full (the whole cycle) or window: [start_s, end_s]", key="window")
        if scenario.acc.initial_gap_m == "paper" and paper is None:
            raise InputError(f"'paper' is the reference's start gap of the paper's cycles; for cycle {name} set a gap in metres "
                             "or 'target' (the ACC spacing at the leader's start speed)", key="acc.initial_gap_m")
        try:  # leader_profile, its errors blamed on the key that causes them
            profile = _whole_cycle(scenario, name)
        except InputError as exc:
            raise InputError(str(exc), key="cycle") from None
        try:
            leader = _window(scenario, profile)
        except InputError as exc:
            raise InputError(f"cycle {name}: {exc.reason}", key="window") from None
        fastest = int(np.argmax(leader.v_mps))
        if leader.v_mps[fastest] > network.SPEED_LIMIT_MPS:
            raise InputError(f"the leader of cycle {name} reaches {leader.v_mps[fastest]:.1f} m/s at {leader.time_s[fastest]:g} s; "
                             f"the road allows at most {network.SPEED_LIMIT_MPS:g} m/s", key="cycle")
        gap = initial_gap_m(scenario, leader)
        if gap <= model.sumo.length_m:
            raise InputError(f"{gap:g} m (front to front) is not more than the vehicle's length, {model.sumo.length_m:g} m: "
                             "each ego would start inside the vehicle ahead", key="acc.initial_gap_m")
        offset = _start_offset_m(scenario, model, leader, gap)
        reach = float(leader.s_m[-1]) + offset + model.limits.v_mps[1] * scenario.horizon.duration_s
        if reach > length:
            raise InputError(f"cycle {name} over this window reaches {reach:.0f} m (the leader's distance, the platoon behind it "
                             f"and a horizon at the top speed), beyond the {length:.0f} m road", key="window")
        sumo_driven = ALGORITHMS[scenario.algorithm].planner is None or not all(automated(scenario))
        if sumo_driven and leader.v_mps[0] > model.limits.v_mps[1]:
            raise InputError(f"the leader of cycle {name} starts at {leader.v_mps[0]:.2f} m/s, above the ego's maximum "
                             f"{model.limits.v_mps[1]:g} m/s", key="window")


def expected_steps(scenario: Scenario) -> int:
    """Steps over all cycles (each cycle's window, or up to ``stop.time_s``)."""
    return sum(_steps(scenario, leader_profile(scenario, name)) for name in scenario.cycle_names)


KIND = Kind(
    name="acc",
    summary="car following behind a drive-cycle leader on the single-lane road",
    road="single_lane",
    section=AccScenario,
    algorithms=ALGORITHMS,
    defaults={"algorithm": "EMATO-R", "weights": "acc_2024", "slope": "flat", "stop": {}, "horizon_s": 4.9},
    top_level={"cycle": "HWFET", "window": "paper"},
    simulate=simulate,
    expected_steps=expected_steps,
    check=check,
    adapt_defaults=adapt_defaults,
    gap_opening_m=lambda scenario: scenario.acc.d_min_m,
    refused_keys={"stop.distance_m": "kind acc runs over the cycle's window: it has no distance to drive; end it earlier with "
                                     "stop.time_s (per cycle) or window: [start_s, end_s]"},
    adapt_sweep=lambda base, sweep: with_baseline(sweep, PENETRATION_SHARE, base.acc.penetration is None or base.acc.penetration.baseline),
)
