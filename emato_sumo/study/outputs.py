"""Where a scenario file's results go, what a run folder holds, and whether they can be written.

``<out_root>/<scenario name>/<run id>/``, with ``out_root`` the ``--out`` option (``out=`` in
Python), else the scenario's ``output.dir``; a relative folder is relative to the current
folder, not to the scenario file. A run folder holds :data:`SCENARIO_FILE`,
:data:`NETWORK_FILE`, :data:`TIMESERIES_FILE` (unless ``output.timeseries`` is off),
:data:`FLEET_FILE` (a mixed platoon),
:data:`SUMMARY_FILE` (a folder holding it is complete) or, after a crash, :data:`ERROR_FILE`
(a complete folder whose rerun crashed keeps its results and gains :data:`RERUN_ERROR_FILE`);
a sweep's scenario folder also holds its :data:`SUMMARY_FILE`. Kept free
of the simulation code, so that ``validate`` checks the folders without importing it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from emato_sumo.core.io import cache_dir, require_writable

if TYPE_CHECKING:
    from emato_sumo.study.scenario import ScenarioFile


SCENARIO_FILE = "scenario.yaml"  # the fully resolved scenario and the run's record
NETWORK_FILE = "network.net.xml"  # a copy of the SUMO network the run used
TIMESERIES_FILE = "timeseries.csv"
SUMMARY_FILE = "summary.csv"
FLEET_FILE = "fleet.csv"  # a mixed platoon's vehicles (acc.penetration)
ERROR_FILE = "error.txt"  # the traceback of a run that raised
RERUN_ERROR_FILE = "rerun_error.txt"  # beside complete results that stay: the traceback of a rerun that raised


def scenario_dir(root: str | Path, name: str) -> Path:
    """The folder of scenario ``name``'s runs under ``root``: ``<root>/<name>/``."""
    return Path(root) / name


def run_dir(root: str | Path, name: str, run_id: str) -> Path:
    """The folder of run ``run_id`` of scenario ``name`` under ``root``: ``<root>/<name>/<run id>/``."""
    return scenario_dir(root, name) / run_id


def results_root(loaded: ScenarioFile, out_root: str | Path | None = None) -> Path:
    """The folder the scenario's results folder is in: ``out_root``, else its ``output.dir``."""
    return Path(out_root or loaded.base.output.dir)


def results_dir(loaded: ScenarioFile, out_root: str | Path | None = None) -> Path:
    """The scenario's results folder, ``<results_root>/<name>/``: one folder per run in it."""
    return scenario_dir(results_root(loaded, out_root), loaded.base.name)


def check_output_folders(loaded: ScenarioFile, out_root: str | Path | None = None) -> None:
    """Raise :class:`~emato_sumo.errors.InputError` unless the results folder (``out_root`` or the scenario's
    ``output.dir``) and the cache folder can be written; nothing is created."""
    if out_root:
        require_writable(results_dir(loaded, out_root), source=f"--out {out_root}")
    else:
        require_writable(results_dir(loaded), source=loaded.path, key="output.dir")
    cache_dir("")  # raises when the cache folder cannot be written
