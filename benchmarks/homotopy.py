"""The QP homotopy of the SQP (``kkt_solve``) on the QPs of EMATO-B closed loops: steps, verdicts
and CPU time, without and with the test that gives a cycling homotopy up.

Records every QP the SQP solves in ``acc_combined.yaml`` runs (EMATO-B, truck, flat; one run
per ``--cycle``, the first ``--seconds`` of it; the QPs as ``benchmarks/qp_solvers.py`` records
them), then solves each from its warm start with the ``L D L'`` steps of
:mod:`~emato_sumo.planning.solver.kkt_step`, the SQP's limits, ``max_visits`` = 0 (the homotopy
runs to its cap) and ``HOMOTOPY_VISITS``; with ``--against FILE`` also with that version of
``kkt_step.c`` (``max_visits`` = 0; e.g. ``git show main:emato_sumo/planning/solver/kkt_step.c``)
to check that it takes the same steps to the same outputs, bit for bit, on every QP. Both
sources are compiled here by ``gcc`` with ``FLAGS`` (whatever the package's own build uses), so
that their times compare. Per cycle: the QPs, those solved by both, whether
every solved QP's outputs are equal to the bit, the homotopies that ran to the cap
(``capped``: none solved) and those given up, steps on sets in all and the thread CPU time of
the solves (the least of ``--repeat`` solves per QP, the versions taking turns on each QP; the
machine's load is printed; time ratios are indicative).

    python benchmarks/homotopy.py --cycle NYCC --seconds 120
    python benchmarks/homotopy.py --against /tmp/kkt_step_main.c --json
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qp_solvers import RecordedQp, recording  # noqa: E402 - the sibling benchmark's recorder

import emato_sumo  # noqa: E402
from emato_sumo.planning.solver import newton_sqp  # noqa: E402
from emato_sumo.planning.solver.kkt_step import KKT_SYMBOLS, SOURCE, KktPattern, KktStep, kkt_library  # noqa: E402
from emato_sumo.study.scenario import parse_override  # noqa: E402
from emato_sumo.world.cycles import CYCLE_NAMES  # noqa: E402

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "acc_combined.yaml"
FLAGS = ("-O2", "-fPIC", "-shared")  # of gcc, for both versions of kkt_step.c


def record(cycle: str, seconds: float, out: Path) -> tuple[KktPattern, list[RecordedQp]]:
    """The pattern and the QPs of the SQP in the first ``seconds`` of ``cycle``."""
    qps, problems = [], []
    overrides = dict(parse_override(item) for item in
                     ("vehicle=truck", "slope=flat", "algorithm=EMATO-B", f"cycle={cycle}", f"stop.time_s={seconds:g}"))
    with recording(qps, problems):
        emato_sumo.run_scenario(str(SCENARIO), overrides=overrides, out=out, force=True)
    return problems[0].sqp.kkt, qps


def built(source: Path, path: Path) -> ctypes.CDLL:
    """``source`` (a version of kkt_step.c) compiled to ``path`` with ``FLAGS``, loaded with
    :func:`kkt_library`'s signatures (a ``kkt_solve`` without ``max_visits`` ignores it)."""
    subprocess.run(["gcc", *FLAGS, "-o", str(path), str(source), "-lm"], check=True)
    library, ours = ctypes.CDLL(str(path)), kkt_library()
    for name in KKT_SYMBOLS:
        getattr(library, name).restype, getattr(library, name).argtypes = getattr(ours, name).restype, getattr(ours, name).argtypes
    return library


def solve_all(solvers: list[tuple[ctypes.CDLL, int]], pattern: KktPattern, qps: list[RecordedQp],
              repeat: int) -> list[list[tuple[int, int, list[np.ndarray]]]]:
    """Per solver ``(library, max_visits)``, per QP: thread CPU time [ns] (the least of
    ``repeat`` solves), steps on sets and the outputs of ``kkt_solve``. The solvers take turns
    on each QP, so that a change in the machine's load falls on all of them alike."""
    buffers = [np.zeros_like(b) for b in (*qps[0].data, qps[0].lam_x, qps[0].lam_a)]
    steps_of = [KktStep(library, pattern, tuple(buffers)) for library, _ in solvers]
    rows: list[list] = [[] for _ in solvers]

    def load(qp: RecordedQp) -> None:  # the QP and its warm start into the steps' buffers
        for buffer, values in zip(buffers, (*qp.data, qp.lam_x, qp.lam_a), strict=True):
            buffer[:] = values

    for qp in qps:
        cpu_ns: list[list[int]] = [[] for _ in solvers]
        for _ in range(repeat):
            for s, (step, (_, max_visits)) in enumerate(zip(steps_of, solvers, strict=True)):
                load(qp)
                started = time.thread_time_ns()
                step.solve(newton_sqp.ACTIVE_SET_UPDATES, newton_sqp.HOMOTOPY_STEPS, max_visits)
                cpu_ns[s].append(time.thread_time_ns() - started)
        for s, (step, (_, max_visits)) in enumerate(zip(steps_of, solvers, strict=True)):  # the outputs, solved once more
            load(qp)
            outputs, steps = step.solve(newton_sqp.ACTIVE_SET_UPDATES, newton_sqp.HOMOTOPY_STEPS, max_visits)
            rows[s].append((min(cpu_ns[s]), steps, [o.copy() for o in outputs]))
    return rows


