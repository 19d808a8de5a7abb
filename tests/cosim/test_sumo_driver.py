"""Algorithm SUMO (SUMO's own driver, the sumo_driver block) in every kind: short real SUMO runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from emato_sumo.cosim.session import Insertion, SumoSession
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import network, road, vehicles

pytestmark = pytest.mark.sumo

DT = 0.1
OVERTAKE = ("traffic: {lanes: [{lane: 1, speed_kmh: 30, first_s_m: 200, spacing_m: 100, count: 2}, "
            "{lane: 0, speed_kmh: 50, first_s_m: 0, spacing_m: 70, count: 5}]}\n")  # a slow car ahead in the ego's lane


def run(tmp_path: Path, text: str, name: str = "driver") -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Run the scenario ``text``; its timeseries, summary and resolved scenario."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    out = tmp_path / "results"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    run_dir = out / name / "single"
    resolved = yaml.safe_load((run_dir / "scenario.yaml").read_text())
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv"), resolved


def acc_text(wave_cycle: Path, driver: str = "", extra: str = "") -> str:
    return (f"kind: acc\nvehicle: truck\nslope: rolling\ncycle: {wave_cycle}\nwindow: full\nalgorithm: SUMO\n"
            f"acc: {{initial_gap_m: 40}}\nstop: {{time_s: 30}}\n{driver}{extra}")


def scored_by_the_planner_model(ts: pd.DataFrame, model: vehicles.VehicleModel) -> None:
    """The ego's fuel is the sum of rate * dt, the rate the vehicle's executed-motion fuel of its
    recorded motion (world/vehicles.py), and SUMO's HBEFA fuel is recorded every step."""
    ego = ts[ts["role"] == "ego"]
    rate = model.executed_fuel_rate(ego["v_mps"].to_numpy()[:-1], ego["a_mps2"].to_numpy()[:-1], ego["slope_rad"].to_numpy()[:-1])
    np.testing.assert_allclose(ego["fuel_rate_mlps"].to_numpy()[:-1], rate, rtol=1e-12)
    np.testing.assert_allclose(np.diff(ego["fuel_ml"].to_numpy()), rate * DT, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.diff(ego["v_mps"].to_numpy()), ego["a_mps2"].to_numpy()[:-1] * DT, atol=1e-9)
    sumo = ego["sumo_fuel_mgps"].iloc[:-1]
    assert sumo.notna().all() and (sumo >= 0).all() and (sumo > 0).mean() > 0.5
    assert (ego["algorithm"] == "SUMO").all() and ego["solve_ms"].isna().all()


def test_car_following_by_sumo_is_scored_like_every_ego(tmp_path: Path, wave_cycle: Path, truck) -> None:
    ts, summary, resolved = run(tmp_path, acc_text(wave_cycle))
    row = summary.iloc[0]
    assert row["algorithm"] == "SUMO" and row["collisions"] == 0 and row["n_solves"] == 0
    assert len(ts[ts["vehicle_id"] == "ego"]) == 301
    scored_by_the_planner_model(ts, truck)
    ego = ts[ts["vehicle_id"] == "ego"]
    assert row["fuel_ml"] == pytest.approx(ego["fuel_ml"].iloc[-1]) and row["sumo_fuel_g"] == pytest.approx(
        ego["sumo_fuel_mgps"].sum() * DT / 1000)
    assert row["mean_sq_jerk"] == pytest.approx(np.mean(ego["jerk_mps3"].dropna() ** 2))
    # The defaults are written out: SUMO's (Krauss, LC2013, tau 1 s, minGap 2.5 m, sigma 0.5), the truck's bounds.
    assert resolved["sumo_driver"] == {"car_follow_model": "Krauss", "tau_s": 1.0, "accel_mps2": 2.0, "decel_mps2": 3.0, "sigma": 0.5,
                                       "min_gap_m": 2.5, "lane_change_model": "LC2013"}
    assert "seed" not in resolved and resolved["run"]["seed"] == 42  # SUMO's seed when none is given
    # SUMO's driver keeps its bounds (Krauss's emergency braking aside, which this run does not need).
    assert ego["a_mps2"].dropna().between(-3.0 - 1e-9, 2.0 + 1e-9).all() and ego["gap_m"].min() > 7.5


