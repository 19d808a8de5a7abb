"""The highway stream (traffic.inflow, frenet.penetration): short real SUMO runs on three_lane_long."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.kinds.penetration import automated_positions
from emato_sumo.metrics.fleet import FLEET_CSV_COLUMNS, FLEET_SUMMARY_COLUMNS, crossings
from emato_sumo.metrics.records import SUMMARY_COLUMNS
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep

pytestmark = pytest.mark.sumo

DT = 0.1
UPSTREAM, DOWNSTREAM, LEAVE = 100.0, 350.0, 400.0


def text(algorithm: str = "EMATO-FM", penetration: str | None = "{share: 0.5}", inflow_s: float = 12, time_s: float = 32,
         extra: str = "") -> str:
    block = f"frenet: {{penetration: {penetration}}}\n" if penetration is not None else ""
    return (f"kind: frenet\nvehicle: truck\nslope: rolling\nalgorithm: {algorithm}\nstop: {{time_s: {time_s}}}\n{block}"
            f"traffic: {{inflow: {{vehicles_per_hour_per_lane: 1200, duration_s: {inflow_s}, headways: random, leave_at_m: {LEAVE}, "
            f"upstream_m: {UPSTREAM}, downstream_m: {DOWNSTREAM}}}{extra}}}\n")


def run(folder: Path, scenario_text: str) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The timeseries, summary and fleet.csv of the scenario's one run."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "stream.yaml"
    path.write_text(scenario_text)
    run_sweep(scenario.load(path), folder / "results", jobs=1).raise_failures()
    run_dir = folder / "results" / "stream" / "single"
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv"), pd.read_csv(run_dir / "fleet.csv")


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    return run(tmp_path_factory.mktemp("stream"), text())


def test_the_stream_enters_in_order_and_half_of_it_is_automated(mixed) -> None:
    timeseries, summary, fleet = mixed
    assert list(fleet.columns) == list(FLEET_CSV_COLUMNS)
    n = len(fleet)
    assert 6 <= n <= 18  # 12 s of Poisson arrivals at 3 x 1 200 veh/h
    assert list(fleet["vehicle_id"]) == [f"veh{i}" for i in range(n)] and list(fleet["position"]) == list(range(n))
    first = timeseries.groupby("vehicle_id", sort=False)["time_s"].min()
    assert list(first.index) == list(fleet["vehicle_id"]) and first.is_monotonic_increasing  # order of entry
    assert tuple(fleet["automated"]) == automated_positions(0.5, n)  # the placement rule over the order of entry
    assert set(fleet.loc[fleet["automated"], "role"]) == {"ego"} and set(fleet.loc[~fleet["automated"], "algorithm"]) == {"SUMO"}
    assert set(fleet.loc[fleet["automated"], "algorithm"]) == {"EMATO-FM"}
    assert set(SUMMARY_COLUMNS) | set(FLEET_SUMMARY_COLUMNS) <= set(summary.columns) and len(summary) == 1
    row = summary.iloc[0]
    assert (row["fleet_vehicles"], row["fleet_automated"]) == (n, fleet["automated"].sum())
    assert np.isnan(row["speed_std_ratio"]) and np.isnan(row["peak_decel_ratio"])  # a platoon's figures


def test_every_vehicles_distance_time_and_fuel_add_up(mixed, truck, assert_fleet_is_its_vehicles) -> None:
    timeseries, summary, fleet = mixed
    row = summary.iloc[0]
    for _, vehicle in fleet.iterrows():
        own = timeseries[timeseries["vehicle_id"] == vehicle["vehicle_id"]]
        assert vehicle["distance_m"] == pytest.approx(own["s_m"].iloc[-1] - own["s_m"].iloc[0], rel=1e-12)
        assert vehicle["duration_s"] == pytest.approx(own["time_s"].iloc[-1] - own["time_s"].iloc[0])
        assert vehicle["duration_s"] == pytest.approx(DT * (len(own) - 1))
        assert vehicle["fuel_ml"] == pytest.approx(own["fuel_rate_mlps"].iloc[:-1].sum() * DT, rel=1e-9)
        assert vehicle["sumo_fuel_ml"] == pytest.approx(own["sumo_fuel_mgps"].sum() * DT / 1000 / truck.sumo.fuel_density_gpl * 1000, rel=1e-12)
        assert vehicle["lane_changes"] == (own["lane_index"].diff().fillna(0) != 0).sum()
        left = own["s_m"].iloc[-1] >= LEAVE
        assert left or own["time_s"].iloc[-1] == pytest.approx(32.0)  # it left at the leave point, or the run ended
    assert (fleet["distance_m"] > 0).all()
    assert_fleet_is_its_vehicles(row, fleet)  # fuel under both models and distance summed, fuel per distance by group
    assert row["avg_speed_mps"] == pytest.approx(fleet["distance_m"].sum() / fleet["duration_s"].sum())
    assert row["lane_changes"] == fleet["lane_changes"].sum()


def test_throughput_travel_time_and_speed_spread_from_the_crossings(mixed, truck) -> None:
    timeseries, summary, fleet = mixed
    row = summary.iloc[0]
    passed = crossings(timeseries, DOWNSTREAM)
    assert len(passed) == fleet["travel_time_s"].notna().sum() > 3
    start, end = passed["time_s"].min(), min(passed["time_s"].min() + 12.0, timeseries["time_s"].max())
    assert row["throughput_vph"] == pytest.approx(((passed["time_s"] >= start) & (passed["time_s"] < end)).sum() / (end - start) * 3600)
    for _, vehicle in fleet[fleet["travel_time_s"].notna()].iterrows():
        own = timeseries[timeseries["vehicle_id"] == vehicle["vehicle_id"]]
        crossing = passed.set_index("vehicle_id").loc[vehicle["vehicle_id"], "time_s"]
        assert own["time_s"].iloc[0] + vehicle["travel_time_s"] == pytest.approx(crossing)
        assert own[own["s_m"] < DOWNSTREAM]["time_s"].max() < crossing <= own[own["s_m"] >= DOWNSTREAM]["time_s"].min()
        free = (DOWNSTREAM - own["s_m"].iloc[0]) / (70 / 3.6)
        assert vehicle["delay_s"] == pytest.approx(vehicle["travel_time_s"] - free)
    assert row["travel_time_s"] == pytest.approx(fleet["travel_time_s"].mean()) and row["delay_s"] == pytest.approx(fleet["delay_s"].mean())
    assert row["speed_spread_downstream_mps"] == pytest.approx(passed["v_mps"].std(ddof=0))
    assert row["speed_spread_upstream_mps"] == pytest.approx(crossings(timeseries, UPSTREAM)["v_mps"].std(ddof=0))


def test_the_automated_vehicles_do_not_collide(mixed) -> None:
    timeseries, summary, fleet = mixed
    row = summary.iloc[0]
    # SUMO's reports whose bodies overlap and the true-geometry overlap of each step: none (SUMO's
    # other reports, on the bends' misaligned lanes, are counted apart, automated_sumo_only_collisions)
    assert row["automated_collisions"] == 0 and row["automated_overlap_steps"] == 0 and (fleet.loc[fleet["automated"], "collisions"] == 0).all()
    egos = timeseries[timeseries["role"] == "ego"]
    assert not egos["overlap"].any() and egos["closest_m"].min() > 3.0
    assert fleet.loc[fleet["automated"], "min_gap_m"].min() > 0.0  # the bumper gap to the vehicle ahead stays open


def test_share_zero_is_the_stream_of_sumo_drivers_alone_and_deterministic(tmp_path: Path) -> None:
    """p = 0 (EMATO-FM named, no vehicle automated) and the stream of algorithm SUMO: the same
    motion, bit for bit, with Krauss's imperfection and random headways (seed 42); the same again
    for the same seed, another for another seed."""
    zero, summary, fleet = run(tmp_path / "zero", text(penetration="{share: 0}"))
    alone, _, alone_fleet = run(tmp_path / "alone", text("SUMO", penetration=None))
    again, _, _ = run(tmp_path / "again", text(penetration="{share: 0}"))
    other, _, _ = run(tmp_path / "other", text(penetration="{share: 0}", extra=", seed: 7"))
    assert (fleet["role"] == "human").all() and summary["fleet_automated"].iloc[0] == 0 and (alone_fleet["role"] == "ego").all()
    assert list(fleet["vehicle_id"]) == list(alone_fleet["vehicle_id"])
    for column in ("time_s", "s_m", "d_m", "v_mps", "lane_index"):
        np.testing.assert_array_equal(zero[column].to_numpy(), alone[column].to_numpy())
        np.testing.assert_array_equal(zero[column].to_numpy(), again[column].to_numpy())
    assert len(other) != len(zero) or not np.array_equal(other["s_m"].to_numpy(), zero["s_m"].to_numpy())


def test_share_one_leaves_no_sumo_driver(tmp_path: Path) -> None:
    _, summary, fleet = run(tmp_path / "one", text("QF-M", penetration="{share: 1}", inflow_s=6, time_s=15))
    assert len(fleet) >= 3 and fleet["automated"].all() and (fleet["role"] == "ego").all() and (fleet["algorithm"] == "QF-M").all()
    assert summary["fleet_share"].iloc[0] == 1.0 and np.isnan(summary["human_l_per_100km"].iloc[0])
