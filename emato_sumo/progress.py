"""What the command line shows while and after running: progress bars and summary tables."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from emato_sumo.run import expected_steps
from emato_sumo.scenario import Run, ScenarioFile
from emato_sumo.sweep import PlannedRun, RunFailure, SweepListener

TABLE_COLUMNS = {
    "algorithm": "algorithm", "vehicle_id": "ego", "distance_m": "distance m", "duration_s": "time s", "fuel_ml": "fuel mL",
    "mpg": "mpg", "avg_speed_mps": "speed m/s", "rms_jerk": "RMS jerk", "mean_abs_jerk": "|jerk|", "min_gap_m": "min gap m",
    "lane_changes": "lane changes", "closest_approach_m": "closest m", "overlap_steps": "overlaps",
    "collisions": "collisions", "n_solves": "solves", "n_fallbacks": "fallbacks", "solve_ms_median": "solve ms med",
    "solve_ms_p95": "solve ms p95", "plan_ms_median": "cand ms med", "sumo_fuel_ml": "SUMO mL", "sumo_mpg": "SUMO mpg", "wall_s": "wall s",
}


class _StepBar:
    """A tqdm bar over simulated time, advanced once per step."""

    def __init__(self, run: Run, position: int):
        self._bar = tqdm(total=expected_steps(run), desc=run.run_id, unit="step", file=sys.stderr, leave=False, disable=None,
                         dynamic_ncols=True, position=position)

    def __call__(self, k: int) -> None:
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def result_line(summary: pd.DataFrame) -> str:
    """One line of a finished run's figures (the mean over its egos when it has several)."""
    egos = f" ({len(summary)} egos, mean)" if len(summary) > 1 else ""
    row = summary.mean(numeric_only=True)
    return (f"mpg {row['mpg']:.2f} (SUMO {row['sumo_mpg']:.2f}), {row['avg_speed_mps']:.2f} m/s, "
            f"RMS jerk {row['rms_jerk']:.3f} m/s^3, {row['n_fallbacks']:.0f} fallbacks, {row['wall_s']:.0f} s{egos}")


class SweepProgress(SweepListener):
    """The command line's view of a sweep: a bar over runs (done / total, ETA), one line per
    finished run, a bar over steps for a run executed in this process."""

    def __init__(self) -> None:
        self._bar: tqdm | None = None
        self._done = self._total = 0

    def planned(self, pending: Sequence[PlannedRun], skipped: Sequence[PlannedRun], workers: str) -> None:
        if skipped:
            shown = ", ".join(item.label for item in skipped[:5]) + (", ..." if len(skipped) > 5 else "")
            tqdm.write(f"skipped {len(skipped)} finished run(s) (--force reruns them): {shown}", file=sys.stderr)
        self._total = len(pending)
        if self._total > 1:
            tqdm.write(f"running {self._total} run(s) in {workers}", file=sys.stderr)
            self._bar = tqdm(total=self._total, desc="runs", unit="run", file=sys.stderr, disable=None, dynamic_ncols=True)

    def run_progress(self, item: PlannedRun) -> _StepBar:
        return _StepBar(item.run, position=0 if self._bar is None else 1)

    def finished(self, item: PlannedRun, summary: pd.DataFrame | None, failure: RunFailure | None) -> None:
        self._done += 1
        if failure is None:
            text = result_line(summary)
        elif failure.input_error:
            text = f"input error: {failure.message}"
        else:
            text = f"FAILED: {failure.message} (traceback in {failure.error_file})"
        tqdm.write(f"[{self._done}/{self._total}] {item.label}: {text}", file=sys.stderr)
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def print_summary(summary: pd.DataFrame, loaded: ScenarioFile, out_root: Path | None) -> None:
    """Print the per-ego summary table and where the results are."""
    extra = [k for k in loaded.base.sweep if k in summary.columns and k != "algorithm"]
    columns = extra + [c for c in TABLE_COLUMNS if c in summary.columns]
    table = summary[columns].rename(columns=TABLE_COLUMNS)
    with pd.option_context("display.max_columns", None, "display.width", 200, "display.float_format", "{:.4g}".format):
        print(table.to_string(index=False))
    root = Path(out_root or loaded.base.output.dir) / loaded.base.name
    print(f"results: {root}/")
