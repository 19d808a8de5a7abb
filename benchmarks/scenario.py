"""Wall time of a scenario as a user runs it, with the per-step figures from its CSVs.

    python benchmarks/scenario.py scenarios/acc_hwfet.yaml [--repeat 3] [--set KEY=VALUE ...]

Runs ``python -m emato_sumo SCENARIO --out <temporary folder>`` in a fresh process (imports,
SUMO start-up and CSV writing included, as a user sees it) and prints one JSON object: the
command's wall time, the load average around it, and per run and ego the co-simulation's
own wall time (``wall_s`` of the summary), steps, solve and candidate times [ms] (median and
95th percentile) and fallbacks. With ``--repeat N`` the command runs N times in a row; the
object then lists every repetition and the median command wall time (this machine's speed
drifts by 10-20 % over minutes, so single runs mislead).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd


def scenario_timing(scenario: Path, overrides: list[str] = ()) -> dict:
    """Run ``scenario`` once in a fresh process; the figures described in the module doc."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "emato_sumo", str(scenario), "--out", out, *(f"--set={item}" for item in overrides)]
        load_before = os.getloadavg()[0]
        started = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - started
        runs = []
        for summary_path in sorted(Path(out).glob("*/*/summary.csv")):
            summary = pd.read_csv(summary_path)
            series = pd.read_csv(summary_path.with_name("timeseries.csv"))
            for _, row in summary.iterrows():
                ego = series[series["vehicle_id"] == row["vehicle_id"]]
                runs.append({
                    "run_id": row["run_id"], "algorithm": row["algorithm"], "vehicle_id": row["vehicle_id"],
                    "wall_s": float(row["wall_s"]), "steps": len(ego) - 1,  # the last row is the final state
                    "solve_ms_median": float(ego["solve_ms"].median()), "solve_ms_p95": float(ego["solve_ms"].quantile(0.95)),
                    "plan_ms_median": float(ego["plan_ms"].median()), "plan_ms_p95": float(ego["plan_ms"].quantile(0.95)),
                    "fallbacks": int(row["n_fallbacks"]), "fuel_ml": float(row["fuel_ml"]), "mpg": float(row["mpg"]),
                })
    return {"scenario": str(scenario), "command_wall_s": round(wall, 3), "load_average_before": load_before,
            "load_average_after": os.getloadavg()[0], "runs": runs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", type=Path)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="passed on to the run")
    parser.add_argument("--repeat", type=int, default=1, help="run the command this many times (default 1)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    if args.repeat == 1:
        print(json.dumps(scenario_timing(args.scenario, args.overrides), indent=2))
        return
    repetitions = [scenario_timing(args.scenario, args.overrides) for _ in range(args.repeat)]
    walls = [r["command_wall_s"] for r in repetitions]
    print(json.dumps({"scenario": str(args.scenario), "command_wall_s_median": round(statistics.median(walls), 3),
                      "command_wall_s": walls, "repetitions": repetitions}, indent=2))


if __name__ == "__main__":
    main()
