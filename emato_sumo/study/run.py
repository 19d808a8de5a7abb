"""Running scenarios: one run = its kind's SUMO co-simulation(s), then the run's folder.

``results/<scenario>/<run_id>/`` receives ``scenario.yaml`` (the fully resolved scenario
plus SUMO version, emission class, network and seed), ``network.net.xml`` (the network the
run used), ``timeseries.csv``, ``summary.csv`` (a mixed platoon's or a highway stream's: one row, the fleet's), its
``fleet.csv`` (:mod:`emato_sumo.metrics.fleet`) and SUMO's own outputs (``output.sumo``);
a sweep (:mod:`emato_sumo.study.sweep`) also writes ``results/<scenario>/summary.csv`` with every run's rows.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd
import yaml

from emato_sumo.core.announcements import announcements
from emato_sumo.core.callbacks import Progress
from emato_sumo.core.io import copy_atomic, write_csv_atomic, write_text_atomic
from emato_sumo.core.phases import lap, timed_run
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.kinds.frenet import stream_section
from emato_sumo.metrics.fleet import FLEET_ID, FLEET_SUMMARY_COLUMNS, fleet_frame, fleet_summary
from emato_sumo.metrics.records import SUMMARY_COLUMNS, ego_summary
from emato_sumo.study import outputs
from emato_sumo.study.outputs import FLEET_FILE, NETWORK_FILE, SCENARIO_FILE, SUMMARY_FILE, TIMESERIES_FILE
from emato_sumo.study.scenario import Run, Scenario, Stop
from emato_sumo.world.geometry import ChordRoad


def expected_steps(run: Run) -> int | None:
    """Steps a run will take (for progress bars), when known in advance (nominal for the highway)."""
    return KINDS[run.scenario.kind].expected_steps(run.scenario)


DISTANCE_TOLERANCE_M = 1e-3  # a run that drove stop.distance_m less this reached it (SUMO's positions are doubles)


def truncated(scenario: Scenario, distance_m: float) -> bool:
    """Whether the run of ``scenario`` in which an ego drove ``distance_m`` [m] ended before its
    own end: short of ``stop.distance_m`` (stopped by ``stop.time_s`` or the kind's step cap),
    or, without a distance, cut by ``stop.time_s`` before the end of its drive cycles' windows
    (car following; the time applies to each cycle)."""
    stop = scenario.stop
    if stop.distance_m is not None:
        return distance_m < stop.distance_m - DISTANCE_TOLERANCE_M
    if stop.time_s is None:
        return False
    steps = KINDS[scenario.kind].expected_steps
    unlimited = steps(scenario.model_copy(update={"stop": Stop()}))
    return unlimited is not None and steps(scenario) < unlimited


def execute(run: Run, scenario_name: str, out_root: Path, gui: bool = False, progress: Progress | None = None) -> pd.DataFrame:
    """Run one scenario run, write its folder and return its summary rows."""
    with timed_run(f"{scenario_name}/{run.run_id}"):
        return _execute(run, scenario_name, out_root, gui, progress)


def _execute(run: Run, scenario_name: str, out_root: Path, gui: bool, progress: Progress | None) -> pd.DataFrame:
    scenario = run.scenario
    started = time.perf_counter()
    kind = KINDS[scenario.kind]
    model = scenario.vehicle_model
    run_dir = outputs.run_dir(out_root, scenario_name, run.run_id)
    setup = RunSetup(scenario, model, road_context(scenario, kind), gui, run_dir)
    lap("build", "road and network")
    with announcements():  # e.g. compiling the NLP: shown without -v
        result = kind.simulate(setup, progress)
    timeseries = result.timeseries.assign(run_id=run.run_id)
    wall = time.perf_counter() - started
    gap_opening = kind.gap_opening_m(scenario) if kind.gap_opening_m is not None else None
    names = {"run_id": run.run_id, "scenario": scenario_name, "kind": scenario.kind, "vehicle": model.name,
             "slope": Path(scenario.slope).stem, "algorithm": scenario.algorithm,
             "cycle": "+".join(Path(c).stem for c in scenario.cycle_names) or "none"}
    fleet = None
    stream = stream_section(scenario)
    if stream is not None or (scenario.acc is not None and scenario.acc.penetration is not None):  # one summary row, the fleet's
        fleet = fleet_frame(timeseries, result.collisions, model, scenario.dt_s, result.sumo_only_collisions, stream)
        metrics = fleet_summary(fleet, timeseries, model, scenario.dt_s, stream)
        summary = pd.DataFrame([{**names, "vehicle_id": FLEET_ID, **metrics, "truncated": truncated(scenario, metrics["distance_m"]),
                                 "wall_s": wall}], columns=[*SUMMARY_COLUMNS, *FLEET_SUMMARY_COLUMNS])
    else:
        rows = []
        chord = ChordRoad.of(setup.road.geometry).coordinate if setup.road.geometry is not None else None  # the highway's mpg_chord
        for vid, ego_rows in timeseries[timeseries["role"] == "ego"].groupby("vehicle_id", sort=False):
            metrics = ego_summary(ego_rows, model, scenario.dt_s, gap_opening, chord)
            rows.append({
                **names, "vehicle_id": vid, **metrics, "truncated": truncated(scenario, metrics["distance_m"]),
                "collisions": result.collisions.get(vid, 0), "sumo_only_collisions": result.sumo_only_collisions.get(vid, 0), "wall_s": wall,
            })
        summary = pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
    for key, value in run.sweep_values.items():
        summary[key] = value if not isinstance(value, (dict, list)) else yaml.safe_dump(value, default_flow_style=True).strip()
    resolved = scenario.resolved() | {"run": {"run_id": run.run_id, "sweep_values": run.sweep_values, "sumo_version": result.sumo_version,
                                              "emission_class": model.sumo.emission_class, "network": str(setup.road.network),
                                              "seed": setup.seed, "scenario_hash": run.scenario_hash}}
    write_text_atomic(yaml.safe_dump(resolved, sort_keys=False), run_dir / SCENARIO_FILE)
    copy_atomic(setup.road.network, run_dir / NETWORK_FILE)
    if scenario.output.timeseries:
        write_csv_atomic(timeseries, run_dir / TIMESERIES_FILE)
    if fleet is not None:
        write_csv_atomic(fleet, run_dir / FLEET_FILE)
    write_csv_atomic(summary, run_dir / SUMMARY_FILE)
    lap("write", f"{len(timeseries)} timeseries rows" if scenario.output.timeseries else "no timeseries")
    return summary
