"""Kind ``png``: cruise control and pulse-and-glide over a fixed distance (decision 12).

One ego drives ``stop.distance_m`` on the single-lane road in segments of ``png.segment_m``,
each planned once from the state reached at its start (CC, Quintic-E or EMATO), or driven by
SUMO's own models at the desired speed (``SUMO``, the ``sumo_driver`` block).
"""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from emato_sumo.core.callbacks import Progress
from emato_sumo.cosim.controllers import ObservedVehicle, PlannedEgo
from emato_sumo.cosim.loop import Simulation, co_simulate
from emato_sumo.cosim.session import Insertion
from emato_sumo.errors import InputError
from emato_sumo.kinds.base import SUMO, Algorithm, Kind, KindResult, RunSetup, check_desired_speed, road_length_m
from emato_sumo.kinds.drivers import SUMO_ALGORITHM
from emato_sumo.planning.png import EmatoPng, SegmentedPlanner, cruise_plan, energy_quintic, segment_horizon
from emato_sumo.planning.settings import PngSettings

if TYPE_CHECKING:
    from emato_sumo.study.scenario import Scenario

START_M = 100.0  # the ego's start on the road (front bumper) [m]
MAX_END_TIMES = 2000  # Quintic-E's candidate end times per segment (the paper's setting: 45)


ALGORITHMS = {
    "CC": Algorithm("cruise control: constant v_desired_mps",
                    lambda setup: SegmentedPlanner(partial(cruise_plan, setup.vehicle, setup.scenario.png, setup.scenario.dt_s))),
    "Quintic-E": Algorithm("the least-fuel jerk-feasible quintic per segment over a grid of end times",
                           lambda setup: SegmentedPlanner(partial(energy_quintic, setup.vehicle, setup.scenario.png, setup.scenario.dt_s))),
    "EMATO": Algorithm("the EMATO BVP per segment on the CC reference (end position and speed fixed)",
                       lambda setup: SegmentedPlanner(EmatoPng(setup.vehicle, setup.scenario.png, setup.scenario.weights, setup.scenario.dt_s,
                                                        setup.scenario.solver).plan_segment)),
    SUMO_ALGORITHM: SUMO,
}


def _max_steps(scenario: Scenario) -> int:
    """An upper bound of the run's steps: every segment at the longest Quintic-E end time."""
    settings = scenario.png
    segment_steps = int(np.ceil(settings.duration_factors[1] * settings.cruise_duration_s / scenario.dt_s)) + 1
    return int(np.ceil(scenario.stop.distance_m / settings.segment_m)) * segment_steps


def simulate(setup: RunSetup, progress: Progress | None) -> KindResult:
    """One ego from ``START_M`` until it has travelled ``stop.distance_m`` (or ``stop.time_s`` has passed)."""
    scenario, model = setup.scenario, setup.vehicle
    distance = scenario.stop.distance_m
    steps = scenario.stop.steps_within(_max_steps(scenario), scenario.dt_s)
    algorithm = ALGORITHMS[scenario.algorithm]
    if algorithm.planner is None:
        ego = ObservedVehicle("ego", "ego", scenario.algorithm)
    else:
        ego = PlannedEgo("ego", scenario.algorithm, model, algorithm.planner(setup), setup.horizon, setup.road.slope, None)
    simulation = Simulation(setup.road.network, setup.road.edges, (algorithm.ego_type(setup, scenario.png.v_desired_mps),),
                            (Insertion("ego", "ego", START_M, scenario.png.v_desired_mps),), (ego,), steps,
                            scenario.dt_s, setup.seed, setup.gui,
                            stop=lambda world, k: world.position["ego"] - START_M >= distance - 1e-6,
                            sumo_outputs=setup.sumo_outputs())
    return KindResult.of(setup, simulation, co_simulate(simulation, progress))


def check(scenario: Scenario) -> None:
    """A distance to drive, on the road; a cruise speed the vehicle can drive; Quintic-E's end
    times are not too many."""
    if scenario.stop.distance_m is None:
        raise InputError("a png run drives a fixed distance: set stop.distance_m (e.g. 900)", key="stop.distance_m")
    check_desired_speed(scenario, "png")
    settings = scenario.png
    end_times = (settings.duration_factors[1] - settings.duration_factors[0]) * settings.cruise_duration_s / settings.duration_step_s
    if end_times > MAX_END_TIMES:
        raise InputError(f"Quintic-E would try {end_times:.0f} end times per segment (duration_factors times the "
                         f"{settings.cruise_duration_s:g} s cruise time in steps of {settings.duration_step_s:g} s); at most "
                         f"{MAX_END_TIMES}: lengthen the step", key="png.duration_step_s")
    reach = START_M + scenario.stop.distance_m + scenario.png.segment_m
    length = road_length_m(scenario, KIND.road)
    if reach > length:
        raise InputError(f"the run reaches {reach:.0f} m (start, distance and one segment), beyond the {length:.0f} m road",
                         key="stop.distance_m")


def expected_steps(scenario: Scenario) -> int:
    """Steps at the desired speed over the distance (or the time limit, when shorter)."""
    steps = int(round(scenario.stop.distance_m / scenario.png.v_desired_mps / scenario.dt_s))
    return scenario.stop.steps_within(steps, scenario.dt_s)


KIND = Kind(
    name="png",
    summary="cruise control and pulse-and-glide over a fixed distance",
    road="single_lane",
    section=PngSettings,
    algorithms=ALGORITHMS,
    defaults={"algorithm": "EMATO", "weights": "png", "slope": "flat", "stop": {"distance_m": 900.0}, "horizon_s": None},
    simulate=simulate,
    expected_steps=expected_steps,
    check=check,
    derived_horizon_s=lambda settings, dt_s: segment_horizon(settings, dt_s).duration_s,
    derived_horizon_keys=("segment_m", "v_desired_mps"),
)
