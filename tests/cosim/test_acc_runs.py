"""Short real SUMO co-simulations on a synthetic drive cycle the test builds (no cycle files)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.cli.main import main
from emato_sumo.metrics.records import SUMMARY_COLUMNS, TIMESERIES_COLUMNS
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import cycles, network, road, vehicles

pytestmark = pytest.mark.sumo

DT = 0.1


def run_acc(tmp_path: Path, wave_cycle: Path, algorithm: str, **extra: str) -> tuple[pd.DataFrame, pd.DataFrame, Path]:
    keys = {"acc": "{initial_gap_m: 40}", **extra}  # extra keys replace the defaults (a key given twice is an error)
    text = (
        f"kind: acc\nvehicle: truck\nslope: rolling\ncycle: {wave_cycle}\nwindow: full\nalgorithm: {algorithm}\n"
        + "".join(f"{k}: {v}\n" for k, v in keys.items())
    )
    path = tmp_path / "short.yaml"
    path.write_text(text)
    out = tmp_path / "results"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    run_dir = out / "short" / "single"
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv"), run_dir


@pytest.fixture(scope="module")
def emato_r_run(tmp_path_factory, wave_cycle):
    return run_acc(tmp_path_factory.mktemp("emato_r"), wave_cycle, "EMATO-R")


def test_output_contract_columns_and_files(emato_r_run) -> None:
    timeseries, summary, run_dir = emato_r_run
    assert set(TIMESERIES_COLUMNS) <= set(timeseries.columns)
    assert set(SUMMARY_COLUMNS) <= set(summary.columns)
    assert (run_dir / "scenario.yaml").is_file()
    assert not list(run_dir.glob("*.partial")) and not list(run_dir.glob(".*partial"))
    assert len(summary) == 1 and summary["vehicle_id"].iloc[0] == "ego"
    steps = 799  # 80 s cycle: samples 0 .. 79.9 s (the last second is dropped), 799 steps
    assert (timeseries["vehicle_id"] == "leader").sum() == steps + 1  # and the state after the last
    assert summary["duration_s"].iloc[0] == pytest.approx(steps * DT)


def test_the_leader_follows_the_cycle_exactly(emato_r_run, wave_cycle) -> None:
    timeseries, _, _ = emato_r_run
    leader = timeseries[timeseries["vehicle_id"] == "leader"]
    profile = cycles.load(wave_cycle).resample(DT)
    np.testing.assert_allclose(leader["v_mps"].to_numpy(), profile.v_mps[: len(leader)], atol=1e-9)


def test_sumo_puts_the_ego_where_the_plan_said(emato_r_run) -> None:
    timeseries, summary, _ = emato_r_run
    ego = timeseries[timeseries["vehicle_id"] == "ego"]
    assert np.nanmax(np.abs(ego["plan_error_m"])) < 1e-6
    # The recorded motion is the docs/method.md section 2.6 transition of the recorded accelerations.
    s, v, a = ego["s_m"].to_numpy(), ego["v_mps"].to_numpy(), ego["a_mps2"].to_numpy()
    np.testing.assert_allclose(s[1:], s[:-1] + v[:-1] * DT + 0.5 * a[:-1] * DT**2, atol=1e-6)


def test_bounds_fuel_bookkeeping_and_gap(emato_r_run) -> None:
    timeseries, summary, _ = emato_r_run
    truck = vehicles.load("truck")
    ego = timeseries[timeseries["vehicle_id"] == "ego"]
    assert ego["a_mps2"].dropna().between(-3 - 1e-9, 2 + 1e-9).all()
    assert ego["jerk_mps3"].abs().max() <= truck.limits.jerk_max_mps3 + 1e-6
    assert ego["v_mps"].between(0, 27 + 1e-9).all()
    fuel = ego["fuel_ml"].to_numpy()
    np.testing.assert_allclose(np.diff(fuel), ego["fuel_rate_mlps"].to_numpy()[:-1] * DT, rtol=1e-12)
    rate = truck.fuel_rate_clamped(ego["v_mps"], np.maximum(0, ego["a_mps2"] + truck.resistance(ego["v_mps"], ego["slope_rad"])))
    np.testing.assert_allclose(ego["fuel_rate_mlps"], rate, rtol=1e-12)
    gap = ego["gap_m"].to_numpy()
    opened = np.argmax(gap >= 30.0)
    assert gap[opened:].min() >= 30.0 - 0.5
    row = summary.iloc[0]
    assert row["collisions"] == 0 and row["n_solves"] == len(ego) - 1
    assert row["distance_m"] == pytest.approx(ego["s_m"].iloc[-1] - ego["s_m"].iloc[0])
    assert row["fuel_ml"] == pytest.approx(fuel[-1])
    assert row["mpg"] == pytest.approx(row["distance_m"] / row["fuel_ml"] * 3785.41178 / 1609.344)
    assert row["rms_jerk"] == pytest.approx(np.sqrt(np.nanmean(ego["jerk_mps3"] ** 2)))
    assert ego["a_mps2"].iloc[-1] != ego["a_mps2"].iloc[-1]  # the final state: no step starts there
    assert ego["sumo_fuel_mgps"].gt(0).any() and row["sumo_fuel_g"] > 0


@pytest.mark.parametrize("algorithm", ["Quintic", "SUMO-IDM"])
def test_baselines_run_and_are_scored_the_same_way(tmp_path, wave_cycle, algorithm: str) -> None:
    timeseries, summary, _ = run_acc(tmp_path, wave_cycle, algorithm, **{"stop": "{time_s: 30}"})
    ego = timeseries[timeseries["vehicle_id"] == "ego"]
    assert len(ego) == 301 and summary["collisions"].iloc[0] == 0
    assert summary["fuel_ml"].iloc[0] > 0 and summary["distance_m"].iloc[0] > 300
    if algorithm == "SUMO-IDM":
        assert summary["n_solves"].iloc[0] == 0 and ego["plan_error_m"].isna().all()


def test_a_start_below_the_minimum_gap_opens_it_within_the_jerk_bound(tmp_path, wave_cycle) -> None:
    """The HWFET start (14.25 m behind the leader): the gap opens to d_min = 30 m by a
    comfortable deceleration, not an emergency stop; the summary reports the jerk over the
    whole run and after the opening."""
    timeseries, summary, _ = run_acc(tmp_path, wave_cycle, "EMATO-R", **{"stop": "{time_s: 20}", "acc": "{initial_gap_m: 14.25}"})
    ego = timeseries[timeseries["vehicle_id"] == "ego"]
    truck = vehicles.load("truck")
    row = summary.iloc[0]
    assert row["n_fallbacks"] == 0 and row["collisions"] == 0
    assert ego["jerk_mps3"].abs().max() <= truck.limits.jerk_max_mps3 + 1e-6
    assert ego["a_mps2"].min() > -1.0 and ego["v_mps"].min() > 6.0  # 12 m/s at the start (before: -3 m/s^2 to 2.3 m/s)
    gap = ego["gap_m"].to_numpy()
    opened = int(np.argmax(gap >= 30.0))
    assert row["gap_open_s"] == pytest.approx(opened * DT) and 3.0 < opened * DT < 12.0
    assert gap[opened:].min() >= 30.0 - 0.5
    jerk = ego["jerk_mps3"].to_numpy()[:-1]
    assert row["mean_sq_jerk"] == pytest.approx(np.mean(jerk**2))
    assert row["mean_sq_jerk_opened"] == pytest.approx(np.mean(jerk[opened:] ** 2))
    assert np.mean(jerk[:50] ** 2) < 1.0  # before: 5.8 m^2/s^6 (the emergency stop)


def test_a_platoon_has_one_summary_row_per_ego(tmp_path, wave_cycle) -> None:
    timeseries, summary, _ = run_acc(tmp_path, wave_cycle, "EMATO-R", **{"stop": "{time_s: 20}", "acc": "{initial_gap_m: 40, platoon_size: 2}"})
    assert list(summary["vehicle_id"]) == ["ego0", "ego1"]
    second = timeseries[timeseries["vehicle_id"] == "ego1"]
    assert (second["leader_id"] == "ego0").all() and summary["collisions"].sum() == 0


def test_cruise_control_run(tmp_path) -> None:
    path = tmp_path / "cc.yaml"
    path.write_text("kind: png\nvehicle: truck\nslope: flat\nalgorithm: CC\nstop: {distance_m: 900}\n")
    summary = run_sweep(scenario.load(path), tmp_path / "out", jobs=1).raise_failures().summary
    row = summary.iloc[0]
    truck = vehicles.load("truck")
    # The final state is recorded: 900 m in 45.0 s, not 898 m in 44.9 s.
    assert row["distance_m"] == pytest.approx(900.0, abs=1e-6) and row["duration_s"] == pytest.approx(45.0)
    assert row["avg_speed_mps"] == pytest.approx(20.0)
    assert row["fuel_ml"] == pytest.approx(truck.fuel_rate_clamped(20.0, truck.resistance(20.0, 0.0)) * row["duration_s"])


def test_a_malformed_scenario_exits_2_and_writes_nothing(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: acc\nalgorithm: EMATO-R\nacc: {d_min_m: 30, headway: 2}\noutput: {dir: " + str(tmp_path / "res") + "}\n")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert "acc.headway" in err and "unknown key" in err
    assert not (tmp_path / "res").exists()


def test_regression_figures_of_the_short_run(emato_r_run) -> None:
    """Pinned figures of the EMATO-R run above (truck, rolling, synthetic 80 s cycle)."""
    _, summary, _ = emato_r_run
    row = summary.iloc[0]
    assert row["distance_m"] == pytest.approx(REGRESSION["distance_m"], rel=1e-4)
    assert row["fuel_ml"] == pytest.approx(REGRESSION["fuel_ml"], rel=1e-3)
    assert row["rms_jerk"] == pytest.approx(REGRESSION["rms_jerk"], rel=1e-2)
    assert row["n_fallbacks"] == 0


# Measured 2026-12-12, SUMO 1.28, CasADi 3.8; distance and fuel include the last step since the
# final state is recorded (1085.937 m and 223.01 mL to the start of the last step).
REGRESSION = {"distance_m": 1087.331, "fuel_ml": 223.06, "rms_jerk": 0.2701}


def test_a_sweep_writes_every_run_and_the_combined_summary(tmp_path) -> None:
    path = tmp_path / "cruise.yaml"
    path.write_text("kind: png\nvehicle: truck\nslope: flat\nstop: {distance_m: 300}\nsweep: {algorithm: [CC, Quintic-E]}\n")
    run_sweep(scenario.load(path), tmp_path / "out", jobs=1).raise_failures()
    root = tmp_path / "out" / "cruise"
    combined = pd.read_csv(root / "summary.csv")
    assert list(combined["run_id"]) == ["algorithm-CC", "algorithm-Quintic-E"]
    assert list(combined["algorithm"]) == ["CC", "Quintic-E"]
    for run_id in combined["run_id"]:
        assert {p.name for p in (root / run_id).iterdir()} == {"scenario.yaml", "network.net.xml", "timeseries.csv", "summary.csv"}


def test_the_chained_road_gives_the_motion_and_fuel_of_one_edge(tmp_path, emato_r_run, wave_cycle) -> None:
    """The committed single-lane road (1 km edges) and the same road built as one 25 km edge
    give the same run (issue 28, target 4): positions to 1e-6 m, the planner's fuel and every
    summary number to 1e-8. SUMO's own (HBEFA) fuel differs by up to 1.7e-7 per step and
    1.7e-8 in total (measured): SUMO stretches each lane's shape to its length rounded to
    0.1 mm, per edge instead of over 25 km, which moves its positions by up to 3.2e-5 m (x_m)
    and the chord slope its fuel model sees."""
    one_edge = network.build_network(network.road_geometry("single_lane", road.named("rolling")), tmp_path / "one.net.xml",
                                     edge_length_m=math.inf)
    assert network.road_edges(one_edge, "road_0").edge_ids == ("road",)
    single, single_summary, _ = run_acc(tmp_path, wave_cycle, "EMATO-R", network=str(one_edge))
    chained, chained_summary, _ = emato_r_run
    second_edge = network.road_edges(network.network_path("single_lane", "rolling"), "road_0").starts_m[1]
    for vehicle in ("leader", "ego"):
        s = chained.loc[chained["vehicle_id"] == vehicle, "s_m"]
        assert s.min() < second_edge < s.max()  # the run crosses from the first edge to the second
    assert len(single) == len(chained)
    for column, atol in {"s_m": 1e-6, "v_mps": 1e-9, "x_m": 1e-4, "z_m": 1e-5}.items():
        np.testing.assert_allclose(chained[column], single[column], rtol=0, atol=atol, err_msg=column)
    for column, rtol in {"fuel_ml": 1e-8, "slope_rad": 1e-8, "sumo_fuel_mgps": 1e-6}.items():
        np.testing.assert_allclose(chained[column], single[column], rtol=rtol, atol=0, err_msg=column)
    timing = ("wall_s", "solve_ms_median", "solve_ms_p95", "plan_ms_median")
    sumo_fuel = ("sumo_fuel_g", "sumo_fuel_ml", "sumo_mpg")
    numbers = [c for c in single_summary.columns
               if pd.api.types.is_float_dtype(single_summary[c]) and c not in timing + sumo_fuel]
    assert {"distance_m", "fuel_ml", "mpg", "rms_jerk", "min_gap_m"} <= set(numbers)
    np.testing.assert_allclose(chained_summary[numbers].to_numpy(), single_summary[numbers].to_numpy(), rtol=1e-8, atol=0)
    np.testing.assert_allclose(chained_summary[list(sumo_fuel)].to_numpy(), single_summary[list(sumo_fuel)].to_numpy(), rtol=5e-8, atol=0)
