"""Mixed platoons (acc.penetration): short real SUMO runs on the synthetic wave cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.metrics.fleet import FLEET_CSV_COLUMNS, FLEET_SUMMARY_COLUMNS, HARD_BRAKE_MPS2
from emato_sumo.metrics.records import SUMMARY_COLUMNS
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep

pytestmark = pytest.mark.sumo

DT = 0.1
N = 4


def text(wave_cycle: Path, algorithm: str = "EMATO-R", penetration: str | None = "{share: 0.5}", extra: str = "",
         time_s: float = 30) -> str:
    block = f", penetration: {penetration}" if penetration is not None else ""
    return (f"kind: acc\nvehicle: truck\nslope: rolling\ncycle: {wave_cycle}\nwindow: full\nalgorithm: {algorithm}\n"
            f"acc: {{initial_gap_m: target, platoon_size: {N}{block}}}\nstop: {{time_s: {time_s}}}\n{extra}")


def run(folder: Path, scenario_text: str) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame | None]:
    """The timeseries, summary and fleet.csv (None when absent) of the scenario's one run."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "mixed.yaml"
    path.write_text(scenario_text)
    run_sweep(scenario.load(path), folder / "results", jobs=1).raise_failures()
    run_dir = folder / "results" / "mixed" / "single"
    fleet = pd.read_csv(run_dir / "fleet.csv") if (run_dir / "fleet.csv").is_file() else None
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv"), fleet


@pytest.fixture(scope="module")
def mixed(tmp_path_factory, wave_cycle):
    return run(tmp_path_factory.mktemp("mixed"), text(wave_cycle, time_s=60))  # the leader brakes from 40 s on


def test_half_the_platoon_is_automated_in_the_placement_rules_order(mixed) -> None:
    timeseries, summary, fleet = mixed
    assert list(fleet.columns) == list(FLEET_CSV_COLUMNS) and len(fleet) == N
    assert list(fleet["vehicle_id"]) == [f"veh{i}" for i in range(N)] and list(fleet["position"]) == list(range(N))
    assert list(fleet["automated"]) == [True, False, True, False]  # p = 0.5: vehicles 0 and 2
    assert list(fleet["behind_automated"]) == [0, 1, 0, 1]
    assert list(fleet["role"]) == ["ego", "human", "ego", "human"] and list(fleet["algorithm"]) == ["EMATO-R", "SUMO", "EMATO-R", "SUMO"]
    ahead = timeseries.groupby("vehicle_id")["leader_id"].first()
    assert [ahead[f"veh{i}"] for i in range(N)] == ["leader", "veh0", "veh1", "veh2"]  # each follows the one in front of it
    assert len(summary) == 1 and summary["vehicle_id"].iloc[0] == "fleet"
    assert set(SUMMARY_COLUMNS) | set(FLEET_SUMMARY_COLUMNS) <= set(summary.columns)
    row = summary.iloc[0]
    assert (row["fleet_vehicles"], row["fleet_automated"], row["fleet_share"]) == (N, 2, 0.5)


def test_every_vehicles_distance_time_and_fuel_add_up(mixed, truck, assert_fleet_is_its_vehicles) -> None:
    timeseries, summary, fleet = mixed
    row = summary.iloc[0]
    for _, vehicle in fleet.iterrows():
        own = timeseries[timeseries["vehicle_id"] == vehicle["vehicle_id"]]
        assert len(own) == 601
        assert vehicle["distance_m"] == pytest.approx(own["s_m"].iloc[-1] - own["s_m"].iloc[0], rel=1e-12)
        assert vehicle["duration_s"] == pytest.approx(60.0) and row["duration_s"] == pytest.approx(60.0)
        assert vehicle["fuel_ml"] == pytest.approx(own["fuel_ml"].iloc[-1], rel=1e-12)
        assert vehicle["fuel_ml"] == pytest.approx(own["fuel_rate_mlps"].iloc[:-1].sum() * DT, rel=1e-9)
        sumo_g = own["sumo_fuel_mgps"].sum() * DT / 1000
        assert vehicle["sumo_fuel_ml"] == pytest.approx(sumo_g / truck.sumo.fuel_density_gpl * 1000, rel=1e-12)
        assert vehicle["l_per_100km"] == pytest.approx(100 * vehicle["fuel_ml"] / vehicle["distance_m"])
        a = own["a_mps2"].to_numpy()[:-1]
        assert vehicle["hard_brakes"] == np.count_nonzero((a < HARD_BRAKE_MPS2) & ~np.r_[False, a[:-1] < HARD_BRAKE_MPS2])
        assert vehicle["rms_jerk"] == pytest.approx(np.sqrt(np.mean(own["jerk_mps3"].iloc[:-1] ** 2)))
    assert_fleet_is_its_vehicles(row, fleet)  # fuel under both models and distance summed, fuel per distance by group
    assert row["mpg"] == pytest.approx(row["distance_m"] / row["fuel_ml"] * 3785.41178 / 1609.344)
    assert row["avg_speed_mps"] == pytest.approx(fleet["distance_m"].mean() / 60.0)


