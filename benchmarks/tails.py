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
* ``fallback``: no solver made a plan (``out_of_reach`` of them settled by the reach bound: cheap);
* ``spike``: the SQP made it in 4 or more iterations;
* ``qp``: the SQP made it in 1-3 iterations, yet slowly: its QPs needed the homotopy or
  ``qrqp`` (not recorded per step), or the machine was busy;

and ``excess_share``: each cause's part of the time above the median (sum of solve - median
over its steps, over that of all steps). ``at_cycle_sample``: the share of slow steps that are
the first step after a drive-cycle sample (the cycles are sampled at 1 Hz: the leader's
acceleration jumps there, and so does the predicted ACC target). Ratios are within one run;
the load average is printed beside them (absolute times drift on a busy machine).

The recorded wall times cannot tell the solver's work from a busy machine (a solve the
scheduler preempts takes a time slice longer: about 20 ms at a load of 8 on two cores), nor
say what a slow SQP solve did. ``--run`` therefore runs a scenario here, in this process, and
times every NLP solve by the thread's CPU time as well (the solver's own methods wrapped for
the measurement: nothing else changes), splitting the slow steps (CPU time above 10 x the
median) by what the solver did: ``first`` (no warm start: a cold solve), ``rescue`` (SQP failed,
IPOPT solved), ``failed`` (every solver that ran failed: the SQP, then IPOPT or the reach bound),
``reach`` (the end out of reach before any solver ran),
``spike`` (SQP, 4 or more iterations), ``qrqp`` (SQP, 1-3 iterations, a QP solved by ``qrqp``),
``qp`` (SQP, 1-3 iterations, its QPs by the active-set updates and the homotopy); and
``machine``: the solves slow by wall time but not by CPU time. Below that table, per solver state,
the counts that do not depend on the machine's load (:meth:`SolveLog.counts`: SQP iterations,
solves at the iteration cap, IPOPT rescues, fallbacks, ``qrqp`` QPs, active-set changes), to
compare two versions of the solver on the same runs; ``--dump FILE`` writes every solve's record.

    python benchmarks/tails.py --run scenarios/acc_combined.yaml --set vehicle=truck --set slope=flat \
        --set algorithm=EMATO-B --set cycle=NYCC --out /tmp/tails_run
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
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


RUN_CAUSES = ("first", "rescue", "failed", "reach", "spike", "qrqp", "qp")


class SolveLog:
    """Every NLP solve of this process: per solver state, wall and CPU time [ms] and what ran."""

    def __init__(self) -> None:
        self.solves: dict[int, list[dict]] = {}
        self.names: dict[int, str] = {}

    def install(self) -> None:
        """Wrap :meth:`NlpSolver.solve` and ``_call`` to record (for this measurement only)."""
        from emato_sumo.planning.solver import nlp

        solve, call, log = nlp.NlpSolver.solve, nlp.NlpSolver._call, self

        def key(solver) -> int:
            """The solver state's number (not its id: a later state may reuse a freed one's)."""
            return solver.__dict__.setdefault("_solve_log_key", len(log.names) + 1)

        def timed_solve(solver, inst):
            entry = {"attempts": [], "cold": solver.warm_start is None}
            log.solves.setdefault(key(solver), []).append(entry)
            log.names.setdefault(key(solver), f"{solver.problem.description} #{key(solver)}")
            wall, cpu = time.perf_counter(), time.thread_time()
            outcome, name = solve(solver, inst)
            entry.update(cpu_ms=1e3 * (time.thread_time() - cpu), wall_ms=1e3 * (time.perf_counter() - wall), status=outcome.status)
            return outcome, name

        def recorded_call(solver, name, inst, warm, use_duals):
            outcome = call(solver, name, inst, warm, use_duals)
            stats = solver._calls[name].solver_stats() if name == "sqp" else {}
            log.solves[key(solver)][-1]["attempts"].append((name, outcome.success, outcome.iterations, stats.get("qp_solves", 0), outcome.status,
                                                            stats.get("updates", 0)))
            return outcome

        nlp.NlpSolver.solve, nlp.NlpSolver._call = timed_solve, recorded_call

    @staticmethod
    def cause(entry: dict) -> str:
        """What the solver did in one solve (:data:`RUN_CAUSES`)."""
        attempts = entry["attempts"]
        if not attempts:
            return "reach"
        if entry["cold"]:
            return "first"
        if not any(attempt[1] for attempt in attempts):
            return "failed"
        if len(attempts) > 1:
            return "rescue"
        if attempts[0][2] >= SPIKE_ITERATIONS:
            return "spike"
        return "qrqp" if attempts[0][3] else "qp"

    def figures(self) -> dict[str, dict]:
        """Per solver state: the ratios by CPU and by wall time and the slow solves by cause."""
        results = {}
        for key, entries in self.solves.items():
            cpu = np.array([e["cpu_ms"] for e in entries])
            wall = np.array([e["wall_ms"] for e in entries])
            causes = np.array([self.cause(e) for e in entries])
            cpu_median, wall_median = float(np.median(cpu)), float(np.median(wall))
            slow = cpu > SLOW * cpu_median
            results[self.names[key]] = {
                "solves": len(entries), "cpu_median_ms": round(cpu_median, 4),
                "cpu_sum_over_median": round(float(cpu.sum() / (cpu_median * cpu.size)), 3),
                "cpu_p99_over_median": round(float(np.percentile(cpu, 99) / cpu_median), 2),
                "wall_sum_over_median": round(float(wall.sum() / (wall_median * wall.size)), 3),
                "wall_p99_over_median": round(float(np.percentile(wall, 99) / wall_median), 2),
                "slow": int(slow.sum()),
                "slow_by_cause": {c: int((slow & (causes == c)).sum()) for c in RUN_CAUSES},
                "cpu_excess_share": {c: round(float(np.maximum(cpu - cpu_median, 0)[causes == c].sum()
                                                    / max(np.maximum(cpu - cpu_median, 0).sum(), 1e-12)), 3) for c in RUN_CAUSES},
                "machine": int(((wall > SLOW * wall_median) & ~slow).sum()),
                "counts": self.counts(entries),
            }
        return results

    @staticmethod
    def counts(entries: list[dict]) -> dict:
        """The load-independent counts of one solver state's solves: SQP iterations (total,
        p99, max, over every SQP attempt, failed ones included), SQP solves that ended at the
        iteration cap or at a failed QP, IPOPT rescues (the SQP failed, IPOPT solved), solves
        no solver solved (``failed``: a fallback), those the reach bound settled first
        (``reach``), the QPs ``qrqp`` solved and the active-set changes of the QPs' other
        steps (``set_changes``: updates and homotopy steps, 45-50 us each for EMATO-B)."""
        sqp = [a for e in entries for a in e["attempts"] if a[0] == "sqp"]
        iterations = np.array([a[2] for a in sqp] or [0])
        return {
            "sqp_solves": len(sqp), "sqp_iterations": int(iterations.sum()),
            "sqp_iterations_p99": float(np.percentile(iterations, 99)), "sqp_iterations_max": int(iterations.max()),
            "sqp_at_cap": sum(a[4] == "Maximum_Iterations_Exceeded" for a in sqp),
            "sqp_qp_failed": sum(a[4] == "QP_Failed" for a in sqp),
            "rescues": sum(SolveLog.cause(e) == "rescue" for e in entries),
            "failed": sum(SolveLog.cause(e) in ("failed", "reach") for e in entries),
            "reach": sum(SolveLog.cause(e) == "reach" for e in entries),
            "qrqp": sum(a[3] for a in sqp),
            "set_changes": sum(a[5] for a in sqp),
        }


