"""Many egos in one simulation: per-ego per-step wall time and real-time factor by ego count.

    python benchmarks/egos.py [--highway 1,5,20,50] [--platoon 1,10,50] [--time-s 20] [--repeat 1]

Highway: ``scenarios/frenet_3lane.yaml`` with ``frenet.egos`` EMATO-FM egos (the scenario's
truck, ``ego_spacing_m`` = 60 m apart in the middle lane from s = 100 m) among the paper's
72 vehicles, for ``--time-s`` simulated seconds. Platoon: ``scenarios/acc_hwfet.yaml``
(truck, rolling road, HWFET behind a cycle leader) with ``acc.platoon_size`` EMATO-R egos in
a row, each starting at the ACC spacing behind the vehicle ahead (``initial_gap_m: target``;
the paper's 14.25 m start of HWFET would have every follower spend the run opening its gap),
for the same time. Egos predict each other from their published plans (see
``emato_sumo.cosim.prediction``).

Every run is timed in this process around its kind's simulation (SUMO start, loop,
timeseries frame), after one short warm-up run of each kind (it builds the shared NLP
problems). Per run: steps, egos, wall time, wall time per ego and step [ms], its ratio to
the single-ego figure of the same kind (issue 16, target 5: at most 1.2 at 50 egos), the
real-time factor (simulated time / wall time; issue 28, target 5: at least 1.5 with 50 highway
egos), the solve time median and the fallbacks of
all egos, SUMO's collisions and the steps any ego's body overlapped another vehicle's.
With ``--repeat N`` each size runs N times (the sizes interleaved) and the medians are
reported. The load average is printed before and after. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.study import scenario as scenario_file

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
KINDS_RUN = {
    "highway": (SCENARIOS / "frenet_3lane.yaml", lambda n: ["sweep.algorithm=[EMATO-FM]", f"frenet.egos={n}", "stop.distance_m=null"]),
    "platoon": (SCENARIOS / "acc_hwfet.yaml", lambda n: ["algorithm=EMATO-R", f"acc.platoon_size={n}", "acc.initial_gap_m=target"]),
}
WARM_UP_S = 1.0


def timed_run(kind: str, egos: int, time_s: float) -> dict:
    """One run of ``egos`` egos for ``time_s`` simulated seconds: the figures of the module doc."""
    path, overrides = KINDS_RUN[kind]
    loaded = scenario_file.load(path, [*overrides(egos), f"stop.time_s={time_s:g}"])
    scenario = loaded.runs[0].scenario
    setup = RunSetup(scenario, scenario.vehicle_model, road_context(scenario, KINDS[scenario.kind]))
    started = time.perf_counter()
    result = KINDS[scenario.kind].simulate(setup, None)
    wall = time.perf_counter() - started
    rows = result.timeseries[result.timeseries["role"] == "ego"]
    ego_ids = rows["vehicle_id"].unique()
    steps = len(rows) // len(ego_ids) - 1  # each ego's last row is its final state, after the last step
    return {"kind": kind, "egos": len(ego_ids), "steps": steps, "wall_s": round(wall, 3),
            "ms_per_ego_step": round(1e3 * wall / (steps * len(ego_ids)), 4), "real_time_factor": round(steps * scenario.dt_s / wall, 3),
            "solve_ms_median": round(float(rows["solve_ms"].median()), 4), "fallbacks": int(rows["fallback"].sum()),
            "collisions": int(sum(result.collisions.get(v, 0) for v in ego_ids)), "overlap_steps": int(rows["overlap"].sum())}


def sizes(text: str) -> list[int]:
    """``"1,5,20"`` as a list of positive ego counts."""
    values = [int(v) for v in text.split(",") if v.strip()]
    if any(v < 1 for v in values):
        raise argparse.ArgumentTypeError("ego counts must be positive")
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--highway", type=sizes, default=[1, 5, 20, 50], help="highway ego counts (default 1,5,20,50)")
    parser.add_argument("--platoon", type=sizes, default=[1, 10, 50], help="platoon sizes (default 1,10,50)")
    parser.add_argument("--time-s", type=float, default=20.0, help="simulated time per run [s] (default 20)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per size (default 1)")
    args = parser.parse_args()
    for kind in KINDS_RUN:
        timed_run(kind, 1, WARM_UP_S)
    load_before = os.getloadavg()
    report = {}
    for kind, counts in (("highway", args.highway), ("platoon", args.platoon)):
        runs = {egos: [] for egos in counts}
        for _ in range(args.repeat):  # the sizes interleaved, so that a drift of the machine's load hits them alike
            for egos in counts:
                runs[egos].append(timed_run(kind, egos, args.time_s))
        results = []
        for egos in counts:
            median = {key: statistics.median(r[key] for r in runs[egos]) for key in ("wall_s", "ms_per_ego_step", "real_time_factor")}
            results.append({**runs[egos][0], **median, "repeats": [r["wall_s"] for r in runs[egos]]})
        single = next((r["ms_per_ego_step"] for r in results if r["egos"] == 1), None)
        for r in results:
            r["per_ego_step_vs_single"] = round(r["ms_per_ego_step"] / single, 3) if single else None
        report[kind] = results
    print(json.dumps({"time_s": args.time_s, "repeat": args.repeat, "load_average_before": load_before,
                      "load_average_after": os.getloadavg(), **report}, indent=2))


if __name__ == "__main__":
    main()
