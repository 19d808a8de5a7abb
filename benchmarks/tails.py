"""The solver by its total: per run, summed solve time against median x solves, p99, and the
slow steps by cause, read from the timeseries of a results folder (e.g. paper_all's).

    python -m emato_sumo scenarios/paper_all.yaml --out RESULTS --jobs 2
    python benchmarks/tails.py RESULTS             # one line per run with an EMATO solver
    python benchmarks/tails.py RESULTS --json

Per run (the ego rows with a solve time): ``solves``, ``median_ms``, ``sum_over_median`` =
summed solve time / (median x solves) (issue 28 target: at most 1.5), ``p99_over_median``
(at most 5), and the steps beyond 10 x the median (``slow``) by cause, named from the
recorded ``solver_status``, ``solver_iterations`` and ``fallback`` columns:

* ``first``: the first solve of a cycle (a cold IPOPT solve; compiling is not in it);
* ``rescue``: IPOPT made the plan after the SQP failed (status ``ipopt: ...`` after the first);
* ``fallback``: no solver made a plan (``End_Out_Of_Reach``: settled before the solvers, cheap);
* ``spike``: the SQP made it in 4 or more iterations;
* ``qp``: the SQP made it in 1-3 iterations, yet slowly: its QPs needed the homotopy or
  ``qrqp`` (not recorded per step), or the machine was busy;

and ``excess_share``: each cause's part of the time above the median (sum of solve - median
over its steps, over that of all steps). ``at_cycle_sample``: the share of slow steps that are
the first step after a drive-cycle sample (the cycles are sampled at 1 Hz: the leader's
acceleration jumps there, and so does the predicted ACC target). Ratios are within one run;
the load average is printed beside them (absolute times drift on a busy machine).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

COLUMNS = ["cycle", "time_s", "role", "solve_ms", "solver_iterations", "solver_status", "fallback"]
CAUSES = ("first", "rescue", "fallback", "spike", "qp")
SLOW = 10.0  # x the median
SPIKE_ITERATIONS = 4


def causes(rows: pd.DataFrame) -> pd.Series:
    """The cause of each step's solve time (:data:`CAUSES`, see the module doc)."""
    status = rows["solver_status"].astype(str)
    first = ~rows["cycle"].duplicated()
    cause = np.where(rows["solver_iterations"] >= SPIKE_ITERATIONS, "spike", "qp")
    cause = np.where(status.str.startswith("ipopt"), "rescue", cause)
    cause = np.where(rows["fallback"].astype(bool), "fallback", cause)
    return pd.Series(np.where(first, "first", cause), index=rows.index)


def run_figures(rows: pd.DataFrame) -> dict:
    """The figures of one run's ego rows with a solve time (see the module doc)."""
    ms = rows["solve_ms"].to_numpy(float)
    median = float(np.median(ms))
    cause = causes(rows)
    slow = ms > SLOW * median
    excess = np.maximum(ms - median, 0.0)
    phase = np.round(rows["time_s"].to_numpy(float) * 10).astype(int) % 10 == 1  # the step after a whole second
    status = rows["solver_status"].astype(str)
    return {
        "solves": int(ms.size),
        "median_ms": round(median, 4),
        "sum_over_median": round(float(ms.sum() / (median * ms.size)), 3),
        "p99_over_median": round(float(np.percentile(ms, 99) / median), 2),
        "slow": int(slow.sum()),
        "slow_by_cause": {c: int((slow & (cause == c)).sum()) for c in CAUSES},
        "excess_share": {c: round(float(excess[cause == c].sum() / max(excess.sum(), 1e-12)), 3) for c in CAUSES},
        "at_cycle_sample": round(float((slow & phase).sum() / max(slow.sum(), 1)), 3),
        "ipopt_rescues": int((cause == "rescue").sum()),
        "fallbacks": int(rows["fallback"].astype(bool).sum()),
        "out_of_reach": int(status.str.contains("End_Out_Of_Reach").sum()),
    }


def folder_figures(root: Path) -> dict[str, dict]:
    """``run -> figures`` for every run under ``root`` whose egos record solve times of an
    EMATO solver (Quintic and the quintic highway planners are left out)."""
    results = {}
    for path in sorted(root.glob("**/timeseries.csv")):
        data = pd.read_csv(path, usecols=COLUMNS, dtype={"solver_status": str}, low_memory=False)
        rows = data[(data["role"] == "ego") & data["solve_ms"].notna()]
        if rows.empty or not rows["solver_status"].astype(str).str.contains("sqp|ipopt").any():
            continue
        results[str(path.parent.relative_to(root))] = run_figures(rows)
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a results folder (runs with timeseries.csv below it)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    figures = folder_figures(args.results)
    load = [round(x, 2) for x in os.getloadavg()]
    if args.json:
        print(json.dumps({"load_average": load, "runs": figures}, indent=2))
        return 0
    print(f"{len(figures)} runs under {args.results} (load average now {load}); slow = above {SLOW:g} x median")
    print(f"{'run':64} {'solves':>6} {'med ms':>7} {'sum/med':>7} {'p99/med':>7} {'slow':>5}  "
          + " ".join(f"{c:>9}" for c in CAUSES) + f" {'@sample':>7} {'resc':>4} {'fallb':>5} {'reach':>5}")
    for run, f in figures.items():
        print(f"{run[-64:]:64} {f['solves']:6d} {f['median_ms']:7.3f} {f['sum_over_median']:7.2f} {f['p99_over_median']:7.1f} {f['slow']:5d}  "
              + " ".join(f"{f['slow_by_cause'][c]:4d}/{f['excess_share'][c]:.2f}".rjust(9) for c in CAUSES)
              + f" {f['at_cycle_sample']:7.2f} {f['ipopt_rescues']:4d} {f['fallbacks']:5d} {f['out_of_reach']:5d}")
    print("cause columns: slow steps / share of the time above the median")
    return 0


if __name__ == "__main__":
    sys.exit(main())
