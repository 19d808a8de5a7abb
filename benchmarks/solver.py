"""Solve times of the EMATO NLP variants in closed loop, fast solver vs IPOPT, for every weight preset.

Cases: the ACC variants EMATO-R, -B and -V with each ACC weight preset (``holistic``,
``acc_2024`` and the ablation's ``jerk``, ``general``, ``efficiency``), the Frenet BVP with
``holistic`` and ``frenet_2024``, the PnG BVP with ``png``. For each case and solver
(``sqp``, ``ipopt``) a closed loop of ``--steps`` replanning steps (0.1 s each) on the rolling
road: the ACC variants follow a synthetic leader (two superposed speed waves, 10 to 20 m/s),
the Frenet BVP re-times a quintic reference to a moving end state, the PnG BVP plans
``--segments`` 150 m segments on the flat road (the first a cold solve, the others warm
from the last segment's solution). Times are wall times of the solve (Python included) in
ms; the first (cold) solve of each loop is left out of the median and p95. ``cpu_*``: the
thread's CPU time of the whole planning call, which a busy machine does not inflate: when the
wall-time p95 is far above the CPU-time one, the tail is the machine's, not the solver's.

Optimality: a second pass of the fast solver's (deterministic) loop solves every
``--compare-every``-th instance the fast solver solved itself (not the rescued ones) also by
IPOPT at a tight tolerance from the same warm start (the reference solves would disturb the
timed ones, hence the second pass). The relative objective difference of a step is
``(fast - IPOPT) / max(1, |IPOPT|)``: ``obj_rel_gap_max`` is its largest magnitude,
``obj_rel_excess_max`` its largest value (how much worse than IPOPT the fast solver ever
was; negative when it was always better), ``lower_optimum_steps`` the steps where the fast
solver's objective is below IPOPT's by more than 1e-6 (another, better local optimum of a
non-convex problem: both are KKT points, see docs/reproduce.md) and
``active_set_mismatches`` the compared steps whose active bound sets differ. ``rescues``
counts solves the fast solver failed and IPOPT made, ``end_out_of_reach`` plans whose end
target was out of reach (the elastic end slack used: a genuinely infeasible target, not a
failure), ``fallbacks`` steps with no solution.

Per case: ``speedup`` = IPOPT median / fast median (same run), ``p95_over_median`` of the fast
solver. ``targets`` checks the project's goals (issue 16 item 1): speedup >= 40, p95 <= 3
medians, objective gap <= 1e-6 (``obj_gap_ok``: the same optimum as IPOPT; ``obj_excess_ok``:
none worse than IPOPT's by more than that), no fallbacks.

    python benchmarks/solver.py                  # table
    python benchmarks/solver.py --json           # one JSON object
    python benchmarks/solver.py --quick --json   # fewer steps, same keys (under a minute)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import TYPE_CHECKING

import numpy as np

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import bounded_rollout, execute_first_step, plan_from_motion, sample_polynomial
from emato_sumo.planning.png import EmatoPng
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.settings import AccSettings, PngSettings
from emato_sumo.planning.solver.nlp import NlpInstance, Variant
from emato_sumo.planning.solver.solver_settings import SOLVER_METHODS, SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, Plan, constant_acceleration_prediction
from emato_sumo.planning.weights import preset
from emato_sumo.world import road, vehicles

if TYPE_CHECKING:
    from emato_sumo.planning.solver.nlp import NlpSolver

DT = 0.1
ACC_PRESETS = ("holistic", "acc_2024", "jerk", "general", "efficiency")
CASES = ([(variant, weights) for variant in ("EMATO-R", "EMATO-B", "EMATO-V") for weights in ACC_PRESETS]
         + [("FRENET", "holistic"), ("FRENET", "frenet_2024"), ("PNG", "png")])
TARGETS = {"speedup_min": 40.0, "p95_over_median_max": 3.0, "obj_rel_gap_max": 1e-6, "fallbacks": 0}


def leader_state(t: float) -> tuple[float, float, float]:
    """Synthetic leader: v = 15 + 4 sin(2 pi t / 40) + 1.5 sin(2 pi t / 13) [m/s]; (s, v, a) at t."""
    w1, w2 = 2 * np.pi / 40, 2 * np.pi / 13
    s = 100.0 + 15.0 * t + 4.0 / w1 * (1 - np.cos(w1 * t)) + 1.5 / w2 * (1 - np.cos(w2 * t))
    v = 15.0 + 4.0 * np.sin(w1 * t) + 1.5 * np.sin(w2 * t)
    a = 4.0 * w1 * np.cos(w1 * t) + 1.5 * w2 * np.cos(w2 * t)
    return s, v, a


class Record:
    """Per-step figures of one (case, solver) loop; ``compare_every`` > 0 also checks every
    so many steps against tight IPOPT."""

    def __init__(self, compare_every: int) -> None:
        self.compare_every = compare_every
        self.ms: list[float] = []
        self.cpu_ms: list[float] = []
        self.iters: list[int] = []
        self.gaps: list[float] = []  # (fast - reference) / max(1, |reference|): > 0 where the fast solver is worse
        self.mismatches = self.fallbacks = self.rescues = self.out_of_reach = 0

    def add(self, plan: Plan, cpu_ms: float, nlp: "NlpSolver", inst: NlpInstance, warm: dict | None, method: str) -> None:
        """Record one step's plan, the CPU time of its planning call [ms] (``warm``: the warm
        start it was solved from)."""
        self.ms.append(plan.solve_ms)
        self.cpu_ms.append(cpu_ms)
        self.iters.append(plan.iterations)
        self.fallbacks += plan.fallback
        self.out_of_reach += "end out of reach" in plan.status
        self.rescues += method != "ipopt" and warm is not None and plan.status.startswith("ipopt")
        step = len(self.ms) - 1
        solved_here = not plan.fallback and plan.status.startswith(method)  # not a rescue, not a fallback
        if self.compare_every and step % self.compare_every == 0 and solved_here and warm is not None:
            reference = nlp.solve_reference(inst, warm)
            if reference.success:
                outcome = nlp.last_outcome
                self.gaps.append((outcome.objective - reference.objective) / max(1.0, abs(reference.objective)))
                self.mismatches += outcome.active_bounds(1e-5) != reference.active_bounds(1e-5)

    def summary(self) -> dict[str, float]:
        """Median, p95 and max [ms] and the counts."""
        first = 1 if len(self.ms) > 1 else 0
        ms, cpu = np.array(self.ms[first:]), np.array(self.cpu_ms[first:])
        return {
            "steps": len(self.ms),
            "median_ms": round(float(np.median(ms)), 4),
            "p95_ms": round(float(np.percentile(ms, 95)), 4),
            "cpu_median_ms": round(float(np.median(cpu)), 4),
            "cpu_p95_ms": round(float(np.percentile(cpu, 95)), 4),
            "max_ms": round(float(np.max(self.ms)), 3),
            "iters_median": float(np.median(self.iters)),
            "fallbacks": self.fallbacks,
            "rescues": self.rescues,
            "end_out_of_reach": self.out_of_reach,
            "obj_rel_gap_max": float(max(abs(g) for g in self.gaps)) if self.gaps else None,
            "obj_rel_excess_max": float(max(self.gaps)) if self.gaps else None,
            "lower_optimum_steps": sum(g < -TARGETS["obj_rel_gap_max"] for g in self.gaps) if self.gaps else None,
            "active_set_mismatches": self.mismatches,
        }


def acc_loop(vehicle, variant: str, weights: str, method: str, steps: int, record: Record) -> None:
    planner = EmatoAcc(vehicle, Variant(variant), AccSettings(), preset(weights, vehicle.name), Horizon(50, DT), SolverSettings(method=method))
    slope = road.named("rolling").slope_rad
    ego, a_prev = EgoState(47.5, 15.0, 0.0), 0.0
    for step in range(steps):
        leader = constant_acceleration_prediction(*leader_state(step * DT), planner.horizon.n + 1, DT)
        inst = planner.instance(ego, leader, slope)
        warm = planner.emato.nlp.warm_start
        cpu = time.thread_time()
        plan = planner.plan(ego, leader, slope)
        record.add(plan, 1e3 * (time.thread_time() - cpu), planner.emato.nlp, inst, warm, method)
        ego, a_prev = execute_first_step(ego, plan, a_prev, vehicle.limits.jerk_max_mps3, DT)


def frenet_loop(vehicle, weights: str, method: str, steps: int, record: Record) -> None:
    """Re-time a quintic reference every step: start = ego, end = (s + 95 m, 19.44 m/s, 0) at 5 s."""
    n = 51
    planner = EmatoPlanner(vehicle, Variant.FRENET, n, DT, SolverSettings(method=method))
    slope = road.named("rolling").slope_rad
    ego, a_prev = EgoState(100.0, 17.0, 0.0), 0.0
    for _ in range(steps):
        end = (ego.s_m + 95.0, 70 / 3.6, 0.0)
        s, v, a, j = sample_polynomial(quintic(ego.s_m, ego.v_mps, ego.a_mps2, *end, (n - 1) * DT), n, DT)
        reference = plan_from_motion(vehicle, DT, s, v, a, j, slope(s))
        inst = NlpInstance(start=ego, slope_rad=slope(s), weights=preset(weights, vehicle.name), end_s_m=end[0], end_v_mps=end[1], end_a_mps2=end[2])
        warm = planner.nlp.warm_start
        cpu = time.thread_time()
        plan = planner.plan(inst, lambda ego=ego, ref=reference, inst=inst: bounded_rollout(vehicle, ego, ref.a_mps2, inst.slope_rad, DT))
        record.add(plan, 1e3 * (time.thread_time() - cpu), planner.nlp, inst, warm, method)
        ego, a_prev = execute_first_step(ego, plan, a_prev, vehicle.limits.jerk_max_mps3, DT)


def png_loop(vehicle, weights: str, method: str, segments: int, record: Record) -> None:
    """``segments`` 150 m segments at 20 m/s on the flat road, each planned once."""
    planner = EmatoPng(vehicle, PngSettings(v_desired_mps=20.0, segment_m=150.0), preset(weights, vehicle.name), DT, SolverSettings(method=method))
    flat = road.named("flat").slope_rad
    start = EgoState(0.0, 20.0, 0.0)
    for _ in range(segments):
        cpu = time.thread_time()
        plan = planner.plan_segment(start, flat)
        record.add(plan, 1e3 * (time.thread_time() - cpu), planner.emato.nlp, None, None, method)  # not compared
        start = EgoState(float(plan.s_m[-1]), float(plan.v_mps[-1]), float(plan.a_mps2[-1]))


def run_case(vehicle, variant: str, weights: str, method: str, steps: int, segments: int, compare_every: int) -> dict:
    """One case with one solver: timed, then (``compare_every`` > 0) checked in a second pass."""
    def loop(record: Record) -> dict:
        if variant == "PNG":
            png_loop(vehicle, weights, method, segments, record)
        elif variant == "FRENET":
            frenet_loop(vehicle, weights, method, steps, record)
        else:
            acc_loop(vehicle, variant, weights, method, steps, record)
        return record.summary()

    result = loop(Record(0))
    if compare_every and variant != "PNG" and method != "ipopt":
        checked = loop(Record(compare_every))
        result.update({key: checked[key] for key in ("obj_rel_gap_max", "obj_rel_excess_max", "lower_optimum_steps", "active_set_mismatches")})
    return result


def targets_met(results: dict[str, dict]) -> dict[str, object]:
    """The worst case of each target figure and whether it is met."""
    fast = [r["sqp"] for r in results.values()]
    speedup = min(r["speedup"] for r in results.values())
    p95 = max(r["p95_over_median"] for r in results.values())
    gaps = [f["obj_rel_gap_max"] for f in fast if f["obj_rel_gap_max"] is not None]
    gap = max(gaps) if gaps else None
    excesses = [f["obj_rel_excess_max"] for f in fast if f["obj_rel_excess_max"] is not None]
    excess = max(excesses) if excesses else None
    fallbacks = sum(f["fallbacks"] for f in fast)
    return {"speedup_min": speedup, "speedup_ok": speedup >= TARGETS["speedup_min"],
            "p95_over_median_max": p95, "p95_ok": p95 <= TARGETS["p95_over_median_max"],
            "obj_rel_gap_max": gap, "obj_gap_ok": gap is not None and gap <= TARGETS["obj_rel_gap_max"],
            "obj_rel_excess_max": excess, "obj_excess_ok": excess is not None and excess <= TARGETS["obj_rel_gap_max"],
            "lower_optimum_steps": sum(f["lower_optimum_steps"] or 0 for f in fast),
            "fallbacks": fallbacks, "fallbacks_ok": fallbacks == TARGETS["fallbacks"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="100 steps, 3 PnG segments, every 5th step compared (under a minute)")
    parser.add_argument("--steps", type=int, default=None, help="closed-loop steps per ACC/Frenet case (default 500, quick 100)")
    parser.add_argument("--segments", type=int, default=None, help="PnG segments (default 6, quick 3)")
    parser.add_argument("--compare-every", type=int, default=None, help="compare every n-th step with tight IPOPT, 0: never (default 1, quick 5)")
    parser.add_argument("--vehicle", default="truck")
    parser.add_argument("--case", action="append", default=None, metavar="VARIANT/PRESET", help="run only these cases (repeatable)")
    args = parser.parse_args()
    steps = args.steps or (100 if args.quick else 500)
    segments = args.segments or (3 if args.quick else 6)
    compare_every = args.compare_every if args.compare_every is not None else (5 if args.quick else 1)
    vehicle = vehicles.load(args.vehicle)
    cases = [c for c in CASES if args.case is None or "/".join(c) in args.case]
    load_before = os.getloadavg()
    started = time.perf_counter()
    results: dict[str, dict] = {}
    for variant, weights in cases:
        by_method = {method: run_case(vehicle, variant, weights, method, steps, segments, compare_every) for method in SOLVER_METHODS}
        fast, ipopt = by_method["sqp"], by_method["ipopt"]
        by_method["speedup"] = round(ipopt["median_ms"] / fast["median_ms"], 2)
        by_method["p95_over_median"] = round(fast["p95_ms"] / fast["median_ms"], 2)
        by_method["cpu_p95_over_median"] = round(fast["cpu_p95_ms"] / fast["cpu_median_ms"], 2)
        results[f"{variant}/{weights}"] = by_method
    report = {
        "vehicle": args.vehicle,
        "horizon_samples": {"acc": 50, "frenet": 51, "png": 76},
        "steps": steps,
        "png_segments": segments,
        "compare_every": compare_every,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "cpu_count": os.cpu_count(),
        "wall_s": round(time.perf_counter() - started, 1),
        "targets": targets_met(results),
        "results": results,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print_table(report)
    return 0


def print_table(report: dict) -> None:
    print(f"vehicle {report['vehicle']}, {report['steps']} steps, load {report['load_average_before']} -> "
          f"{report['load_average_after']}, {report['wall_s']} s")
    print(f"{'case':22} {'sqp med':>8} {'p95':>7} {'p95/med':>7} {'cpu':>5} {'ipopt med':>9} {'speedup':>7} {'iters':>5} "
          f"{'fallb':>5} {'rescue':>6} {'reach':>5} {'obj gap':>8} {'excess':>8} {'lower':>5} {'AS':>3}")
    for case, r in report["results"].items():
        fast, ipopt = r["sqp"], r["ipopt"]
        gap, excess = ("-" if fast[key] is None else f"{fast[key]:.1e}" for key in ("obj_rel_gap_max", "obj_rel_excess_max"))
        lower = "-" if fast["lower_optimum_steps"] is None else str(fast["lower_optimum_steps"])
        print(f"{case:22} {fast['median_ms']:8.3f} {fast['p95_ms']:7.3f} {r['p95_over_median']:7.2f} {r['cpu_p95_over_median']:5.2f} {ipopt['median_ms']:9.3f} "
              f"{r['speedup']:7.1f} {fast['iters_median']:5.1f} {fast['fallbacks']:5d} {fast['rescues']:6d} "
              f"{fast['end_out_of_reach']:5d} {gap:>8} {excess:>8} {lower:>5} {fast['active_set_mismatches']:3d}")
    print("targets:", json.dumps(report["targets"]))


if __name__ == "__main__":
    sys.exit(main())
