"""SUMO's own output files (``output.sumo``) and the network copy in the run folder, read back with sumolib."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import sumolib
import yaml

from emato_sumo.core.io import cache_dir
from emato_sumo.study import scenario
from emato_sumo.study.outputs import NETWORK_FILE
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import network

pytestmark = pytest.mark.sumo


def run(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(text)
    run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures()
    return tmp_path / "results" / "short" / "single"


def by_time(path: Path, vehicle_id: str, attribute: str, kind: type = float) -> dict[float, Any]:
    """``attribute`` of ``vehicle_id`` per time step of a SUMO output file (fcd or emission), as ``kind``."""
    values = {}
    for step in sumolib.output.parse(str(path), "timestep"):
        for vehicle in step.vehicle or ():
            if vehicle.id == vehicle_id:
                values[round(float(step.time), 6)] = kind(getattr(vehicle, attribute))
    return values


def test_car_following_writes_fcd_emission_and_collision_files_per_cycle(tmp_path: Path) -> None:
    t = np.arange(0, 21)
    cycle = tmp_path / "wave.csv"
    pd.DataFrame({"time_s": t, "speed_mps": 12 + 2 * np.sin(t / 4)}).to_csv(cycle, index=False)
    run_dir = run(tmp_path, f"kind: acc\ncycle: {cycle}\nwindow: full\nalgorithm: Quintic\nacc: {{initial_gap_m: 40}}\n"
                            "output: {sumo: [fcd, emission, collision]}\n")
    assert sorted(p.name for p in run_dir.iterdir()) == ["collision_wave.xml", "emission_wave.xml", "fcd_wave.xml", NETWORK_FILE,
                                                         "scenario.yaml", "summary.csv", "timeseries.csv"]
    ego = pd.read_csv(run_dir / "timeseries.csv").query("vehicle_id == 'ego'").set_index("time_s")
    speed = by_time(run_dir / "fcd_wave.xml", "ego", "speed")  # the state at each time: the timeseries row of that time
    position = by_time(run_dir / "fcd_wave.xml", "ego", "pos")  # along its lane: s_m is that plus its edge's start
    chain = network.road_edges(run_dir / NETWORK_FILE, "road_0")
    edge = {time_s: lane.rsplit("_", 1)[0] for time_s, lane in by_time(run_dir / "fcd_wave.xml", "ego", "lane", str).items()}
    assert len(speed) == len(ego)  # the start, every step and the final state (the timeseries' last row)
    for time_s, row in ego.iterrows():
        assert speed[round(time_s, 6)] == pytest.approx(row["v_mps"], abs=0.006)  # fcd: 2 decimals
        assert chain.start_m(edge[round(time_s, 6)]) + position[round(time_s, 6)] == pytest.approx(row["s_m"], abs=0.006)
    fuel = by_time(run_dir / "emission_wave.xml", "ego", "fuel")  # written after each step: the step's consumption
    for time_s, row in ego.iloc[:-1].iterrows():  # the final state starts no step
        assert fuel[round(time_s + 0.1, 6)] == pytest.approx(row["sumo_fuel_mgps"], abs=0.006)
    assert list(sumolib.output.parse(str(run_dir / "collision_wave.xml"), "collision")) == []
    resolved = yaml.safe_load((run_dir / "scenario.yaml").read_text())
    assert (run_dir / NETWORK_FILE).read_bytes() == Path(resolved["run"]["network"]).read_bytes()
    assert chain.length_m == pytest.approx(25_000.0, abs=0.01)


def test_the_highway_writes_one_fcd_file_with_every_vehicle(tmp_path: Path) -> None:
    run_dir = run(tmp_path, "kind: frenet\nalgorithm: QF-V\nstop: {distance_m: 2200, time_s: 0.3}\noutput: {sumo: [fcd]}\n")
    steps = list(sumolib.output.parse(str(run_dir / "fcd.xml"), "timestep"))
    assert [float(s.time) for s in steps] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert len(steps[0].vehicle) == 73  # the paper's 72 traffic vehicles and the ego
    assert not list(run_dir.glob(".*partial"))


def test_a_custom_profile_s_network_is_copied_into_the_run_folder(tmp_path: Path) -> None:
    profile = tmp_path / "hill.csv"
    profile.write_text("distance_m,elevation_m\n0,100\n1000,110\n2000,100\n")
    run_dir = run(tmp_path, f"kind: png\nalgorithm: CC\nslope: {profile}\nstop: {{distance_m: 150}}\n")
    resolved = yaml.safe_load((run_dir / "scenario.yaml").read_text())
    source = Path(resolved["run"]["network"])
    assert source.parent == cache_dir("networks")  # built into the cache folder, not the project's networks/
    assert (run_dir / NETWORK_FILE).read_bytes() == source.read_bytes()
    chain = network.road_edges(run_dir / NETWORK_FILE, "road_0")
    assert chain.edge_ids == ("road", "road.1000") and chain.length_m == pytest.approx(2000.0, abs=0.01)  # two edges of 1 km
    net = sumolib.net.readNet(str(run_dir / NETWORK_FILE))
    top = max(np.asarray(net.getLane(f"{edge}_0").getShape3D())[:, 2].max() for edge in chain.edge_ids)
    assert 105.0 < top <= 110.0  # the hill (slopes interpolated between segment midpoints)