def test_safety_and_string_stability_from_the_records(mixed, truck) -> None:
    timeseries, summary, fleet = mixed
    row = summary.iloc[0]
    assert row["automated_collisions"] == 0 and row["collisions"] == 0 and (fleet["collisions"] == 0).all()
    for _, vehicle in fleet.iterrows():
        own = timeseries[timeseries["vehicle_id"] == vehicle["vehicle_id"]].set_index("time_s")
        ahead = timeseries[timeseries["vehicle_id"] == own["leader_id"].iloc[0]].set_index("time_s")
        bumper = own["gap_m"] - truck.sumo.length_m
        moving = own["v_mps"] >= 1.0
        assert vehicle["min_time_gap_s"] == pytest.approx((bumper[moving] / own["v_mps"][moving]).min())
        closing = own["v_mps"] - ahead["v_mps"]
        ttc = (bumper[closing > 0] / closing[closing > 0]).min() if (closing > 0).any() else np.inf
        assert vehicle["min_ttc_s"] == pytest.approx(ttc)
        assert vehicle["min_gap_m"] > truck.sumo.length_m + 2.0
    assert row["min_time_gap_s"] == pytest.approx(fleet["min_time_gap_s"].min()) and row["min_time_gap_s"] > 0.5
    leader, last = timeseries[timeseries["role"] == "leader"], timeseries[timeseries["vehicle_id"] == f"veh{N - 1}"]
    assert row["speed_std_ratio"] == pytest.approx(last["v_mps"].std(ddof=0) / leader["v_mps"].std(ddof=0))
    assert row["peak_decel_ratio"] == pytest.approx(last["a_mps2"].min() / leader["a_mps2"].min())
    assert leader["a_mps2"].min() < -0.5 and 0.5 < row["speed_std_ratio"] < 2.0


def test_share_zero_is_the_platoon_of_sumo_drivers_alone(tmp_path: Path, wave_cycle: Path) -> None:
    """p = 0 (EMATO-R named, no vehicle automated) and a platoon of algorithm SUMO: the same
    motion, bit for bit, with Krauss's random imperfection (seed 42)."""
    timeseries, summary, fleet = run(tmp_path / "zero", text(wave_cycle, penetration="{share: 0}"))
    alone, _, no_fleet = run(tmp_path / "alone", text(wave_cycle, "SUMO", penetration=None))
    assert no_fleet is None and (fleet["role"] == "human").all() and summary["fleet_automated"].iloc[0] == 0
    assert fleet["behind_automated"].isna().all()
    assert np.isnan(summary["automated_l_per_100km"].iloc[0])
    for i in range(N):
        mixed_s = timeseries.loc[timeseries["vehicle_id"] == f"veh{i}", "s_m"].to_numpy()
        alone_s = alone.loc[alone["vehicle_id"] == f"ego{i}", "s_m"].to_numpy()
        np.testing.assert_array_equal(mixed_s, alone_s)
        assert np.ptp(np.diff(alone_s)) > 0.1  # the platoon moves (and Krauss's draws make it uneven)


def test_share_one_leaves_no_sumo_driver(tmp_path: Path, wave_cycle: Path) -> None:
    timeseries, summary, fleet = run(tmp_path, text(wave_cycle, "SUMO-ACC", penetration="{share: 1}"))
    assert (fleet["behind_automated"] == 0).all()
    assert fleet["automated"].all() and set(timeseries["role"]) == {"leader", "ego"} and (timeseries["algorithm"] != "SUMO").all()
    row = summary.iloc[0]
    assert row["fleet_automated"] == N and np.isnan(row["human_l_per_100km"]) and np.isnan(row["human_sumo_l_per_100km"])
    assert row["automated_l_per_100km"] == pytest.approx(row["fleet_l_per_100km"]) and row["automated_collisions"] == 0


def test_a_mixed_run_repeats_for_its_seed_and_another_seed_differs(tmp_path: Path, wave_cycle: Path) -> None:
    first = run(tmp_path / "a", text(wave_cycle, "Quintic", extra="seed: 5\n"))
    again = run(tmp_path / "b", text(wave_cycle, "Quintic", extra="seed: 5\n"))
    other = run(tmp_path / "c", text(wave_cycle, "Quintic", extra="seed: 6\n"))
    pd.testing.assert_frame_equal(first[2], again[2])
    np.testing.assert_array_equal(first[0]["s_m"], again[0]["s_m"])
    human = first[2].loc[~first[2]["automated"], "vehicle_id"].iloc[-1]
    s = [frame[0].loc[frame[0]["vehicle_id"] == human, "s_m"].to_numpy() for frame in (first, other)]
    assert np.abs(s[0] - s[1]).max() > 0.1