def compare(reference: list, other: list) -> dict:
    """Verdicts and outputs of ``other`` against ``reference`` (rows of :func:`solve_all`)."""
    solved = [r[2][0][0] == 1 for r in reference]
    same_verdict = all((o[2][0][0] == 1) == s for o, s in zip(other, solved, strict=True))
    same = [all(np.array_equal(a, b, equal_nan=True) for a, b in zip(r[2], o[2], strict=True)) for r, o in zip(reference, other, strict=True)]
    equal = all(e for e, s in zip(same, solved, strict=True) if s)
    every = all(same)
    return {"same_verdicts": same_verdict, "solved_outputs_bitwise_equal": equal, "all_outputs_bitwise_equal": every,
            "more_steps": sum(o[1] > r[1] for r, o in zip(reference, other, strict=True))}


def figures(rows: list) -> dict:
    """Steps and CPU time of one pass."""
    cap = 1 + newton_sqp.ACTIVE_SET_UPDATES + newton_sqp.HOMOTOPY_STEPS - 1
    steps = np.array([r[1] for r in rows])
    solved = np.array([r[2][0][0] == 1 for r in rows])
    cpu_us = np.array([r[0] for r in rows]) / 1e3
    return {"solved": int(solved.sum()), "capped": int((steps == cap).sum()), "steps": int(steps.sum()),
            "steps_unsolved": int(steps[~solved].sum()), "cpu_ms": round(float(cpu_us.sum()) / 1e3, 1),
            "cpu_us_per_step": round(float(cpu_us.sum() / steps.sum()), 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycle", action="append", default=None, choices=CYCLE_NAMES, help="drive cycle (repeatable; default all seven)")
    parser.add_argument("--seconds", type=float, default=400.0, help="simulated seconds of each cycle")
    parser.add_argument("--against", type=Path, help="another kkt_step.c to compare with (max_visits = 0)")
    parser.add_argument("--repeat", type=int, default=1, help="solves of each QP, the least CPU time kept")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if kkt_library() is None:
        parser.error("the homotopy needs a C compiler")
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        library = built(SOURCE, Path(folder) / "kkt_step.so")
        other = built(args.against, Path(folder) / "kkt_step_other.so") if args.against else None
        for cycle in args.cycle or CYCLE_NAMES:
            pattern, qps = record(cycle, args.seconds, Path(folder) / cycle)
            solvers = [(library, 0), (library, newton_sqp.HOMOTOPY_VISITS)] + ([(other, 0)] if other is not None else [])
            capped, given_up, *against = solve_all(solvers, pattern, qps, args.repeat)
            result = {"qps": len(qps), "max_visits_0": figures(capped), f"max_visits_{newton_sqp.HOMOTOPY_VISITS}": figures(given_up),
                      "given_up": sum(g[1] < c[1] for c, g in zip(capped, given_up, strict=True)), **compare(capped, given_up)}
            if against:
                result["against"] = {**figures(against[0]), **compare(against[0], capped),
                                     "steps_equal": all(a[1] == c[1] for a, c in zip(against[0], capped, strict=True))}
            results[cycle] = result
    report = {"seconds": args.seconds, "load_average": [round(x, 2) for x in os.getloadavg()], "cycles": results}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"EMATO-B, truck, flat, the first {args.seconds:g} s of each cycle; load average {report['load_average']}")
    keys = ("solved", "capped", "steps", "steps_unsolved", "cpu_ms", "cpu_us_per_step")
    print(f"{'cycle':12} {'QPs':>6} {'visits':>6} " + " ".join(f"{k:>14}" for k in keys) + "  given up, verdicts same, solved bitwise equal")
    for cycle, result in results.items():
        for label in ("max_visits_0", f"max_visits_{newton_sqp.HOMOTOPY_VISITS}"):
            extra = f"  {result['given_up']}, {result['same_verdicts']}, {result['solved_outputs_bitwise_equal']}" if label != "max_visits_0" else ""
            print(f"{cycle:12} {result['qps']:6d} {label[11:]:>6} " + " ".join(f"{result[label][k]:>14g}" for k in keys) + extra)
        if "against" in result:
            a = result["against"]
            print(f"{cycle:12} {'':6} {'other':>6} " + " ".join(f"{a[k]:>14g}" for k in keys)
                  + f"  steps equal {a['steps_equal']}, verdicts same {a['same_verdicts']}, all outputs bitwise equal {a['all_outputs_bitwise_equal']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