def run_here(scenario: str, settings: list[str], out: Path, dump: Path | None = None) -> dict[str, dict]:
    """Run ``scenario`` with ``--set`` style ``settings`` in this process; the solve figures
    (and with ``dump`` every solve's record, as JSON, to compare two runs solve by solve)."""
    import emato_sumo
    from emato_sumo.study.scenario import parse_override

    log = SolveLog()
    log.install()
    overrides = dict(parse_override(item) for item in settings)  # as the command line's --set
    emato_sumo.run_scenario(scenario, overrides=overrides, out=out, force=True)
    if dump is not None:
        dump.write_text(json.dumps({log.names[key]: entries for key, entries in log.solves.items()}))
    return log.figures()


def print_run(figures: dict[str, dict], load: list[float]) -> None:
    print(f"{len(figures)} solver states (load average now {load}); slow = CPU time above {SLOW:g} x its median")
    print(f"{'solver state':52} {'solves':>6} {'cpu med':>7} {'sum/med':>7} {'p99/med':>7} {'wall s/m':>8} {'wall p99':>8} {'slow':>5}  "
          + " ".join(f"{c:>9}" for c in RUN_CAUSES) + f" {'machine':>7}")
    for name, f in figures.items():
        print(f"{name[-52:]:52} {f['solves']:6d} {f['cpu_median_ms']:7.3f} {f['cpu_sum_over_median']:7.2f} {f['cpu_p99_over_median']:7.1f} "
              f"{f['wall_sum_over_median']:8.2f} {f['wall_p99_over_median']:8.1f} {f['slow']:5d}  "
              + " ".join(f"{f['slow_by_cause'][c]:4d}/{f['cpu_excess_share'][c]:.2f}".rjust(9) for c in RUN_CAUSES) + f" {f['machine']:7d}")
    print("cause columns: slow solves / share of the CPU time above the median")
    if not figures:
        return
    print(f"{'solver state (counts)':52} " + " ".join(f"{k:>14}" for k in next(iter(figures.values()))["counts"]))
    for name, f in figures.items():
        print(f"{name[-52:]:52} " + " ".join(f"{v:>14g}" for v in f["counts"].values()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="?", help="a results folder (runs with timeseries.csv below it)")
    parser.add_argument("--run", metavar="SCENARIO", help="run this scenario here and time every solve by CPU time too")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="with --run: a scenario override (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("tails_results"), help="with --run: the results folder")
    parser.add_argument("--dump", type=Path, help="with --run: write every solve's record to this JSON file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    load = [round(x, 2) for x in os.getloadavg()]
    if args.run:
        figures = run_here(args.run, args.set, args.out, args.dump)
        load = [round(x, 2) for x in os.getloadavg()]
        if args.json:
            print(json.dumps({"load_average": load, "solvers": figures}, indent=2))
        else:
            print_run(figures, load)
        return 0
    if args.results is None:
        parser.error("name a results folder or --run a scenario")
    figures = folder_figures(args.results)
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
