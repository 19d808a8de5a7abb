"""Solve times of the EMATO NLP variants in closed loop, fast solver vs IPOPT.

For each variant and solver, a closed loop of ``--steps`` replanning steps (0.1 s each) on
the rolling road: the ACC variants follow a synthetic leader (two superposed speed waves,
10 to 20 m/s), the Frenet BVP re-times a quintic reference to a moving end state, the PnG
BVP plans six 150 m segments. Every step the same instance is also solved by IPOPT at a
tight tolerance from the same warm start; ``obj_rel_gap_max`` is the largest relative
objective difference and ``active_set_mismatches`` the number of steps whose active bound
sets differ; those come from a second pass of the same (deterministic) loop, so the reference
solves do not disturb the timed ones. Times are wall times of the planning call (Python
included) in ms.

    python benchmarks/solver.py            # table
    python benchmarks/solver.py --json     # one JSON object
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from emato_sumo import road, vehicles
from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import bounded_rollout, execute_first_step, plan_from_motion, sample_polynomial
from emato_sumo.planning.nlp import NlpInstance, Variant
from emato_sumo.planning.png import EmatoPng
from emato_sumo.planning.settings import AccSettings, PngSettings
from emato_sumo.planning.solver_settings import SOLVER_METHODS, SolverSettings
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS

DT = 0.1
ACC_WEIGHTS = PRESETS["acc_2024"]
HOLISTIC = PRESETS["holistic"]
PNG_WEIGHTS = PRESETS["png"]


def leader_state(t: float) -> tuple[float, float, float]:
    """Synthetic leader: v = 15 + 4 sin(2 pi t / 40) + 1.5 sin(2 pi t / 13) [m/s]; (s, v, a) at t."""
    w1, w2 = 2 * np.pi / 40, 2 * np.pi / 13
    s = 100.0 + 15.0 * t + 4.0 / w1 * (1 - np.cos(w1 * t)) + 1.5 / w2 * (1 - np.cos(w2 * t))
    v = 15.0 + 4.0 * np.sin(w1 * t) + 1.5 * np.sin(w2 * t)
    a = 4.0 * w1 * np.cos(w1 * t) + 1.5 * w2 * np.cos(w2 * t)
    return s, v, a


class Record:
    """Collects per-step figures of one (variant, solver) loop."""

    def __init__(self) -> None:
        self.ms: list[float] = []
        self.iters: list[int] = []
        self.gaps: list[float] = []
        self.mismatches = 0
        self.fallbacks = 0

    def compare(self, nlp, inst: NlpInstance, warm, plan) -> None:
        if plan.fallback or warm is None:
            return
        reference = nlp.solve_reference(inst, warm)
        if not reference.success:
            return
        outcome = nlp.last_outcome
        self.gaps.append(abs(outcome.objective - reference.objective) / max(1.0, abs(reference.objective)))
        self.mismatches += outcome.active_bounds(1e-5) != reference.active_bounds(1e-5)

    def summary(self) -> dict[str, float]:
        ms = np.array(self.ms[1:] or self.ms)  # the first (cold) solve is reported in max_ms only
        return {
            "steps": len(self.ms),
            "median_ms": round(float(np.median(ms)), 4),
            "p95_ms": round(float(np.percentile(ms, 95)), 4),
            "max_ms": round(float(np.max(self.ms)), 3),
            "iters_median": float(np.median(self.iters)),
            "fallbacks": self.fallbacks,
            "obj_rel_gap_max": float(max(self.gaps)) if self.gaps else None,
            "active_set_mismatches": self.mismatches,
        }


def acc_loop(vehicle, algorithm: str, solver: str, steps: int, compare: bool) -> dict:
    planner = EmatoAcc(vehicle, Variant(algorithm), AccSettings(), ACC_WEIGHTS, Horizon(50, DT), SolverSettings(method=solver))
    slope = road.named("rolling").slope_rad
    record = Record()
    ego, a_prev = EgoState(47.5, 15.0, 0.0), None
    for step in range(steps):
        leader = constant_acceleration_prediction(*leader_state(step * DT), planner.horizon.n + 1, DT)
        inst = planner.instance(ego, leader, slope)
        warm = planner.emato.nlp.warm_start
        plan = planner.plan(ego, leader, slope)
        record.ms.append(plan.solve_ms)
        record.iters.append(plan.iterations)
        record.fallbacks += plan.fallback
        if compare:
            record.compare(planner.emato.nlp, inst, warm, plan)
        ego, a_prev, _ = execute_first_step(ego, plan, a_prev, vehicle.limits.jerk_max_mps3, DT)
    return record.summary()


def frenet_loop(vehicle, solver: str, steps: int, compare: bool) -> dict:
    """Re-time a quintic reference every step: start = ego, end = (s + 95 m, 19.44 m/s, 0) at 5 s."""
    n = 51
    planner = EmatoPlanner(vehicle, Variant.FRENET, n, DT, SolverSettings(method=solver))
    slope = road.named("rolling").slope_rad
    record = Record()
    ego, a_prev = EgoState(100.0, 17.0, 0.0), None
    for _ in range(steps):
        end = (ego.s_m + 95.0, 70 / 3.6, 0.0)
        s, v, a, j = sample_polynomial(quintic(ego.s_m, ego.v_mps, ego.a_mps2, *end, (n - 1) * DT), n, DT)
        reference = plan_from_motion(vehicle, DT, s, v, a, j, slope(s))
        inst = NlpInstance(start=ego, slope_rad=slope(s), weights=HOLISTIC, end_s_m=end[0], end_v_mps=end[1], end_a_mps2=end[2])
        warm = planner.nlp.warm_start
        plan = planner.plan(inst, lambda ego=ego, ref=reference, inst=inst: bounded_rollout(vehicle, ego, ref.a_mps2, inst.slope_rad, DT))
        record.ms.append(plan.solve_ms)
        record.iters.append(plan.iterations)
        record.fallbacks += plan.fallback
        if compare:
            record.compare(planner.nlp, inst, warm, plan)
        ego, a_prev, _ = execute_first_step(ego, plan, a_prev, vehicle.limits.jerk_max_mps3, DT)
    return record.summary()


def png_loop(vehicle, solver: str, segments: int, compare: bool) -> dict:
    """Six 150 m segments at 20 m/s on the flat road, each planned once (cold, from CC)."""
    planner = EmatoPng(vehicle, PngSettings(v_desired_mps=20.0, segment_m=150.0), PNG_WEIGHTS, DT, SolverSettings(method=solver))
    flat = road.named("flat").slope_rad
    record = Record()
    start = EgoState(0.0, 20.0, 0.0)
    for _ in range(segments):
        plan = planner.plan_segment(start, flat)
        record.ms.append(plan.solve_ms)
        record.iters.append(plan.iterations)
        record.fallbacks += plan.fallback
        start = EgoState(float(plan.s_m[-1]), float(plan.v_mps[-1]), float(plan.a_mps2[-1]))
    return record.summary()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--steps", type=int, default=500, help="closed-loop steps per ACC/Frenet run (default 500)")
    parser.add_argument("--vehicle", default="truck")
    parser.add_argument("--no-compare", action="store_true", help="skip the tight IPOPT reference solves")
    args = parser.parse_args()
    vehicle = vehicles.load(args.vehicle)
    compare = not args.no_compare
    load_before = os.getloadavg()
    started = time.perf_counter()
    def measure(loop, *loop_args) -> dict:
        # Timed without the reference solves (they would evict the solver's data from the caches
        # between two timed solves), then repeated with them for the optimality figures: the
        # loop is deterministic, so the second pass meets the same instances.
        result = loop(*loop_args, False)
        if compare:
            checked = loop(*loop_args, True)
            result.update(obj_rel_gap_max=checked["obj_rel_gap_max"], active_set_mismatches=checked["active_set_mismatches"])
        return result

    results: dict[str, dict[str, dict]] = {}
    for variant in ("EMATO-R", "EMATO-B", "EMATO-V"):
        results[variant] = {solver: measure(acc_loop, vehicle, variant, solver, args.steps) for solver in SOLVER_METHODS}
    results["FRENET"] = {solver: measure(frenet_loop, vehicle, solver, args.steps) for solver in SOLVER_METHODS}
    results["PNG"] = {solver: measure(png_loop, vehicle, solver, 6) for solver in SOLVER_METHODS}
    report = {
        "vehicle": args.vehicle,
        "horizon_samples": {"acc": 50, "frenet": 51, "png": 76},
        "steps": args.steps,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "cpu_count": os.cpu_count(),
        "wall_s": round(time.perf_counter() - started, 1),
        "results": results,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"vehicle {args.vehicle}, {args.steps} steps, load {report['load_average_before']} -> {report['load_average_after']}")
    print(f"{'variant':9} {'solver':6} {'median':>8} {'p95':>8} {'max':>8} {'iters':>6} {'fallb':>6} {'obj gap':>9} {'AS diff':>7}")
    for variant, by_solver in results.items():
        for solver, r in by_solver.items():
            gap = "-" if r["obj_rel_gap_max"] is None else f"{r['obj_rel_gap_max']:.1e}"
            print(f"{variant:9} {solver:6} {r['median_ms']:8.3f} {r['p95_ms']:8.3f} {r['max_ms']:8.1f} {r['iters_median']:6.1f} {r['fallbacks']:6d} {gap:>9} {r['active_set_mismatches']:7d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
