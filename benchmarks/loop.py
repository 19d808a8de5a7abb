"""Loop overhead of car following: per-step wall time against the run's own mean solve time.

    python benchmarks/loop.py [--steps 3000] [--repeat 3] [--profile FILE]
    python benchmarks/loop.py --whole-run ALGORITHM [--vehicle truck] [--slope rolling]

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
driven (SUMO looks positions up by walking the lane's shape points from its start), and
their ratio ``sumo_step_last_to_first_tenth`` (issue 28, target 4: at most 1.2 over the whole
window); ``python_ms`` is what is left of a step, the loop, the prediction and the planner's
glue. ``--steps 7380`` runs the scenario's whole window (12 s to 750 s), as a study does.
``--profile PREFIX`` instead writes a cProfile of one run of each algorithm to
``PREFIX-EMATO-R.prof`` and ``PREFIX-Quintic.prof`` (read them with ``python -m pstats``).

``--whole-run ALGORITHM`` instead runs one whole run of ``scenarios/acc_combined.yaml`` (the
seven cycles over their windows, ``--vehicle`` and ``--slope`` of its sweep) as a study's
worker does (:func:`~emato_sumo.study.sweep.execute_task`: the run into a scratch folder, its
files read back), after the same warm-up, and splits the run's wall time (issue 28, target
2): the loop's SUMO steps, the planner's solves (``solve_ms`` of the records), the rest of
the steps (observe, predict, plan glue, record), and the fixed costs of the run: SUMO's
start-up and close per cycle, the planners' set-up per cycle (for EMATO the NLP, built once
per process and loaded from the cache after), the records turned into the timeseries frame,
the road (network and slope read), the files written, and what is left (``other_s``: the
drive cycles, the summary, the files read back, the scratch folder). It prints the per-step
wall time of the whole run (its wall / all its steps) against that of its first 3 000 steps
(the first cycle's loop from its start to the end of step 3 000: the steady loop the default
mode samples, without the fixed costs), and their ratio (target: at most 1.3 for Quintic).
Those 3 000 steps do every step's work a run does, the per-step records included; what they
leave out are the fixed costs above (the records turned into the frame, the files). The
loop's wall per step of each cycle (``loop_per_step_ms_by_cycle``, from the start of its loop
to the end of its last step) shows whether the loop itself slows down over the run. The same
ratio in the process's CPU time (``ratio_whole_to_first_cpu``: its own work, which the load
of other processes on a busy machine changes much less than its wall time) is printed beside
it, and so are the CPU time of the loop and of each fixed cost (``parts_cpu_s``) and the
loop's CPU time per step of each cycle (``loop_cpu_per_step_ms_by_cycle``).

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import statistics
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

import emato_sumo.cosim.loop
import emato_sumo.metrics.records
import emato_sumo.study.run
import emato_sumo.study.sweep
from emato_sumo.cosim.session import SumoSession
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.planning.acc import EmatoAcc, QuinticAcc
from emato_sumo.study import scenario as scenario_file
from emato_sumo.study.outputs import TIMESERIES_FILE

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "acc_hwfet.yaml"
COMBINED = SCENARIO.with_name("acc_combined.yaml")
WARM_UP_STEPS = 50
FIRST_STEPS = 3000  # the default mode's run: what a whole run is compared with
FIXED_PARTS = ("sumo_start_close_s", "planner_setup_s", "records_to_frame_s", "road_s", "files_s")  # a run's fixed costs


def _setup(algorithm: str, steps: int) -> RunSetup:
    loaded = scenario_file.load(SCENARIO, [f"algorithm={algorithm}", f"stop.time_s={steps / 10:g}"])
    scenario = loaded.runs[0].scenario
    return RunSetup(scenario, scenario.vehicle_model, road_context(scenario, KINDS[scenario.kind]))


@contextmanager
def sumo_step_times(ends: list[float] | None = None, cpu_ends: list[float] | None = None) -> Iterator[list[float]]:
    """The wall time [ms] of every SUMO step taken inside the block (and, into ``ends``, the
    ``perf_counter`` at the end of each, into ``cpu_ends`` the process's CPU time then)."""
    times: list[float] = []
    step = SumoSession.step

    def timed_step(session: SumoSession) -> None:
        started = time.perf_counter()
        step(session)
        ended = time.perf_counter()
        times.append(1e3 * (ended - started))
        if ends is not None:
            ends.append(ended)
        if cpu_ends is not None:
            cpu_ends.append(time.process_time())

    SumoSession.step = timed_step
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
            "sumo_step_last_to_first_tenth": round(float(np.median(sumo_ms[-tenth:]) / np.median(sumo_ms[:tenth])), 3),
            "python_ms": round(per_step_ms - solve_mean - float(sumo_ms.mean()), 4),
            "fallbacks": int(ego["fallback"].sum())}


