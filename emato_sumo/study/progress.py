"""What the console shows while a sweep runs: a bar over its runs, a line per finished run and
a bar over the steps of a run executed in this process.

On a terminal a run's step bar has its total and an ETA whenever its length is known in advance
(the kind's ``expected_steps``: exact for car following, nominal for a distance to drive);
when stderr is not a terminal (a log file, a batch job) the run prints one line per 10 % of its
steps instead, and one when it ends.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import pandas as pd
from tqdm import tqdm

from emato_sumo.study.run import expected_steps
from emato_sumo.study.sweep import PlannedRun, RunFailure, SweepListener, waiting_message

LOG_EVERY = 0.1  # share of a run's steps between two lines when stderr is not a terminal
LOG_EVERY_STEPS_UNKNOWN = 1000  # steps between two lines when the run's length is unknown


def _duration(seconds: float) -> str:
    """``seconds`` as ``1:02:03``, ``2:03`` or ``3 s``."""
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours}:{minutes:02d}:{secs:02d}"
    return f"{minutes}:{secs:02d}" if minutes else f"{secs} s"


class _LogLines:
    """Progress as text lines, for a stderr that is not a terminal: one per ``LOG_EVERY`` of
    ``total`` steps (every ``LOG_EVERY_STEPS_UNKNOWN`` without a total)."""

    def __init__(self, description: str, total: int | None, stream: TextIO):
        self._description, self._total, self._stream = description, total, stream
        self._started = time.perf_counter()
        self._steps = 0
        self._next = self._interval()

    def _interval(self) -> int:
        return max(1, round(LOG_EVERY * self._total)) if self._total else LOG_EVERY_STEPS_UNKNOWN

    def _print(self, text: str) -> None:
        print(f"{self._description}: {text}", file=self._stream, flush=True)

    def update(self) -> None:
        """Count one step; print a line when the next tenth (or thousand) is reached."""
        self._steps += 1
        if self._steps < self._next:
            return
        self._next += self._interval()
        elapsed = time.perf_counter() - self._started
        if self._total:
            left = elapsed * max(self._total - self._steps, 0) / self._steps
            self._print(f"{100 * self._steps / self._total:3.0f} % ({self._steps}/{self._total} steps, "
                        f"{_duration(elapsed)}, about {_duration(left)} left)")
        else:
            self._print(f"{self._steps} steps, {_duration(elapsed)}")

    def close(self) -> None:
        """Nothing more to print: the sweep reports the finished run on a line of its own."""


class StepProgress:
    """The progress of one run over its steps (called once per step, closed at the end): a tqdm
    bar on a terminal (at line ``position``), :class:`_LogLines` otherwise. Both start at the
    first step, so that the time spent building the planners (and compiling their NLPs) does
    not count in the ETA."""

    def __init__(self, description: str, total: int | None, stream: TextIO | None = None, position: int = 0):
        self._description, self._total, self._position = description, total, position
        self._stream = stream or sys.stderr
        self._bar: tqdm | _LogLines | None = None

    def __call__(self, k: int) -> None:
        if self._bar is None:
            self._bar = (tqdm(total=self._total, desc=self._description, unit="step", file=self._stream, leave=False,
                              dynamic_ncols=True, position=self._position)
                         if self._stream.isatty() else _LogLines(self._description, self._total, self._stream))
        self._bar.update()

    def close(self) -> None:
        """End the bar (or print the last line)."""
        if self._bar is not None:
            self._bar.close()


def result_line(summary: pd.DataFrame) -> str:
    """One line of a finished run's figures (the mean over its egos when it has several)."""
    egos = f" ({len(summary)} egos, mean)" if len(summary) > 1 else ""
    row = summary.mean(numeric_only=True)
    return (f"mpg {row['mpg']:.2f} (SUMO {row['sumo_mpg']:.2f}), {row['avg_speed_mps']:.2f} m/s, "
            f"RMS jerk {row['rms_jerk']:.3f} m/s^3, {row['n_fallbacks']:.0f} fallbacks, {row['wall_s']:.0f} s{egos}")


class SweepProgress(SweepListener):
    """The command line's view of a sweep: a bar over runs (done / total, ETA), one line per
    finished run, a step progress (:class:`StepProgress`) for a run executed in this process."""

    def __init__(self) -> None:
        self._bar: tqdm | None = None
        self._done = self._total = 0

    def waiting(self, folder: Path, holder: int | None) -> None:
        tqdm.write(waiting_message(folder, holder), file=sys.stderr)

    def planned(self, pending: Sequence[PlannedRun], skipped: Sequence[PlannedRun], workers: str) -> None:
        if skipped:
            shown = ", ".join(item.label for item in skipped[:5]) + (", ..." if len(skipped) > 5 else "")
            tqdm.write(f"skipped {len(skipped)} finished run(s) (--force reruns them): {shown}", file=sys.stderr)
        self._total = len(pending)
        if self._total > 1:
            tqdm.write(f"running {self._total} run(s) in {workers}", file=sys.stderr)
            self._bar = tqdm(total=self._total, desc="runs", unit="run", file=sys.stderr, disable=None, dynamic_ncols=True)

    def run_progress(self, item: PlannedRun) -> StepProgress:
        return StepProgress(item.run.run_id, expected_steps(item.run), position=0 if self._bar is None else 1)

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
