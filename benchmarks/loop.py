"""Loop overhead of car following: per-step wall time against the run's own mean solve time.

    python benchmarks/loop.py [--steps 3000] [--repeat 3] [--profile FILE]

Runs ``scenarios/acc_hwfet.yaml`` (truck, rolling road, HWFET) for ``--steps`` steps with
EMATO-R and with Quintic in one process, ``--repeat`` times alternating, after one short
warm-up run of each (it builds the shared NLP problem and loads its compiled functions, which
a study does once per process). Each run is timed around its kind's simulation (SUMO start,
loop, timeseries frame: what ``wall_s`` of the summary measures, less the road set-up).
Per run it prints the per-step wall time (wall / steps), the mean and median solve time of
the run (``solve_ms``: the planner's solve, the NLP solve for EMATO-R and the quintic for
Quintic) and, for EMATO-R, their ratio ``per-step wall / mean solve`` (issue 16, target 2:
at most 1.5) and the time outside the solve per step; the medians over the repetitions and
the load average before and after. SUMO's own step (``SumoSession.step``, wrapped by this
script: under a microsecond per step added) is timed too: its mean, and its median over the first
and over the last tenth of the run's steps, which shows how it grows with the distance
driven (SUMO looks positions up by walking the lane's shape points from its start);
``python_ms`` is what is left of a step, the loop, the prediction and the planner's glue.
``--steps 7380`` runs the scenario's whole window (12 s to 750 s), as a study does.
``--profile PREFIX`` instead writes a cProfile of one run of each algorithm to
``PREFIX-EMATO-R.prof`` and ``PREFIX-Quintic.prof`` (read them with ``python -m pstats``).

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import statistics
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from emato_sumo.cosim.session import SumoSession
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.study import scenario as scenario_file

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "acc_hwfet.yaml"
WARM_UP_STEPS = 50


def _setup(algorithm: str, steps: int) -> RunSetup:
    loaded = scenario_file.load(SCENARIO, [f"algorithm={algorithm}", f"stop.time_s={steps / 10:g}"])
    scenario = loaded.runs[0].scenario
    return RunSetup(scenario, scenario.vehicle_model, road_context(scenario, KINDS[scenario.kind]))


@contextmanager
def sumo_step_times() -> Iterator[list[float]]:
    """The wall time [ms] of every SUMO step taken inside the block."""
    times: list[float] = []
    step = SumoSession.step

    def timed(session: SumoSession) -> None:
        started = time.perf_counter()
        step(session)
        times.append(1e3 * (time.perf_counter() - started))

    SumoSession.step = timed
    try:
        yield times
    finally:
        SumoSession.step = step


def timed_run(algorithm: str, steps: int) -> dict:
    """One run of ``steps`` steps: wall time per step, the solve-time and the SUMO-step figures."""
    setup = _setup(algorithm, steps)
    with sumo_step_times() as sumo:
        started = time.perf_counter()
        result = KINDS["acc"].simulate(setup, None)
        wall = time.perf_counter() - started
    ego = result.timeseries[result.timeseries["role"] == "ego"]
    solve = ego["solve_ms"].to_numpy()
    n = len(ego) - 1  # the last row is the final state, after the last step
    per_step_ms, solve_mean = 1e3 * wall / n, float(np.nanmean(solve))
    sumo_ms, tenth = np.array(sumo), max(1, n // 10)
    return {"algorithm": algorithm, "steps": n, "wall_s": round(wall, 3), "per_step_ms": round(per_step_ms, 4),
            "solve_ms_mean": round(solve_mean, 4), "solve_ms_median": round(float(np.nanmedian(solve)), 4),
            "outside_solve_ms": round(per_step_ms - solve_mean, 4),
            "ratio_wall_to_mean_solve": round(per_step_ms / solve_mean, 3),
            "sumo_step_ms_mean": round(float(sumo_ms.mean()), 4),
            "sumo_step_ms_first_tenth": round(float(np.median(sumo_ms[:tenth])), 4),
            "sumo_step_ms_last_tenth": round(float(np.median(sumo_ms[-tenth:])), 4),
            "python_ms": round(per_step_ms - solve_mean - float(sumo_ms.mean()), 4),
            "fallbacks": int(ego["fallback"].sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per run (default 3000)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each algorithm (default 3)")
    parser.add_argument("--profile", metavar="PREFIX", help="write a cProfile of one run of each algorithm instead")
    args = parser.parse_args()
    for algorithm in ("EMATO-R", "Quintic"):
        timed_run(algorithm, WARM_UP_STEPS)
    if args.profile is not None:
        written = []
        for algorithm in ("EMATO-R", "Quintic"):
            setup = _setup(algorithm, args.steps)
            written.append(f"{args.profile}-{algorithm}.prof")
            cProfile.runctx("KINDS['acc'].simulate(setup, None)", globals(), {"setup": setup}, written[-1])
        print(json.dumps({"profiles": written, "steps": args.steps}))
        return
    load_before = os.getloadavg()
    runs = [timed_run(algorithm, args.steps) for _ in range(args.repeat) for algorithm in ("EMATO-R", "Quintic")]
    medians = {}
    for algorithm in ("EMATO-R", "Quintic"):
        mine = [r for r in runs if r["algorithm"] == algorithm]
        medians[algorithm] = {key: round(statistics.median(r[key] for r in mine), 4)
                              for key in ("per_step_ms", "solve_ms_mean", "solve_ms_median", "outside_solve_ms", "ratio_wall_to_mean_solve",
                                          "sumo_step_ms_mean", "sumo_step_ms_first_tenth", "sumo_step_ms_last_tenth", "python_ms")}
    print(json.dumps({"scenario": str(SCENARIO), "steps": args.steps, "repeat": args.repeat, "load_average_before": load_before,
                      "load_average_after": os.getloadavg(), "medians": medians, "runs": runs}, indent=2))


if __name__ == "__main__":
    main()
