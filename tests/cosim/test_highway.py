"""Short real SUMO runs of the three-lane highway with the paper's traffic (250 m each)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.errors import InputError
from emato_sumo.metrics.records import SUMMARY_COLUMNS, TIMESERIES_COLUMNS, mpg
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import network, road
from emato_sumo.world.geometry import ChordRoad

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

ALGORITHMS = ("QF-V", "QF-M", "QF-E", "EMATO-FV", "EMATO-FM", "EMATO-FE")


def run_highway(tmp_path: Path, text: str, slope: str = "rolling", distance_m: float = 250.0) -> tuple[pd.DataFrame, pd.DataFrame]:
    path = tmp_path / "hw.yaml"
    path.write_text(f"kind: frenet\nvehicle: truck\nslope: {slope}\nstop: {{distance_m: {distance_m:g}}}\n" + text)
    out = tmp_path / "results"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    run_dir = next(p for p in (out / "hw").iterdir() if p.is_dir())
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv")


@pytest.fixture(scope="module")
def geometry():
    return network.road_geometry("three_lane", road.named("rolling"))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_short_highway_run_is_safe_exact_and_changes_lane(tmp_path: Path, geometry, algorithm: str) -> None:
    ts, summary = run_highway(tmp_path, f"algorithm: {algorithm}\n")
    row = summary.iloc[0]
    assert list(summary.columns)[: len(SUMMARY_COLUMNS)] == list(SUMMARY_COLUMNS)
    assert set(TIMESERIES_COLUMNS) <= set(ts.columns)
    # The ego starts 20 m behind a 56 km/h car in its lane with v_d = 70 km/h: the speed-tracking
    # costs leave the lane; the fuel-only cost (QF-E) may stay behind it.
    assert ts["lane_index"].iloc[0] == 1
    if algorithm[-1] in "VM":
        assert row["lane_changes"] >= 1 and (ts["lane_index"] != 1).any()
    assert row["collisions"] == 0 and row["overlap_steps"] == 0
    assert row["closest_approach_m"] >= 5.0
    # SUMO's ego position is the plan's; its lane follows the lateral offset.
    assert ts["plan_error_m"].max() < 0.01
    np.testing.assert_array_equal(ts["lane_index"], geometry.lane_index(ts["d_m"]))
    # The run ends once 250 m are travelled (the final state recorded); fuel is the sum of rate * dt.
    assert 250.0 <= row["distance_m"] < 253.0
    np.testing.assert_allclose(np.diff(ts["fuel_ml"]), ts["fuel_rate_mlps"].iloc[:-1] * 0.1, rtol=1e-12)
    assert ts["v_mps"].between(0.0, 27.0).all()
    if algorithm.startswith("EMATO"):
        assert row["n_solves"] == len(ts) - 1 and row["solve_ms_median"] > 0
    else:
        assert row["n_solves"] == 0
    assert row["plan_ms_median"] > 0


def test_sumo_driven_traffic_and_two_egos(tmp_path: Path) -> None:
    ts, summary = run_highway(tmp_path, "algorithm: QF-M\ntraffic: {model: sumo, seed: 7}\nfrenet: {egos: 2}\n")
    assert list(summary["vehicle_id"]) == ["ego0", "ego1"]
    assert (summary["overlap_steps"] == 0).all()
    # Each ego is traffic to the other: they start 60 m apart in one lane and both see it.
    first = ts[ts["time_s"] == 0.0].set_index("vehicle_id")
    assert first.loc["ego1", "s_m"] - first.loc["ego0", "s_m"] == pytest.approx(60.0, abs=1e-3)
    steps = ts[ts["fuel_rate_mlps"].notna()]  # every row but the final states
    assert steps["closest_m"].notna().all() and len(steps) == len(ts) - 2


def test_sumo_reports_a_collision_for_a_lane_change_where_its_lane_positions_are_misaligned(geometry) -> None:
    """Why the summary reports geometric overlaps next to SUMO's collisions (see docs/planners.md, "The highway").

    The ego (truck) changes from lane 1 to lane 2 while a car drives 3 m ahead of it in
    lane 1 at the same speed, so the bodies never touch. Around s = 1 230 m, where lane 2's
    positions run about 6 m ahead of lane 1's, SUMO reports a collision; at s = 300 m, where
    they agree, it does not.
    """
    from emato_sumo.cosim.session import Insertion, SumoSession, VehicleType
    from emato_sumo.kinds.base import DEFAULT_SEED

    net = network.network_path("three_lane", "rolling")
    types = [VehicleType("ego", 7.5, 2.4, "HBEFA4/RT_le7.5t_Euro-VI_A-C", 60.0), VehicleType("car", 4.5, 2.0, "HBEFA4/PC_petrol_Euro-4", 60.0)]
    reported = {}
    for s0 in (1230.0, 300.0):
        speed = 15.0
        with SumoSession(net, network.road_edges(net, "road_1"), types, [Insertion("car", "car", s0 + 7.5, speed, 1), Insertion("ego", "ego", s0, speed, 1)], 0.1,
                         seed=DEFAULT_SEED) as session:
            for vid in ("car", "ego"):
                session.take_control(vid)
                session.track(vid)
                session.command_speed(vid, speed)
            for k in range(1, 41):
                s, d = s0 + speed * 0.1 * k, min(3.0, 0.1 * k)
                x, y, _ = geometry.frenet_to_global(s, d)
                ahead_x, ahead_y, _ = geometry.frenet_to_global(s + 0.5, d)
                session.move_to("ego", float(x), float(y), float(np.arctan2(ahead_y - y, ahead_x - x)), int(geometry.lane_index(d)))
                session.step()
                fronts = np.array([session.reading(vid).xyz_m[:2] for vid in ("car", "ego")])
                car_s, ego_s = geometry.global_to_frenet(fronts[:, 0], fronts[:, 1])[0]
                assert car_s - 4.5 - ego_s == pytest.approx(3.0, abs=0.05)  # the true bumper gap
            reported[s0] = (session.collisions.get("ego", 0), session.sumo_only_collisions.get("ego", 0))
    assert reported == {1230.0: (0, 1), 300.0: (0, 0)}  # SUMO's report, but the bodies are 3 m apart: SUMO-only



def test_the_reference_o4_v2_switch_changes_the_accounted_fuel_by_o4_v2_minus_v4_and_nothing_else(tmp_path: Path, truck) -> None:
    # QF-V ranks by speed alone: its motion does not depend on the fuel model, so only the rates differ.
    (tmp_path / "ours").mkdir()
    (tmp_path / "typo").mkdir()
    ours, _ = run_highway(tmp_path / "ours", "algorithm: QF-V\n")
    typo, _ = run_highway(tmp_path / "typo", "algorithm: QF-V\nreference: {fuel_o4_v2: true}\n")
    ego = [ts[ts["role"] == "ego"].reset_index(drop=True) for ts in (ours, typo)]
    for column in ("s_m", "d_m", "v_mps", "a_mps2", "a_traction_mps2"):
        np.testing.assert_array_equal(ego[0][column], ego[1][column])
    v = ego[0]["v_mps"].to_numpy()[:-1]  # the last row is the state after the last step: no rate
    change = (ego[1]["fuel_rate_mlps"] - ego[0]["fuel_rate_mlps"]).to_numpy()[:-1]
    np.testing.assert_allclose(change, truck.fuel.o[4] * (v**2 - v**4), rtol=1e-9, atol=1e-12)
    assert change[0] == pytest.approx(-0.0099, abs=5e-5)  # the start at 70 km/h (METHOD 1.4: truck -0.0099 mL/s)


def test_chord_coordinate_drives_the_traffic_at_dh_dt_times_its_rate_and_scores_on_t(tmp_path: Path, truck) -> None:
    # The reference's coordinate on the flat road: positions and the distance in units of the spline parameter t.
    ts, summary = run_highway(tmp_path, "algorithm: QF-V\noutput: {traffic: true}\nreference: {chord_coordinate: true}\n", "flat", 150.0)
    chord = ChordRoad.of(network.road_geometry("three_lane", road.named("flat")))
    line = chord.line
    ego = ts[ts["role"] == "ego"]
    # The ego starts at t = 100 (140.48 m of road) at 19.44 units of t per second: 1.381 x 19.44 = 26.86 m/s.
    assert ego["s_m"].iloc[0] == pytest.approx(float(chord.road_m(100.0)), abs=1e-3)
    assert ego["s_m"].iloc[0] == pytest.approx(140.48, abs=0.01)
    assert ego["v_mps"].iloc[0] == pytest.approx(26.86, abs=0.01)
    assert ego["plan_error_m"].max() < 0.01
    # The fuel is the shared model's on the motion SUMO executed (physical speed and acceleration), as without the switch.
    steps = ego.iloc[:-1]
    np.testing.assert_allclose(steps["fuel_rate_mlps"], truck.executed_fuel_rate(steps["v_mps"], steps["a_mps2"], 0.0), rtol=1e-12)
    np.testing.assert_allclose(np.diff(ego["fuel_ml"]), steps["fuel_rate_mlps"] * 0.1, rtol=1e-12)
    # Every traffic vehicle's commanded speed is dh/dt x its lane's rate where its centre then is: on the
    # reference line (lane 1, 56 km/h) its centre's t advances at the rate to 1e-3 of it.
    for vehicle_id in ("lane1.2", "lane1.3"):
        car = ts[ts["vehicle_id"] == vehicle_id]
        front = chord.coordinate(car["s_m"].to_numpy())
        centre = front - 2.25 / chord.stretch(front)
        centre_plane = np.hypot(line.spline_x(centre + 56.0 / 3.6 * 0.1, 1), line.spline_y(centre + 56.0 / 3.6 * 0.1, 1))
        np.testing.assert_allclose(car["v_mps"].to_numpy()[1:], (56.0 / 3.6 * centre_plane)[:-1], rtol=2e-3)
        np.testing.assert_allclose(np.diff(centre)[1:] / 0.1, 56.0 / 3.6, rtol=1e-3)
    # The run ends once 150 units of t are travelled; mpg_chord is on them, mpg on the road's metres, from the same fuel.
    row = summary.iloc[0]
    assert 150.0 <= row["distance_chord"] < 153.0 and row["distance_m"] > 190.0
    assert row["distance_chord"] == pytest.approx(float(np.diff(chord.coordinate(ego["s_m"].iloc[[0, -1]].to_numpy()))[0]))
    assert row["mpg_chord"] / row["mpg"] == pytest.approx(row["distance_chord"] / row["distance_m"])


def test_chord_coordinate_records_no_traffic_unless_asked_and_needs_constant_traffic(tmp_path: Path) -> None:
    ts, summary = run_highway(tmp_path, "algorithm: QF-V\nreference: {chord_coordinate: true}\n", "flat", 30.0)
    assert set(ts["role"]) == {"ego"} and np.isfinite(summary["mpg_chord"].iloc[0])
    with pytest.raises(InputError, match="needs traffic: {model: constant}, not 'sumo'") as error:
        scenario.load_mapping({"kind": "frenet", "reference": {"chord_coordinate": True}, "traffic": {"model": "sumo"}})
    assert "reference.chord_coordinate" in str(error.value)


def test_plane_point_kinematics_charge_each_step_its_first_rate_and_leave_qf_vs_motion(tmp_path: Path, truck) -> None:
    # QF-V ranks by speed alone and the plane points change only its curvature test here: the same motion, with the
    # reference's charge beside the physical fuel.
    (tmp_path / "chord").mkdir()
    (tmp_path / "plane").mkdir()
    chord, _ = run_highway(tmp_path / "chord", "algorithm: QF-V\nreference: {chord_coordinate: true}\n", "flat", 60.0)
    ts, summary = run_highway(tmp_path / "plane", "algorithm: QF-V\nreference: {chord_coordinate: true, plane_point_kinematics: true}\n",
                              "flat", 60.0)
    for column in ("s_m", "d_m", "v_mps", "a_mps2", "fuel_rate_mlps", "fuel_ml"):
        np.testing.assert_array_equal(ts[column], chord[column])
    assert chord["reference_fuel_rate_mlps"].isna().all()
    steps = ts.iloc[:-1]
    charged = steps["reference_fuel_rate_mlps"].to_numpy()
    assert np.isfinite(charged).all() and np.isnan(ts["reference_fuel_rate_mlps"].iloc[-1])
    # Where a unit of t is 1.38 m the points jump at every table sample: in 8 of the 33 steps the jumps add up to a
    # positive acceleration of metres per second squared, charged 35 to 60 times the coasting truck's rate.
    assert (charged > 5 * steps["fuel_rate_mlps"].to_numpy()).sum() == 8
    row = summary.iloc[0]
    assert row["reference_fuel_ml"] == pytest.approx(charged.sum() * 0.1, rel=1e-12)
    assert row["reference_mpg_chord"] == pytest.approx(mpg(row["distance_chord"], row["reference_fuel_ml"]), rel=1e-12)
    assert row["reference_fuel_ml"] > 2 * row["fuel_ml"] and np.isnan(pd.read_csv(next((tmp_path / "chord" / "results" / "hw").glob(
        "*/summary.csv")))["reference_mpg_chord"].iloc[0])


def test_plane_point_kinematics_need_the_chord_coordinate() -> None:
    with pytest.raises(InputError, match="needs reference.chord_coordinate: true") as error:
        scenario.load_mapping({"kind": "frenet", "reference": {"plane_point_kinematics": True}})
    assert "reference.plane_point_kinematics" in str(error.value)


def test_point_vehicles_drive_the_traffics_front_bumpers_at_their_rate_along_t(tmp_path: Path) -> None:
    # The reference's vehicles are points at their s: with point_vehicles the front bumper (where the traffic is
    # placed) keeps the lane's rate in t, not the body centre.
    ts, _ = run_highway(tmp_path, "algorithm: QF-V\noutput: {traffic: true}\n"
                        "reference: {chord_coordinate: true, circle_only: true, point_vehicles: true}\n", "flat", 80.0)
    chord = ChordRoad.of(network.road_geometry("three_lane", road.named("flat")))
    for vehicle_id in ("lane1.2", "lane1.3"):
        front = chord.coordinate(ts[ts["vehicle_id"] == vehicle_id]["s_m"].to_numpy())
        np.testing.assert_allclose(np.diff(front)[1:] / 0.1, 56.0 / 3.6, rtol=1e-3)
        centre = front - 2.25 / chord.stretch(front)
        assert np.abs(np.diff(centre)[1:] / 0.1 / (56.0 / 3.6) - 1.0).max() > 2e-3  # the centre's rate drifts as the stretch changes


def test_point_vehicles_leave_the_recorded_gap_between_the_bodies(tmp_path: Path) -> None:
    # The planner sees front bumpers; the records (gap_m to the vehicle ahead in the ego's lane) stay the bodies':
    # the leader's front less its 4.5 m length less the ego's front, as without the switch.
    ts, _ = run_highway(tmp_path, "algorithm: QF-V\noutput: {traffic: true}\n"
                        "reference: {chord_coordinate: true, circle_only: true, point_vehicles: true}\n", "flat", 80.0)
    ego = ts[(ts["role"] == "ego") & (ts["leader_id"].fillna("") != "")]
    fronts = ts.set_index(["time_s", "vehicle_id"])["s_m"]
    leader_front = fronts.loc[list(zip(ego["time_s"], ego["leader_id"], strict=True))].to_numpy()
    assert len(ego) > 20
    np.testing.assert_allclose(ego["gap_m"].to_numpy(), leader_front - 4.5 - ego["s_m"].to_numpy(), rtol=0, atol=0.05)
