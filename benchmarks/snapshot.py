"""Summary numbers of every shipped scenario on short runs, saved and compared.

A refactoring must not change what the shipped scenarios compute. This script runs each
file in ``scenarios/`` with a short stop limit (below) through the command line and keeps
the summary CSVs; ``compare`` then checks two such folders column by column (timing columns
left out) and prints every difference.

    python benchmarks/snapshot.py run DIR        # e.g. before a change
    python benchmarks/snapshot.py run DIR2       # after it
    python benchmarks/snapshot.py compare DIR DIR2 [--rtol 1e-9]

Exit status of ``compare``: 0 when every number agrees within ``--rtol``, 1 otherwise.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
# Short limits per shipped scenario: enough steps to exercise every planner and fallback path.
LIMITS = {
    "acc_hwfet": ["stop.time_s=30"],
    "acc_combined": ["stop.time_s=8"],
    "ablation_hwfet": ["stop.time_s=20"],
    "png_900m": [],
    "frenet_3lane": ["stop.distance_m=250"],
    "paper_frenet": ["stop.distance_m=60"],
}
TIMING_COLUMNS = ("wall_s", "solve_ms_median", "solve_ms_p95", "plan_ms_median")


def run(out: Path) -> None:
    """Run every shipped scenario with its short limit into ``out``."""
    for path in sorted(SCENARIOS.glob("*.yaml")):
        limits = LIMITS.get(path.stem)
        if limits is None:
            continue
        command = [sys.executable, "-m", "emato_sumo", str(path), "--out", str(out), *(f"--set={item}" for item in limits)]
        print(" ".join(command), flush=True)
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def compare(before: Path, after: Path, rtol: float) -> int:
    """Print the differences between two snapshot folders; the number of differing values."""
    differences = 0
    paths = sorted(p.relative_to(before) for p in before.glob("*/*/summary.csv"))
    if not paths:
        print(f"no summaries under {before}")
        return 1
    for relative in paths:
        if not (after / relative).is_file():
            print(f"{relative}: missing in {after}")
            differences += 1
            continue
        a, b = pd.read_csv(before / relative), pd.read_csv(after / relative)
        for column in a.columns:
            if column in TIMING_COLUMNS:
                continue
            if column not in b.columns:
                print(f"{relative}: column {column} missing in {after}")
                differences += 1
                continue
            x, y = a[column], b[column]
            if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
                same = np.isclose(x.to_numpy(float), y.to_numpy(float), rtol=rtol, atol=0.0, equal_nan=True)
            else:
                same = (x.astype(str) == y.astype(str)).to_numpy()
            for row in np.flatnonzero(~same):
                print(f"{relative} [{a['vehicle_id'].iloc[row]}] {column}: {x.iloc[row]!r} -> {y.iloc[row]!r}")
                differences += 1
    print(f"{len(paths)} summaries compared, {differences} differences (rtol {rtol:g})")
    return differences


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("run").add_argument("out", type=Path)
    check = commands.add_parser("compare")
    check.add_argument("before", type=Path)
    check.add_argument("after", type=Path)
    check.add_argument("--rtol", type=float, default=1e-9)
    args = parser.parse_args()
    if args.command == "run":
        run(args.out)
        return 0
    return 1 if compare(args.before, args.after, args.rtol) else 0


if __name__ == "__main__":
    sys.exit(main())
