"""The Python API: run a scenario, from a file or a mapping, and get its results.

    >>> import emato_sumo
    >>> results = emato_sumo.run_scenario("acc_hwfet", overrides={"stop.time_s": 30})  # a shipped scenario
    >>> results.summary[["algorithm", "fuel_ml", "sumo_fuel_ml", "mpg"]]      # one row per ego
    >>> timeseries = pd.read_csv(results.run_dir() / "timeseries.csv")

It runs exactly what ``python -m emato_sumo SCENARIO.yaml`` runs and writes the same folder
(``<output.dir>/<name>/<run id>/``, see docs/usage.md, "Results"); the summary is returned as
a pandas DataFrame. Invalid input raises :class:`~emato_sumo.errors.InputError` (a
``ValueError``) naming the source, the key and what is allowed, before anything runs; so does
an argument of the wrong type (``overrides`` that is not a mapping of dotted keys, ``jobs``
that is not a whole number of at least 1), naming the parameter.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path
from typing import Any

import pandas as pd

from emato_sumo.errors import InputError
from emato_sumo.study import scenario as scenarios
from emato_sumo.study.outputs import results_dir
from emato_sumo.study.scenario import ScenarioFile
from emato_sumo.study.shipped import locate

OVERRIDES_SOURCE = "overrides"  # how errors name a bad entry of ``overrides``
JOBS_SOURCE = "jobs"
OVERRIDES_EXAMPLE = "{'stop.time_s': 30}"


@dataclass(frozen=True)
class ScenarioResults:
    """What :func:`run_scenario` returns: the summary (one row per ego and run, the columns of
    ``summary.csv``) and the scenario's results folder ``<output.dir>/<name>/``, which holds
    one folder per run (``run_dir``). Unpacks as ``summary, path = run_scenario(...)``."""

    summary: pd.DataFrame
    path: Path

    def __iter__(self) -> Iterator[Any]:
        return iter((self.summary, self.path))

    def run_dir(self, run_id: str | None = None) -> Path:
        """The folder of run ``run_id`` (``timeseries.csv``, ``summary.csv``, ``scenario.yaml``,
        ``network.net.xml``, SUMO's outputs); may be left out when there is only one run."""
        run_ids = list(dict.fromkeys(self.summary["run_id"]))
        if run_id is None:
            if len(run_ids) != 1:
                raise ValueError(f"this scenario has {len(run_ids)} runs: name one of {', '.join(run_ids)}")
            run_id = run_ids[0]
        elif run_id not in run_ids:
            raise ValueError(f"no run {run_id!r}: the runs are {', '.join(run_ids)}")
        return self.path / run_id


def _checked_overrides(overrides: object) -> Mapping[str, Any]:
    """``overrides`` (``None`` or a mapping of dotted keys to values); :class:`InputError` naming
    the parameter when it is of another type or a key is not a non-empty text."""
    if overrides is None:
        return {}
    if isinstance(overrides, str):
        raise InputError(f"expected a mapping of dotted keys to values such as {OVERRIDES_EXAMPLE}, got the text {overrides!r} "
                         "(key=value texts are the command line's --set)", source=OVERRIDES_SOURCE)
    if not isinstance(overrides, Mapping):
        raise InputError(f"expected a mapping of dotted keys to values such as {OVERRIDES_EXAMPLE}, got a "
                         f"{type(overrides).__name__} ({overrides!r:.80}; dict(...) makes a mapping of (key, value) pairs)",
                         source=OVERRIDES_SOURCE)
    for key in overrides:
        if not isinstance(key, str) or not key.strip():
            raise InputError(f"key {key!r} is not a dotted scenario key: keys are texts such as 'stop.time_s'", source=OVERRIDES_SOURCE)
    return overrides


def _checked_jobs(jobs: object) -> int:
    """``jobs`` as an int; :class:`InputError` naming the parameter unless it is a whole number >= 1."""
    if isinstance(jobs, bool) or not isinstance(jobs, Integral):
        raise InputError(f"expected a whole number of runs at a time (1 or more), got {jobs!r} ({type(jobs).__name__})", source=JOBS_SOURCE)
    if jobs < 1:
        raise InputError(f"must be at least 1, got {jobs}", source=JOBS_SOURCE)
    return int(jobs)


def load_scenario(source: str | Path | Mapping[str, Any], overrides: Mapping[str, Any] | None = None) -> ScenarioFile:
    """Validate a scenario (a YAML file's path, or a mapping with a scenario file's content) with
    ``overrides`` (dotted key -> value, e.g. ``{"stop.time_s": 30, "acc.d_min_m": 25}``) and
    expand its sweep. ``source`` may also name a shipped scenario (``"acc_hwfet"``, see
    ``python -m emato_sumo list``). Relative file paths in a mapping and in ``overrides`` resolve
    against the current folder, those in a file against the file's folder."""
    overrides = _checked_overrides(overrides)
    if isinstance(source, Mapping):
        return scenarios.load_mapping(source, overrides, overrides_source=OVERRIDES_SOURCE)
    return scenarios.load(locate(source), overrides, OVERRIDES_SOURCE)


def run_scenario(source: str | Path | Mapping[str, Any] | ScenarioFile, overrides: Mapping[str, Any] | None = None,
                 out: str | Path | None = None, *, jobs: int = 1, force: bool = False, progress: bool = True,
                 gui: bool = False) -> ScenarioResults:
    """Run a scenario (see :func:`load_scenario`; or an already loaded one) and write its
    results under ``out`` (default: its ``output.dir``, relative to the current folder).

    As on the command line, runs whose folder already holds their results for the same resolved
    scenario are not run again (``force=True`` reruns them); ``jobs`` runs that many runs at a
    time in worker processes (a script that uses it must call ``run_scenario`` under ``if
    __name__ == "__main__":``). ``progress`` shows the sweep's progress on stderr (log lines
    when stderr is not a terminal), and notes on the overrides (a sweep one replaced);
    ``gui`` shows the runs in sumo-gui. A run that fails raises
    :class:`~emato_sumo.study.sweep.SweepFailed` after the others have finished.
    """
    from emato_sumo.study.progress import SweepProgress
    from emato_sumo.study.sweep import run_sweep

    jobs = _checked_jobs(jobs)
    if isinstance(source, ScenarioFile) and overrides:
        raise InputError("a loaded scenario takes no overrides: pass them to load_scenario", source=OVERRIDES_SOURCE)
    loaded = source if isinstance(source, ScenarioFile) else load_scenario(source, overrides)
    if progress:
        for note in loaded.notes:  # e.g. an override that replaced a sweep
            print(f"note: {note}", file=sys.stderr)
    result = run_sweep(loaded, out, jobs=jobs, force=force, gui=gui, listener=SweepProgress() if progress else None)
    return ScenarioResults(result.raise_failures().summary, results_dir(loaded, out))