@contextmanager
def timed(owner: object, name: str, totals: dict[str, float], key: str, starts: list[float] | None = None,
          cpu_totals: dict[str, float] | None = None, cpu_starts: list[float] | None = None) -> Iterator[None]:
    """Within the block, every call of ``owner.name`` (a function or method) adds its wall time
    [s] to ``totals[key]`` and the process's CPU time [s] to ``cpu_totals[key]`` (and its
    ``perf_counter`` at the start to ``starts``, the CPU time then to ``cpu_starts``)."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        cpu_started = time.process_time()
        if cpu_starts is not None:
            cpu_starts.append(cpu_started)
        started = time.perf_counter()
        if starts is not None:
            starts.append(started)
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - started
            if cpu_totals is not None:
                cpu_totals[key] = cpu_totals.get(key, 0.0) + time.process_time() - cpu_started

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, original)


def whole_run(algorithm: str, vehicle: str, slope: str) -> dict:
    """One whole run of ``acc_combined.yaml`` as a study's worker runs it, its wall time split."""
    loaded = scenario_file.load(COMBINED, [f"sweep.algorithm=[{algorithm}]", f"sweep.vehicle=[{vehicle}]", f"sweep.slope=[{slope}]"])
    (run,) = loaded.runs
    totals: dict[str, float] = {}
    cpu_totals: dict[str, float] = {}
    loop_starts: list[float] = []
    step_ends: list[float] = []
    cpu_loop_starts: list[float] = []
    cpu_step_ends: list[float] = []
    patches = [(SumoSession, "__init__", "sumo_start_close_s"), (SumoSession, "close", "sumo_start_close_s"),
               (EmatoAcc, "__init__", "planner_setup_s"), (QuinticAcc, "__init__", "planner_setup_s"),
               (emato_sumo.metrics.records, "timeseries_frame", "records_to_frame_s"), (emato_sumo.study.run, "road_context", "road_s")]
    patches += [(emato_sumo.study.run, name, "files_s") for name in ("write_text_atomic", "copy_atomic", "write_csv_atomic")]
    with ExitStack() as stack:
        for owner, name, key in patches:
            stack.enter_context(timed(owner, name, totals, key, cpu_totals=cpu_totals))
        stack.enter_context(timed(emato_sumo.cosim.loop, "simulate", totals, "loop_s", loop_starts, cpu_totals, cpu_loop_starts))
        sumo = stack.enter_context(sumo_step_times(step_ends, cpu_step_ends))
        cpu_started, started = time.process_time(), time.perf_counter()
        outcome = emato_sumo.study.sweep.execute_task(run, loaded.base.name)
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu_started
    if outcome.error or outcome.input_error:
        raise RuntimeError(outcome.error or outcome.input_error)
    ego = pd.read_csv(io.BytesIO(outcome.files[TIMESERIES_FILE])).query("role == 'ego'")
    steps = len(ego) - ego["cycle"].nunique()  # each cycle's last row is its final state, after its last step
    solve_s, sumo_s = float(np.nansum(ego["solve_ms"].to_numpy())) / 1e3, float(np.sum(sumo)) / 1e3
    parts = {"sumo_step_s": sumo_s, "solve_s": solve_s, "rest_of_step_s": totals["loop_s"] - sumo_s - solve_s,
             **{key: totals.get(key, 0.0) for key in FIXED_PARTS}}
    parts["other_s"] = wall - sum(parts.values())
    cpu_parts = {"loop_s": cpu_totals["loop_s"], **{key: cpu_totals.get(key, 0.0) for key in FIXED_PARTS}}
    cpu_parts["other_s"] = cpu - sum(cpu_parts.values())
    first_ms = 1e3 * (step_ends[FIRST_STEPS - 1] - loop_starts[0]) / FIRST_STEPS
    cpu_first_ms = 1e3 * (cpu_step_ends[FIRST_STEPS - 1] - cpu_loop_starts[0]) / FIRST_STEPS
    per_step_ms, tenth = 1e3 * wall / steps, len(sumo) // 10
    ends = np.array(step_ends)
    bounds = [*np.searchsorted(ends, loop_starts), len(ends)]  # each cycle's steps: those ending after its loop started
    names = ego["cycle"].unique()
    by_cycle = {name: round(1e3 * (ends[bounds[i + 1] - 1] - loop_starts[i]) / (bounds[i + 1] - bounds[i]), 4) for i, name in enumerate(names)}
    cpu_by_cycle = {name: round(1e3 * (cpu_step_ends[bounds[i + 1] - 1] - cpu_loop_starts[i]) / (bounds[i + 1] - bounds[i]), 4)
                    for i, name in enumerate(names)}
    return {"scenario": str(COMBINED), "run_id": run.run_id, "cycles": int(ego["cycle"].nunique()), "steps": steps,
            "wall_s": round(wall, 3), "parts_s": {key: round(value, 3) for key, value in parts.items()},
            "parts_share": {key: round(value / wall, 4) for key, value in parts.items()},
            "cpu_s": round(cpu, 3), "parts_cpu_s": {key: round(value, 3) for key, value in cpu_parts.items()},
            "per_step_ms_whole_run": round(per_step_ms, 4), f"per_step_ms_first_{FIRST_STEPS}_steps": round(first_ms, 4),
            "ratio_whole_to_first": round(per_step_ms / first_ms, 3),
            "ratio_whole_to_first_cpu": round(1e3 * cpu / steps / cpu_first_ms, 3), "loop_per_step_ms_by_cycle": by_cycle,
            "loop_cpu_per_step_ms_by_cycle": cpu_by_cycle,
            "sumo_step_ms_first_tenth": round(float(np.median(sumo[:tenth])), 4),
            "sumo_step_ms_last_tenth": round(float(np.median(sumo[-tenth:])), 4), "fallbacks": int(ego["fallback"].sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per run (default 3000)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each algorithm (default 3)")
    parser.add_argument("--profile", metavar="PREFIX", help="write a cProfile of one run of each algorithm instead")
    parser.add_argument("--whole-run", metavar="ALGORITHM", help="split the wall time of one whole 7-cycle acc_combined run instead")
    parser.add_argument("--vehicle", default="truck", help="the whole run's vehicle (default truck)")
    parser.add_argument("--slope", default="rolling", help="the whole run's slope (default rolling)")
    args = parser.parse_args()
    for algorithm in ("EMATO-R", "Quintic"):
        timed_run(algorithm, WARM_UP_STEPS)
    if args.whole_run is not None:
        load_before = os.getloadavg()
        result = whole_run(args.whole_run, args.vehicle, args.slope)
        print(json.dumps({"load_average_before": load_before, "load_average_after": os.getloadavg(), **result}, indent=2))
        return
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
                                          "sumo_step_ms_mean", "sumo_step_ms_first_tenth", "sumo_step_ms_last_tenth",
                                          "sumo_step_last_to_first_tenth", "python_ms")}
    print(json.dumps({"scenario": str(SCENARIO), "steps": args.steps, "repeat": args.repeat, "load_average_before": load_before,
                      "load_average_after": os.getloadavg(), "medians": medians, "runs": runs}, indent=2))


if __name__ == "__main__":
    main()
