"""What the command line shows while and after running: progress bars and summary tables."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from emato_sumo.run import expected_steps
from emato_sumo.scenario import Run, ScenarioFile

TABLE_COLUMNS = {
    "algorithm": "algorithm", "vehicle_id": "ego", "distance_m": "distance m", "duration_s": "time s", "fuel_ml": "fuel mL",
    "mpg": "mpg", "avg_speed_mps": "speed m/s", "rms_jerk": "RMS jerk", "mean_abs_jerk": "|jerk|", "min_gap_m": "min gap m",
    "lane_changes": "lane changes", "closest_approach_m": "closest m", "overlap_steps": "overlaps",
    "collisions": "collisions", "n_solves": "solves", "n_fallbacks": "fallbacks", "solve_ms_median": "solve ms med",
    "solve_ms_p95": "solve ms p95", "plan_ms_median": "cand ms med", "sumo_fuel_ml": "SUMO mL", "sumo_mpg": "SUMO mpg", "wall_s": "wall s",
}


class _StepBar:
    """A tqdm bar over simulated time, advanced once per step."""

    def __init__(self, run: Run, index: int, total: int):
        steps = expected_steps(run)
        self._bar = tqdm(total=steps, desc=f"[{index}/{total}] {run.run_id}", unit="step", file=sys.stderr, leave=False, disable=None, dynamic_ncols=True)

    def __call__(self, k: int) -> None:
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def progress_bars(run: Run, index: int, total: int) -> _StepBar:
    """Progress bar factory for :func:`emato_sumo.run.execute_file`."""
    return _StepBar(run, index, total)


def print_summary(summary: pd.DataFrame, loaded: ScenarioFile, out_root: Path | None) -> None:
    """Print the per-ego summary table and where the results are."""
    extra = [k for k in loaded.base.sweep if k in summary.columns and k != "algorithm"]
    columns = extra + [c for c in TABLE_COLUMNS if c in summary.columns]
    table = summary[columns].rename(columns=TABLE_COLUMNS)
    with pd.option_context("display.max_columns", None, "display.width", 200, "display.float_format", "{:.4g}".format):
        print(table.to_string(index=False))
    root = Path(out_root or loaded.base.output.dir) / loaded.base.name
    print(f"results: {root}/")