def test_pulse_and_glide_by_sumo_drives_the_distance(tmp_path: Path, sedan) -> None:
    ts, summary, _ = run(tmp_path, "kind: png\nvehicle: sedan\nslope: rolling\nalgorithm: SUMO\nstop: {distance_m: 300}\n"
                                   "sumo_driver: {car_follow_model: IDM, tau_s: 1.2}\n")
    row = summary.iloc[0]
    assert row["collisions"] == 0 and 300.0 - 1e-6 <= row["distance_m"] < 303.0
    scored_by_the_planner_model(ts, sedan)
    assert ts["v_mps"].max() <= 20.0 + 1e-9  # at most the desired speed (png.v_desired_mps)


def test_a_perfect_krauss_driver_on_the_empty_road_is_cruise_control(tmp_path: Path) -> None:
    """Krauss without imperfection (sigma 0) starting at the desired speed holds it, as CC does:
    the same speeds every step, the same fuel under both models."""
    text = "kind: png\nvehicle: truck\nslope: rolling\nstop: {distance_m: 300}\nsumo_driver: {sigma: 0}\nalgorithm: "
    sumo, sumo_summary, _ = run(tmp_path, text + "SUMO\n", "sumo")
    cc, cc_summary, _ = run(tmp_path, text + "CC\n", "cc")
    np.testing.assert_allclose(sumo["v_mps"], cc["v_mps"], atol=1e-9)
    np.testing.assert_allclose(sumo["s_m"], cc["s_m"], atol=1e-6)
    for column in ("fuel_ml", "sumo_fuel_g", "distance_m"):
        assert sumo_summary[column].iloc[0] == pytest.approx(cc_summary[column].iloc[0], rel=1e-9), column


@pytest.mark.parametrize("lane_change", ["LC2013", "SL2015"])
def test_highway_ego_changes_lanes_by_sumos_model(tmp_path: Path, sedan, lane_change: str) -> None:
    ts, summary, _ = run(tmp_path, "kind: frenet\nvehicle: sedan\nslope: rolling\nalgorithm: SUMO\nstop: {distance_m: 400}\n"
                         f"sumo_driver: {{lane_change_model: {lane_change}}}\n" + OVERTAKE)
    row = summary.iloc[0]
    ego = ts[ts["role"] == "ego"]
    # Behind a 30 km/h car SUMO's model overtakes (lane-change mode left at SUMO's): the records follow the lanes,
    # in one step (LC2013) or moving sideways at SUMO's default 1 m/s (SL2015, the sublane model).
    assert np.abs(np.diff(ego["d_m"])).max() > 3.0 if lane_change == "LC2013" else np.abs(np.diff(ego["d_m"])).max() < 0.15
    assert row["lane_changes"] >= 1 and set(ego["lane_index"]) > {1}
    geometry = network.road_geometry("three_lane", road.named("rolling"))
    np.testing.assert_array_equal(ego["lane_index"], geometry.lane_index(ego["d_m"]))
    assert row["collisions"] == 0 and row["overlap_steps"] == 0 and row["closest_approach_m"] > 3.0
    assert 400.0 <= row["distance_m"] < 420.0 and row["n_solves"] == 0
    before = ego[ego["lane_index"] == 1]
    assert (before["leader_id"].iloc[:20] == "lane1.0").all() and before["gap_m"].iloc[0] == pytest.approx(200 - 100 - 4.5, abs=0.5)
    scored_by_the_planner_model(ts, sedan)


def test_sumo_idm_is_the_sumo_driver_with_the_acc_spacing(tmp_path: Path, wave_cycle: Path) -> None:
    """The old name keeps its meaning: SUMO-IDM = SUMO with IDM, tau = the headway (1.5 s) and
    minGap = d_min minus the truck's length (30 - 7.5 m); the two runs are identical."""
    text = acc_text(wave_cycle).replace("algorithm: SUMO\n", "algorithm: SUMO-IDM\n")
    old, _, _ = run(tmp_path, text, "old")
    new, _, _ = run(tmp_path, acc_text(wave_cycle, "sumo_driver: {car_follow_model: IDM, tau_s: 1.5, min_gap_m: 22.5}\n"), "new")
    np.testing.assert_array_equal(old["s_m"], new["s_m"])
    np.testing.assert_array_equal(old["sumo_fuel_mgps"].fillna(-1), new["sumo_fuel_mgps"].fillna(-1))


