"""The Python API: run a scenario, from a file or a mapping, and get its results.

    >>> import emato_sumo
    >>> results = emato_sumo.run_scenario("scenarios/acc_hwfet.yaml", overrides={"stop.time_s": 30})
    >>> results.summary[["algorithm", "fuel_ml", "sumo_fuel_ml", "mpg"]]      # one row per ego
    >>> timeseries = pd.read_csv(results.run_dir() / "timeseries.csv")

It runs exactly what ``python -m emato_sumo SCENARIO.yaml`` runs and writes the same folder
(``<output.dir>/<name>/<run id>/``, see docs/usage.md, "Results"); the summary is returned as
a pandas DataFrame. Invalid input raises :class:`~emato_sumo.errors.InputError` (a
``ValueError``) naming the source, the key and what is allowed, before anything runs.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from emato_sumo.study import scenario as scenarios
from emato_sumo.study.outputs import results_dir
from emato_sumo.study.scenario import ScenarioFile

OVERRIDES_SOURCE = "overrides"  # how errors name a bad entry of ``overrides``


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


def load_scenario(source: str | Path | Mapping[str, Any], overrides: Mapping[str, Any] | None = None) -> ScenarioFile:
    """Validate a scenario (a YAML file's path, or a mapping with a scenario file's content) with
    ``overrides`` (dotted key -> value, e.g. ``{"stop.time_s": 30, "acc.d_min_m": 25}``) and
    expand its sweep. In a mapping, relative file paths resolve against the current folder."""
    if isinstance(source, Mapping):
        return scenarios.load_mapping(source, overrides or {}, overrides_source=OVERRIDES_SOURCE)
    return scenarios.load(source, overrides or {}, OVERRIDES_SOURCE)


def run_scenario(source: str | Path | Mapping[str, Any] | ScenarioFile, overrides: Mapping[str, Any] | None = None,
                 out: str | Path | None = None, *, jobs: int = 1, force: bool = False, progress: bool = True,
                 gui: bool = False) -> ScenarioResults:
    """Run a scenario (see :func:`load_scenario`; or an already loaded one) and write its
    results under ``out`` (default: its ``output.dir``, relative to the current folder).

    As on the command line, runs whose folder already holds their results for the same resolved
    scenario are not run again (``force=True`` reruns them); ``jobs`` runs that many runs at a
    time in worker processes (a script that uses it must call ``run_scenario`` under ``if
    __name__ == "__main__":``). ``progress`` shows the sweep's progress on stderr (log lines
    when stderr is not a terminal); ``gui`` shows the runs in sumo-gui. A run that fails raises
    :class:`~emato_sumo.study.sweep.SweepFailed` after the others have finished.
    """
    from emato_sumo.study.progress import SweepProgress
    from emato_sumo.study.sweep import run_sweep

    loaded = source if isinstance(source, ScenarioFile) else load_scenario(source, overrides)
    result = run_sweep(loaded, out, jobs=jobs, force=force, gui=gui, listener=SweepProgress() if progress else None)
    return ScenarioResults(result.raise_failures().summary, results_dir(loaded, out))
