"""What the highway egos compute once a step for all of them is what each would compute alone,
to the bit: the neighbours' forecasts (:func:`forecast_around`), the published paths' centres
(:func:`project_centres`), and the overlap test that skips the bodies out of reach."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.cosim.highway import _overlaps
from emato_sumo.cosim.prediction import (
    PlannedPath,
    forecast_around,
    forecast_neighbours,
    neighbour_centres,
    project_centres,
)
from emato_sumo.cosim.session import Insertion, Neighbour, SumoSession
from emato_sumo.cosim.world import World
from emato_sumo.kinds.base import DEFAULT_SEED, vehicle_type
from emato_sumo.planning.frenet import FrenetTrajectory, TrafficForecast
from emato_sumo.planning.types import Horizon
from emato_sumo.world import network, road, vehicles
from emato_sumo.world.geometry import body_centre, boxes_overlap

DT = 0.1
HORIZON = Horizon(51, DT)
AHEAD_M, BEHIND_M = 100.0, 50.0
SPEED = 15.0
# (id, type, s [m], lane): egos a and b among three cars; "lone" and "lone2" see one car each
# (which keeps its lane: there numpy's one-row matrix product rounds differently from the
# batch's, in the first step for lone's car and the second for lone2's, on the machine this
# was written on), d and e see only each other (a published path each), "alone" sees nobody.
VEHICLES = (("a", "ego", 300.0, 1), ("b", "ego", 340.0, 1), ("c1", "car", 320.0, 0), ("c2", "car", 360.0, 2), ("c3", "car", 385.0, 1),
            ("lone", "ego", 1400.0, 1), ("c4", "car", 1440.0, 2), ("lone2", "ego", 1880.0, 1), ("c5", "car", 1929.0, 0),
            ("d", "ego", 2200.0, 1), ("e", "ego", 2240.0, 0), ("alone", "ego", 3000.0, 1))
EGOS = tuple(v[0] for v in VEHICLES if v[1] == "ego")


@pytest.fixture(scope="module")
def geometry():
    return network.road_geometry("three_lane", road.named("rolling"))


def lane_path(geometry, s0: float, lane: int) -> FrenetTrajectory:
    """A front-bumper path keeping ``lane`` at ``SPEED`` from ``s0`` over the horizon."""
    t = HORIZON.times_s
    s, d = s0 + SPEED * t, np.full(HORIZON.n, geometry.lane_offsets_m[lane])
    x, y, _ = geometry.plane_frame(s, d)
    heading = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    zeros = np.zeros(HORIZON.n)
    return FrenetTrajectory(t, s, np.full(HORIZON.n, SPEED), zeros, d, zeros, zeros, x, y, heading, np.full(HORIZON.n, SPEED), zeros, zeros)


def assert_same_forecast(shared: TrafficForecast, alone: TrafficForecast) -> None:
    assert shared.ids == alone.ids
    for name in ("s_m", "d_m", "x_m", "y_m", "v_mps", "length_m", "width_m"):
        assert getattr(shared, name).shape == getattr(alone, name).shape, name
        np.testing.assert_array_equal(getattr(shared, name), getattr(alone, name), err_msg=name)


@pytest.mark.sumo
def test_every_egos_rows_of_the_shared_forecast_are_its_own_forecast_to_the_bit(geometry) -> None:
    truck, car = vehicles.load("truck"), vehicles.load("sedan")
    net = network.network_path("three_lane", "rolling")
    insertions = [Insertion(vid, kind, s, SPEED, lane) for vid, kind, s, lane in VEHICLES]
    slope = road.named("rolling").slope_rad
    with SumoSession(net, network.road_edges(net, "road_1"), [vehicle_type(truck, "ego"), vehicle_type(car, "car")], insertions, DT,
                     seed=DEFAULT_SEED) as session:
        for vid, *_ in VEHICLES:
            session.take_control(vid)
            session.command_speed(vid, SPEED)
        for vid in EGOS:
            session.watch_neighbours(vid, AHEAD_M, BEHIND_M)
        world = World(session, DT, {vid: 0.0 for vid, *_ in VEHICLES}, road=geometry)
        for step in range(2):  # the first step without published paths, the second with them
            session.step()
            world.refresh()
            neighbours = {vid: world.neighbours(vid) for vid in EGOS}
            assert {vid: sorted(v.vehicle_id for v in found) for vid, found in neighbours.items()} == {
                "a": ["b", "c1", "c2", "c3"], "b": ["a", "c1", "c2", "c3"], "lone": ["c4"], "lone2": ["c5"], "d": ["e"], "e": ["d"], "alone": []}
            for point_vehicles in (False, True):
                for vid in EGOS:
                    found = neighbours[vid]
                    traffic, centres = forecast_around(world, found, geometry, slope, HORIZON, point_vehicles=point_vehicles)
                    seen = neighbour_centres(found, point_vehicles=point_vehicles)
                    assert_same_forecast(traffic, forecast_neighbours(world, found, seen, geometry, slope, HORIZON))
                    for mine, own in zip(centres, neighbour_centres(found), strict=True):
                        np.testing.assert_array_equal(mine, own)
            if step == 1:  # the egos' neighbours followed their published paths
                forecast, _ = forecast_around(world, neighbours["d"], geometry, slope, HORIZON)
                np.testing.assert_array_equal(forecast.s_m[0], world.published("e").centres[0])
            for vid in EGOS:
                world.publish(vid, PlannedPath(lane_path(geometry, world.position[vid], world.lane_index[vid]), truck.sumo.length_m,
                                               geometry, HORIZON))


def test_paths_projected_together_have_the_centres_each_has_alone(geometry) -> None:
    starts = ((500.0, 0), (510.0, 1), (1200.0, 2), (2500.0, 1))
    together = [PlannedPath(lane_path(geometry, s, lane), 7.5, geometry, HORIZON) for s, lane in starts]
    project_centres(together)
    for (s, lane), path in zip(starts, together, strict=True):
        alone = PlannedPath(lane_path(geometry, s, lane), 7.5, geometry, HORIZON).centres  # projected by itself
        assert len(alone[0]) == HORIZON.n
        for mine, own in zip(path.centres, alone, strict=True):
            np.testing.assert_array_equal(mine, own)


def test_once_a_step_computes_once_until_the_next_step() -> None:
    truck = vehicles.load("truck")
    net = network.network_path("single_lane", "flat")
    with SumoSession(net, network.road_edges(net, "road_0"), [vehicle_type(truck, "ego")], [Insertion("a", "ego", 100.0, 10.0)], DT,
                     seed=DEFAULT_SEED) as session:
        world = World(session, DT, {"a": 0.0})
        calls = []
        first = world.once_a_step("key", lambda: calls.append(1) or len(calls))
        assert world.once_a_step("key", lambda: calls.append(1) or len(calls)) == first == 1
        assert world.once_a_step("other", lambda: "other") == "other"
        session.step()
        world.refresh()
        assert world.once_a_step("key", lambda: calls.append(1) or len(calls)) == 2  # computed again after the step


def test_the_overlap_test_that_skips_bodies_out_of_reach_answers_as_the_full_test() -> None:
    truck = vehicles.load("truck")
    length, width = truck.sumo.length_m, truck.sumo.width_m
    rng = np.random.default_rng(3)
    answers = []
    for _ in range(400):
        front = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-np.pi, np.pi)))
        k = int(rng.integers(1, 5))
        # Neighbours around the reach: centres 0 to 12 m from the ego's, any heading, cars or trucks.
        cx, cy = body_centre(*front, length)
        distance, bearing, heading = rng.uniform(0.0, 12.0, k), rng.uniform(-np.pi, np.pi, k), rng.uniform(-np.pi, np.pi, k)
        lengths, widths = rng.choice([4.5, 7.5], k), rng.choice([1.8, 2.4], k)
        x = cx + distance * np.cos(bearing) + 0.5 * lengths * np.cos(heading)  # front bumpers of those centres
        y = cy + distance * np.sin(bearing) + 0.5 * lengths * np.sin(heading)
        neighbours = [Neighbour(f"v{i}", float(x[i]), float(y[i]), float(heading[i]), 10.0, 1, float(lengths[i]), float(widths[i]))
                      for i in range(k)]
        full = bool(boxes_overlap(front[:2], front[2], length, width, np.column_stack([x, y]), heading, lengths, widths).any())
        assert _overlaps(truck, front, neighbours, neighbour_centres(neighbours)) == full
        answers.append(full)
    assert 50 < sum(answers) < 350  # both answers were asked often
    # Corner to corner along the two diagonals, the centres the two half diagonals apart (the
    # farthest two bodies can be and touch) less or more a millimetre.
    front, car_length, car_width = (0.0, 0.0, 0.3), 4.5, 1.8
    cx, cy = body_centre(*front, length)
    reach_a, reach_b = 0.5 * np.hypot(length, width), 0.5 * np.hypot(car_length, car_width)
    diagonal = front[2] + np.arctan2(width, length)  # from the ego's centre to its front left corner
    heading = diagonal - np.arctan2(car_width, car_length)  # the car's rear right corner points back along it
    for gap, expected in ((-1e-3, True), (1e-3, False)):
        centre = np.array([cx, cy]) + (reach_a + reach_b + gap) * np.array([np.cos(diagonal), np.sin(diagonal)])
        car_front = centre + 0.5 * car_length * np.array([np.cos(heading), np.sin(heading)])
        other = Neighbour("v", float(car_front[0]), float(car_front[1]), float(heading), 10.0, 1, car_length, car_width)
        assert bool(boxes_overlap(front[:2], front[2], length, width, car_front[None], np.array([heading]), np.array([car_length]),
                                  np.array([car_width]))[0]) is expected
        assert _overlaps(truck, front, [other], neighbour_centres([other])) is expected


@pytest.mark.sumo
@pytest.mark.parametrize("chord", [False, True])
def test_the_egos_of_a_highway_run_share_one_forecast_a_step(tmp_path, monkeypatch, chord: bool) -> None:
    # In the chord coordinate every planner builds its own road and slope look-up: the egos forecast
    # in the kind's (one pair for the run), else each would make one over every neighbour.
    from emato_sumo.cosim import prediction
    from emato_sumo.kinds import KINDS
    from emato_sumo.kinds.base import RunSetup, road_context
    from emato_sumo.study import scenario as scenario_file

    made = []
    step_forecast = prediction._step_forecast
    monkeypatch.setattr(prediction, "_step_forecast", lambda *args: made.append(1) or step_forecast(*args))
    path = tmp_path / "egos.yaml"
    path.write_text(f"kind: frenet\nvehicle: truck\nslope: rolling\nalgorithm: QF-M\nstop: {{time_s: 1, distance_m: null}}\n"
                    f"frenet: {{egos: 3}}\nreference: {{chord_coordinate: {str(chord).lower()}}}\n")
    run = scenario_file.load(path).runs[0].scenario
    result = KINDS[run.kind].simulate(RunSetup(run, run.vehicle_model, road_context(run, KINDS[run.kind])), None)
    assert result.timeseries["vehicle_id"].nunique() == 3
    assert len(made) == 10  # 10 steps, one forecast each
