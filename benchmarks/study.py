"""A fixed slice of the paper study, run serially and in parallel: wall times, parallel efficiency.

    python benchmarks/study.py [--jobs 1,2] [--quick]

The slice (24 runs, written as a study file into a temporary folder):

* the ACC study (``scenarios/acc_combined.yaml``) on two cycles, HWFET and NYCC, for both
  vehicles and the three slopes, with EMATO-R (6 runs of two cycles each);
* the ablation on HWFET (``scenarios/ablation_hwfet.yaml``: four weight sets x three slopes,
  12 runs);
* six Frenet runs (``scenarios/paper_frenet.yaml``: the truck on the rolling road, the six
  algorithms, 2 200 m each).

Each ``--jobs`` value runs the whole slice as a user runs it, ``python -m emato_sumo STUDY
--jobs N --force --out <temporary folder>`` in a fresh process, and is timed around that
command (imports, worker start-up, SUMO start-up and the CSV files included). Before the
timed commands a ``--quick`` pass of the slice runs once, so that every NLP problem the slice
needs is compiled and cached (compiling one takes about 14 s; a study compiles nothing once
the cache holds it). Printed per ``--jobs`` value: the wall time, the total steps of all
egos (timeseries rows), the wall time per step, the load average before and after; and the
parallel efficiency of each ``N > 1`` against ``--jobs 1``: ``T1 / (N TN)`` (issue 16,
target 4: at least 90 % on 2 cores). On a machine shared with other work the efficiency is
bounded by the cores the others leave free: compare the load average with the core count.

``--quick`` runs the slice shortened (ACC and ablation 60 s, Frenet 300 m) for a fast check.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SLICE = [
    {"file": str(SCENARIOS / "acc_combined.yaml"), "set": ["cycle=[HWFET, NYCC]", "sweep.algorithm=[EMATO-R]"]},
    {"file": str(SCENARIOS / "ablation_hwfet.yaml"), "set": []},
    {"file": str(SCENARIOS / "paper_frenet.yaml"), "set": ["sweep.vehicle=[truck]", "sweep.slope=[rolling]"]},
]
QUICK = {"acc_combined.yaml": ["stop.time_s=60"], "ablation_hwfet.yaml": ["stop.time_s=60"], "paper_frenet.yaml": ["stop.distance_m=300"]}


def write_study(folder: Path, quick: bool) -> Path:
    """The slice as a study file in ``folder`` (shortened with ``quick``)."""
    entries = [{"file": e["file"], "set": e["set"] + (QUICK[Path(e["file"]).name] if quick else [])} for e in SLICE]
    path = folder / ("slice_quick.yaml" if quick else "slice.yaml")
    path.write_text(yaml.safe_dump({"studies": entries}, sort_keys=False))
    return path


def run_study(study: Path, jobs: int, out: Path) -> dict:
    """Run ``study`` with ``jobs`` workers into ``out``; its wall time, steps and load average."""
    command = [sys.executable, "-m", "emato_sumo", str(study), "--jobs", str(jobs), "--force", "--out", str(out)]
    load_before = os.getloadavg()
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    summaries = sorted(out.glob("*/*/summary.csv"))
    steps = sum(len(pd.read_csv(p.with_name("timeseries.csv"), usecols=["role"]).query("role == 'ego'")) for p in summaries)
    return {"jobs": jobs, "runs": len(summaries), "wall_s": round(wall, 2), "steps": steps, "ms_per_step": round(1e3 * wall / steps, 4),
            "load_average_before": load_before, "load_average_after": os.getloadavg()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", default="1,2", help="worker counts to time (default 1,2)")
    parser.add_argument("--quick", action="store_true", help="time the shortened slice instead")
    args = parser.parse_args()
    jobs = [int(j) for j in args.jobs.split(",")]
    with tempfile.TemporaryDirectory(prefix="emato_study_") as scratch:
        folder = Path(scratch)
        run_study(write_study(folder, quick=True), 1, folder / "warm_up")  # compiles and caches the NLP problems
        study = write_study(folder, args.quick)
        results = [run_study(study, n, folder / f"jobs{n}") for n in jobs]
    serial = next((r["wall_s"] for r in results if r["jobs"] == 1), None)
    for r in results:
        if serial is not None and r["jobs"] > 1:
            r["parallel_efficiency"] = round(serial / (r["jobs"] * r["wall_s"]), 3)
    print(json.dumps({"slice": SLICE, "quick": args.quick, "cores": os.cpu_count(), "results": results}, indent=2))


if __name__ == "__main__":
    main()