def test_the_same_seed_repeats_the_run_and_another_differs(tmp_path: Path, wave_cycle: Path) -> None:
    driver = "sumo_driver: {sigma: 0.5}\n"
    first, _, resolved = run(tmp_path / "a", acc_text(wave_cycle, driver, "seed: 7\n"))
    assert resolved["seed"] == resolved["run"]["seed"] == 7
    again, _, _ = run(tmp_path / "b", acc_text(wave_cycle, driver, "seed: 7\n"))
    other, _, _ = run(tmp_path / "c", acc_text(wave_cycle, driver, "seed: 8\n"))
    ego = [frame.loc[frame["vehicle_id"] == "ego", "s_m"].to_numpy() for frame in (first, again, other)]
    np.testing.assert_array_equal(ego[0], ego[1])  # bit-identical
    assert np.abs(ego[0] - ego[2]).max() > 0.1


@pytest.mark.parametrize(("kind", "driver"), [
    ("acc", {}),
    ("acc", {"car_follow_model": "IDM", "tau_s": 1.4, "accel_mps2": 1.2, "decel_mps2": 2.5, "min_gap_m": 4.0}),
    ("png", {"car_follow_model": "EIDM", "tau_s": 0.8}),
    ("png", {"car_follow_model": "ACC", "min_gap_m": 3.0}),
    ("frenet", {"car_follow_model": "CACC", "tau_s": 0.6, "lane_change_model": "SL2015"}),
    ("frenet", {"car_follow_model": "Krauss", "sigma": 0.2, "lane_change_model": "LC2013"}),
])
def test_sumo_reports_the_configured_driver(kind: str, driver: dict, wave_cycle: Path) -> None:
    """The vType each kind inserts for its SUMO-driven ego is what SUMO then reports (its
    vehicletype getters and the model names of its saved state)."""
    data = {"kind": kind, "vehicle": "sedan", "slope": "flat", "algorithm": "SUMO", "sumo_driver": driver}
    if kind == "acc":
        data.update(cycle=str(wave_cycle), window="full")
    loaded = scenario.load_mapping(data).base
    setup = RunSetup(loaded, loaded.vehicle_model, road_context(loaded, KINDS[kind]))
    asked = KINDS[kind].algorithms["SUMO"].ego_type(setup, 19.0)
    net = network.network_path(KINDS[kind].road, "flat")
    with SumoSession(net, setup.road.edges, [asked], [Insertion("ego", "ego", 100.0, 10.0)], DT, seed=42) as session:
        held = session.vehicle_type("ego")
    sedan = vehicles.load("sedan")
    expected = {"car_following": "Krauss", "tau_s": 1.0, "min_gap_m": 2.5, "lane_change": "LC2013", "accel_mps2": 2.0, "decel_mps2": 3.0}
    expected |= {key: driver[name] for key, name in (("car_following", "car_follow_model"), ("tau_s", "tau_s"), ("min_gap_m", "min_gap_m"),
                                                     ("lane_change", "lane_change_model"), ("accel_mps2", "accel_mps2"),
                                                     ("decel_mps2", "decel_mps2")) if name in driver}
    for key, value in expected.items():
        assert getattr(held, key) == pytest.approx(value) if isinstance(value, float) else getattr(held, key) == value, key
    krauss = expected["car_following"] == "Krauss"
    assert held.sigma == pytest.approx(driver.get("sigma", 0.5) if krauss else -1.0)  # -1: the model has no imperfection
    assert (held.length_m, held.width_m, held.emission_class) == (sedan.sumo.length_m, sedan.sumo.width_m, sedan.sumo.emission_class)
    assert held.max_speed_mps == pytest.approx(19.0)
