"""Several egos in one SUMO run: each predicts the others from their published plans and stays
clear of every vehicle (a platoon behind a braking leader, a group of egos on the highway)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.cosim.prediction import PlannedPath, predict_ahead, shifted_plan
from emato_sumo.cosim.session import Insertion, SumoSession
from emato_sumo.cosim.world import World
from emato_sumo.kinds.base import DEFAULT_SEED, vehicle_type
from emato_sumo.planning.frenet import FrenetTrajectory
from emato_sumo.planning.types import Horizon, Plan
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import network, road, vehicles

DT = 0.1


def plan(s0: float, v0: float, a: float, n: int) -> Plan:
    t = np.arange(n) * DT
    return Plan(DT, s0 + v0 * t + 0.5 * a * t**2, v0 + a * t, np.full(n, a), np.zeros(n), np.zeros(n), np.zeros(n))


def test_a_shifted_plan_starts_one_step_later_and_continues_at_its_last_acceleration() -> None:
    made = plan(100.0, 10.0, -0.5, 50)
    ahead = shifted_plan(made, 51)
    np.testing.assert_array_equal(ahead.s_m[:49], made.s_m[1:])
    np.testing.assert_array_equal(ahead.v_mps[:49], made.v_mps[1:])
    # Samples 49 and 50 lie beyond the plan: the same constant deceleration, on the same time grid.
    t = np.arange(1, 52) * DT
    np.testing.assert_allclose(ahead.s_m, 100.0 + 10.0 * t - 0.25 * t**2, rtol=1e-12)
    np.testing.assert_allclose(ahead.a_mps2, -0.5)
    short = shifted_plan(made, 20)
    np.testing.assert_array_equal(short.s_m, made.s_m[1:21])


def test_a_planned_path_gives_the_body_centres_over_the_next_horizon() -> None:
    highway = network.road_geometry("three_lane", road.named("rolling"))
    horizon = Horizon(51, DT)
    s = 500.0 + 15.0 * horizon.times_s
    d = np.full(horizon.n, 4.0)
    x, y, _ = highway.plane_frame(s, d)
    heading = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    zeros = np.zeros(horizon.n)
    path = FrenetTrajectory(horizon.times_s, s, np.full(horizon.n, 15.0), zeros, d, zeros, zeros, x, y, heading,
                            np.full(horizon.n, 15.0), zeros, zeros)
    s_c, d_c, x_c, y_c, v = PlannedPath(path, 7.5, highway, horizon).centres
    assert len(s_c) == horizon.n and v == 15.0
    # The centre trails the front bumper by half the body (more s on the inside of a curve), at the same offset.
    np.testing.assert_allclose(s[1:] - s_c[:50], 3.75, rtol=0.05)
    np.testing.assert_allclose(d_c, 4.0, atol=0.1)  # the body chord cuts the curve by a few cm
    assert s_c[50] - s_c[49] == pytest.approx(s_c[49] - s_c[48])  # continued at the last velocity
    np.testing.assert_allclose(np.hypot(x_c[:50] - x[1:], y_c[:50] - y[1:]), 3.75, rtol=1e-9)


@pytest.fixture(scope="module")
def braking_cycle(tmp_path_factory) -> Path:
    """A 40 s cycle at 1 Hz: 15 m/s, braking to a stop in 8 s, standing, pulling away."""
    t = np.arange(0, 41)
    v = np.interp(t, [0, 8, 16, 22, 32, 40], [15, 15, 0, 0, 12, 12])
    path = tmp_path_factory.mktemp("cycle") / "stop.csv"
    pd.DataFrame({"time_s": t, "speed_mps": v}).to_csv(path, index=False)
    return path


def run(tmp_path: Path, text: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    path = tmp_path / "many.yaml"
    path.write_text(text)
    out = tmp_path / "results"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    run_dir = next(p for p in (out / "many").iterdir() if p.is_dir())
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv")


@pytest.mark.sumo
@pytest.mark.slow
def test_a_platoon_of_emato_egos_follows_a_leader_to_a_stop_without_collision(tmp_path: Path, braking_cycle: Path) -> None:
    ts, summary = run(tmp_path, f"kind: acc\nvehicle: truck\nslope: flat\ncycle: {braking_cycle}\nwindow: full\n"
                                "algorithm: EMATO-R\nacc: {initial_gap_m: 40, platoon_size: 3}\n")
    truck = vehicles.load("truck")
    assert list(summary["vehicle_id"]) == ["ego0", "ego1", "ego2"]
    assert (summary["collisions"] == 0).all()
    # Front-to-front gaps stay above a body length (bumper gap > 0) for every ego, the one
    # behind an ego included, through the stop.
    assert (summary["min_gap_m"] > truck.sumo.length_m).all()
    egos = ts[ts["role"] == "ego"]
    assert set(egos.groupby("vehicle_id")["leader_id"].first()) == {"leader", "ego0", "ego1"}
    assert egos["v_mps"].min() < 0.5  # the platoon did stop


@pytest.mark.sumo
@pytest.mark.slow
def test_highway_egos_see_each_other_and_stay_clear(tmp_path: Path) -> None:
    ts, summary = run(tmp_path, "kind: frenet\nvehicle: truck\nslope: rolling\nalgorithm: EMATO-FM\nstop: {time_s: 8, distance_m: null}\n"
                                "frenet: {egos: 4, ego_spacing_m: 40}\n")
    assert list(summary["vehicle_id"]) == ["ego0", "ego1", "ego2", "ego3"]
    assert (summary["collisions"] == 0).all() and (summary["overlap_steps"] == 0).all()
    assert (summary["closest_approach_m"] > 3.0).all()
    egos = ts[ts["role"] == "ego"]
    assert egos["leader_id"].str.startswith("ego").any()  # an ego followed another ego for a while


@pytest.mark.sumo
def test_a_published_plan_is_what_the_others_predict_from_the_next_step_on() -> None:
    truck = vehicles.load("truck")
    insertions = (Insertion("a", "ego", 200.0, 10.0), Insertion("b", "ego", 150.0, 10.0))
    net = network.network_path("single_lane", "flat")
    with SumoSession(net, network.road_edges(net, "road_0"), [vehicle_type(truck, "ego")], list(insertions),
                     DT, seed=DEFAULT_SEED) as session:
        world = World(session, DT, {"a": 0.0, "b": 0.0})
        made = plan(world.position["a"], 10.0, -0.5, 50)
        world.publish("a", made)
        before = predict_ahead(world, "a", 51)  # not yet: the state's constant-acceleration projection
        np.testing.assert_allclose(before.s_m, 200.0 + 10.0 * np.arange(51) * DT)
        session.step()
        world.refresh()
        after = predict_ahead(world, "a", 51)
        np.testing.assert_array_equal(after.s_m, shifted_plan(made, 51).s_m)
        assert world.published("b") is None and predict_ahead(world, "b", 51).s_m[0] == world.position["b"]
        session.step()
        world.refresh()
        assert world.published("a") is None  # a plan is read for one step only
