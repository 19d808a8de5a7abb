"""Highway figures: candidate generation time, EMATO-F solve time, wall time of frenet_3lane.yaml.

    python benchmarks/frenet.py [--steps 400] [--skip-scenario] [--distance M]

Part 1 (no SUMO): the QF-M planner in a closed loop on the curved rolling highway among the
paper's 72 constant-speed vehicles (the ego executes its own plans); per planning call the
time to generate, check and rank the candidates, how many there were and how many of them
were evaluated along the road (see ``QuinticFrenetPlanner.choose``).
Part 2: ``python -m emato_sumo scenarios/frenet_3lane.yaml`` as a user runs it (SUMO, both
algorithms; ``--distance`` shortens the drive), timed by ``benchmarks/scenario.py``; for each
EMATO run the ratio of its candidate time median to its solve time median (issue 28,
target 5: at most 1), both measured in that run.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from emato_sumo.kinds.frenet import PAPER_TRAFFIC
from emato_sumo.planning.frenet import FrenetState, QuinticFrenetPlanner, candidate_trajectory, lane_keeping_forecast
from emato_sumo.planning.settings import FrenetSettings
from emato_sumo.planning.types import Horizon
from emato_sumo.world import network, road, vehicles

ROOT = Path(__file__).resolve().parents[1]


def candidate_timing(steps: int) -> dict:
    geometry = network.road_geometry("three_lane", road.named("rolling"))
    lane = network.lane_slope_profile(network.network_path("three_lane", "rolling"), network.reference_lane_id("three_lane"))
    config, horizon = FrenetSettings(), Horizon.spanning(5.0, 0.1)
    planner = QuinticFrenetPlanner(vehicles.load("truck"), geometry, lane.slope_rad, "QF-M", config, horizon)
    s0 = np.concatenate([lane_.first_s_m + lane_.spacing_m * np.arange(lane_.count) for lane_ in PAPER_TRAFFIC])
    d = np.concatenate([np.full(lane_.count, geometry.lane_offsets_m[lane_.lane]) for lane_ in PAPER_TRAFFIC])
    v = np.concatenate([np.full(lane_.count, lane_.speed_kmh / 3.6) for lane_ in PAPER_TRAFFIC])
    ids = tuple(f"car{i}" for i in range(len(s0)))
    state = FrenetState(100.0, config.v_desired_mps, 0.0, 0.0)
    times, counts, evaluated = [], [], []
    for k in range(steps):
        traffic = lane_keeping_forecast(ids, s0 + v * k * horizon.dt_s, d, v, np.full(len(ids), 4.5), np.full(len(ids), 2.0),
                                        geometry, lane.slope_rad, horizon.n, horizon.dt_s)
        started = time.perf_counter()
        choice = planner.choose(state, traffic)
        times.append(1e3 * (time.perf_counter() - started))
        counts.append(choice.generated)
        evaluated.append(choice.candidates.size)
        if choice.index is not None:
            state = candidate_trajectory(choice.candidates, choice.index).state(1)
        else:
            state = FrenetState(state.s_m + state.s_dot_mps * horizon.dt_s, state.s_dot_mps, 0.0, state.d_m)
    return {"steps": steps, "candidates_median": int(np.median(counts)), "candidates_max": int(np.max(counts)),
            "evaluated_median": int(np.median(evaluated)), "generate_check_ms_median": float(np.median(times)),
            "generate_check_ms_p95": float(np.percentile(times, 95))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="planning calls in part 1")
    parser.add_argument("--skip-scenario", action="store_true", help="only part 1")
    parser.add_argument("--distance", type=float, help="part 2: drive this far [m] instead of the scenario's 2200 m")
    args = parser.parse_args()
    result = {"load_average_before": os.getloadavg()[0], "candidates": candidate_timing(args.steps)}
    if not args.skip_scenario:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from scenario import scenario_timing  # the sibling benchmark script

        overrides = [] if args.distance is None else [f"stop.distance_m={args.distance:g}"]
        timing = scenario_timing(ROOT / "scenarios" / "frenet_3lane.yaml", overrides)
        for run in timing["runs"]:
            if run["algorithm"].startswith("EMATO"):
                run["plan_to_solve_median_ratio"] = round(run["plan_ms_median"] / run["solve_ms_median"], 3)
        result["frenet_3lane"] = timing
    result["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
