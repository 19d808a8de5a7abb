"""The Frenet candidate planner and EMATO re-timing, on hand-made traffic (no SUMO)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from emato_sumo.errors import InputError
from emato_sumo.kinds.frenet import PAPER_TRAFFIC
from emato_sumo.planning.frenet import (
    FrenetChoice,
    FrenetState,
    QuinticFrenetPlanner,
    TrafficForecast,
    candidate_quintics,
    candidate_trajectory,
    clearance_to_traffic,
    evaluate_paths,
    lane_keeping_forecast,
    leading_vehicle,
    lane_speed_factor,
    path_speed,
    score,
)
from emato_sumo.planning.frenet_emato import EmatoFrenet, HighwayPolicy, retime
from emato_sumo.planning.longitudinal import plan_from_motion, planned_fuel_ml
from emato_sumo.planning.settings import (
    REFERENCE_LATERAL_OFFSETS_M,
    FrenetReference,
    FrenetSettings,
)
from emato_sumo.planning.solver.nlp import NlpInstance
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon
from emato_sumo.planning.weights import PRESETS
from emato_sumo.study import scenario
from emato_sumo.world import geometry, network, road, vehicles

V_D = 70.0 / 3.6
HOLISTIC = PRESETS["holistic"]
CAR_LENGTH, CAR_WIDTH = 4.5, 2.0
HORIZON = Horizon(51, 0.1)  # 5 s


@pytest.fixture(scope="module")
def straight():
    """A flat straight three-lane road, 2 km (lanes at d = -4, 0, +4)."""
    return STRAIGHT


@pytest.fixture(scope="module")
def highway():
    return network.road_geometry("three_lane", road.named("rolling"))


def flat(s):
    return np.zeros_like(np.asarray(s, dtype=float))


STRAIGHT = geometry.RoadGeometry("straight", geometry.straight_line(2000.0), road.named("flat", 2000.0), (-4.0, 0.0, 4.0), 4.0)


def cars(config: FrenetSettings, *placed: tuple[float, float, float]) -> TrafficForecast:
    """Cars at centres (s, d) on the straight road, keeping lane at speed v: ``placed`` = (s, d, v) tuples."""
    s, d, v = (np.array([p[i] for p in placed], dtype=float) for i in range(3))
    n = len(placed)
    return lane_keeping_forecast(tuple(f"car{i}" for i in range(n)), s, d, v, np.full(n, CAR_LENGTH), np.full(n, CAR_WIDTH),
                                 STRAIGHT, flat, HORIZON.n, HORIZON.dt_s)


def test_the_speed_keeping_set_has_the_reference_grid(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    state, traffic = FrenetState(100.0, V_D, 0.0, 0.0), cars(config)
    cands = planner.evaluate(state, traffic)
    assert HORIZON.n == 51 and cands.size == 26 * 11  # ends s + 20 ... s + 145 m x d in -5 ... +5 m
    ends = np.round(cands.s[0][:, -1] - 100.0, 9)
    assert ends.min() == 20.0 and ends.max() == 145.0
    np.testing.assert_allclose(cands.s[1][:, -1], V_D)
    # Alone on the road QF-V keeps the speed: it ends nearest to where v_d leads (s + 97.2 m). Its cost
    # ignores d (as the reference's: r_d is computed but unused), so the tie goes to the first offset, -5 m.
    choice = planner.choose(state, traffic)
    chosen, i = choice.candidates, choice.index
    assert chosen.s[0][i, -1] == pytest.approx(100.0 + 95.0) and chosen.d[0][i, -1] == pytest.approx(-5.0)
    same_end = np.isclose(cands.s[0][:, -1], 195.0)
    np.testing.assert_allclose(cands.costs["QF-V"][same_end], chosen.costs["QF-V"][i])
    # choose evaluates only the candidates whose quintics pass the jerk and speed tests.
    plausible = cands.checks["jerk"] & cands.checks["jerk_sum"] & (cands.s[1].min(axis=1) >= 0)
    assert choice.generated == cands.size and chosen.size == plausible.sum()


def test_choose_picks_what_evaluating_every_candidate_picks(truck, highway):
    """Along a closed loop among the paper's traffic, the cheapest feasible candidate of the
    full evaluation is the one choose returns (which evaluates about a fifth of them, and tests
    about half of those against the traffic: the cheapest, until one is feasible)."""
    lane = network.lane_slope_profile(network.network_path("three_lane", "rolling"), "road_1")
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, highway, lane.slope_rad_held, "QF-M", config, HORIZON)
    starts = [(lane_.lane, lane_.first_s_m + lane_.spacing_m * i, lane_.speed_kmh / 3.6) for lane_ in PAPER_TRAFFIC for i in range(lane_.count)]
    s0, d, v = (np.array(values, dtype=float) for values in zip(*[(s, highway.lane_offsets_m[k], speed) for k, s, speed in starts]))
    state, evaluated, tested = FrenetState(100.0, V_D, 0.0, 0.0), [], []
    for k in range(60):
        traffic = lane_keeping_forecast(tuple(map(str, range(len(s0)))), s0 + v * k * HORIZON.dt_s, d, v, np.full(len(s0), CAR_LENGTH),
                                        np.full(len(s0), CAR_WIDTH), highway, lane.slope_rad_held, HORIZON.n, HORIZON.dt_s)
        choice = planner.choose(state, traffic)
        every = planner.evaluate(state, choice.traffic)
        feasible = np.flatnonzero(every.feasible)
        best = int(feasible[np.argmin(every.costs["QF-M"][feasible])])
        chosen = choice.candidates
        np.testing.assert_array_equal(chosen.d_poly.coefficients[choice.index], every.d_poly.coefficients[best])
        np.testing.assert_array_equal(chosen.s_poly.coefficients[choice.index], every.s_poly.coefficients[best])
        assert chosen.costs["QF-M"][choice.index] == every.costs["QF-M"][best]
        assert chosen.clearance_m[choice.index] == every.clearance_m[best]
        evaluated.append(chosen.size / choice.generated)
        untested = np.isnan(chosen.clearance_m)
        assert not (chosen.checks["collision"][untested].any() or chosen.checks["footprint"][untested].any())
        tested.append(1.0 - untested.mean())
        state = candidate_trajectory(chosen, choice.index).state(1)
    assert 0.05 < np.median(evaluated) < 0.5
    assert 0.1 < np.median(tested) < 0.8


def test_evaluated_paths_equal_every_row_evaluated_on_its_own(truck, highway):
    """evaluate_paths looks the road up once per end position (the frame, slope and its cosine
    and sine are shared by that position's offsets): bit for bit what the road, the path
    speed and the fuel model give for each row on its own, on the rolling curved highway."""
    lane = network.lane_slope_profile(network.network_path("three_lane", "rolling"), "road_1")
    config = FrenetSettings()
    quintics = candidate_quintics(FrenetState(1200.0, V_D, 0.3, 1.0, 0.2), config, HORIZON, None)
    keep = np.random.default_rng(3).random(sum(q.size for q in quintics)) < 0.3  # rows of one position, some alone
    cands = evaluate_paths(quintics, keep, HORIZON, highway, lane.slope_rad_held, truck)
    assert 20 < cands.size < sum(q.size for q in quintics)
    for i in range(cands.size):
        s, s1, d, d1 = cands.s[0][i], cands.s[1][i], cands.d[0][i], cands.d[1][i]
        on_road = np.clip(s, 0.0, highway.length_m)
        x, y, kappa = highway.plane_frame(on_road, d)
        theta = lane.slope_rad_held(on_road)
        v = path_speed(theta, kappa, s1, d, d1)
        for got, expected in ((cands.x_m[i], x), (cands.y_m[i], y), (cands.slope_rad[i], theta), (cands.v_mps[i], v),
                              (cands.fuel_rate_mlps[i], truck.executed_fuel_rate(v, cands.a_mps2[i], theta))):
            np.testing.assert_array_equal(got, expected)


def test_path_speed_matches_the_motion_of_the_global_points(truck, highway):
    """The analytic path speed equals the numerical speed of the 3-D points, off the reference line too."""
    lane = network.lane_slope_profile(network.network_path("three_lane", "rolling"), "road_1")
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, highway, lambda s: lane.slope_rad(s), "QF-V", config, HORIZON)
    cands = planner.choose(FrenetState(560.0, 15.0, 0.5, 3.5, -0.4, 0.0), cars(config)).candidates
    i = int(np.flatnonzero(np.isclose(cands.d[0][:, -1], -4.0))[3])
    t_fine = np.linspace(0.0, 5.0, 5001)
    s_fine, d_fine = cands.s_poly.evaluate(t_fine)[i], cands.d_poly.evaluate(t_fine)[i]
    x, y, z = highway.frenet_to_global(s_fine, d_fine)
    numeric = np.gradient(np.sqrt(np.diff(x, prepend=x[0]) ** 2 + np.diff(y, prepend=y[0]) ** 2 + np.diff(z, prepend=z[0]) ** 2).cumsum(), t_fine)
    np.testing.assert_allclose(np.interp(cands.t_s, t_fine, numeric)[1:-1], cands.v_mps[i][1:-1], rtol=2e-4)
    assert path_speed(0.0, 0.0, 10.0, 0.0, 0.0) == pytest.approx(10.0)


def test_a_slow_car_ahead_makes_qf_v_change_lane_into_the_free_lane(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    # A 15.56 m/s car 18 m ahead of the truck's centre in its lane; the left lane is free, the right
    # lane has a car alongside.
    traffic = cars(config, (114.25, 0.0, 15.56), (96.0, -4.0, V_D))
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), traffic)
    cands = planner.evaluate(FrenetState(100.0, V_D, 0.0, 0.0), traffic)
    # Staying in lane at about v_d would run into the car: every such candidate is infeasible.
    in_lane = np.isclose(cands.d[0][:, -1], 0.0) & ~cands.is_acc & (cands.s[0][:, -1] - 100.0 >= 90.0)
    assert in_lane.sum() == 12 and not cands.feasible[in_lane].any()
    # QF-V keeps v_d by moving left, far enough to pass the car outside the 5 m radius.
    chosen, i = choice.candidates, choice.index
    assert i is not None and not chosen.is_acc[i] and chosen.d[0][i, -1] >= 4.0
    # The ACC set exists (behind the leader, at its speed) and no feasible candidate comes within 5 m.
    assert cands.is_acc.any() and np.allclose(cands.s[1][cands.is_acc, -1], 15.56)
    assert (cands.clearance_m[cands.feasible] >= 0.0).all()


def test_the_footprint_test_catches_a_truck_that_the_circle_test_lets_overlap_a_car(truck, straight):
    config = FrenetSettings(safety_radius_m=5.0)
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    # Truck front at 100 m (centre 96.25); car centre 5.5 m ahead of the truck's centre, same lane, same speed:
    # the centres are 5.5 m apart (circle test passes) but the bodies (7.5 + 4.5 m long) overlap by 0.5 m.
    choice = planner.choose(FrenetState(100.0, 15.0, 0.0, 0.0), cars(config, (101.75, 0.0, 15.0)))
    cands = choice.candidates
    same_speed = (cands.d[0][:, -1] == 0.0) & np.isclose(cands.s[1][:, -1], 15.0)
    assert same_speed.any()
    assert cands.checks["collision"][same_speed].any()
    assert not cands.checks["footprint"][same_speed].any()


def test_a_vehicle_already_inside_the_radius_only_forbids_getting_closer(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    # A car alongside in the next lane, 4 m to the left of the truck's centre: inside the 5 m radius now.
    traffic = cars(config, (96.25, 4.0, V_D))
    state = FrenetState(100.0, V_D, 0.0, 0.0)
    assert planner.choose(state, traffic).index is not None
    cands = planner.evaluate(state, traffic)  # every candidate checked (choose stops at the cheapest feasible)
    assert cands.feasible.sum() > 10
    centre_x = cands.x_m - 0.5 * truck.sumo.length_m * np.cos(cands.heading_rad)
    centre_y = cands.y_m - 0.5 * truck.sumo.length_m * np.sin(cands.heading_rad)
    distance = np.hypot(centre_x - traffic.s_m[0][None, :], centre_y - traffic.d_m[0][None, :])
    assert distance[0, 0] == pytest.approx(4.0, abs=1e-2)
    assert distance[cands.feasible].min() >= 4.0 - 0.05 - 1e-9
    assert (distance[~cands.checks["collision"]].min(axis=1) < 4.0 - 0.05).all()


def test_lane_keeping_forecast_moves_at_constant_path_speed(highway):
    # Around the tightest curve, 4 m off the reference line: constant path speed, not constant s'.
    forecast = lane_keeping_forecast(("a", "b"), np.array([540.0, 540.0]), np.array([4.0, -4.0]), np.array([15.0, 15.0]),
                                     np.full(2, CAR_LENGTH), np.full(2, CAR_WIDTH), highway, flat, 51, 0.1)
    for row in range(2):
        x, y, _ = highway.frenet_to_global(forecast.s_m[row], forecast.d_m[row])
        travelled = np.hypot(np.diff(x), np.diff(y)).sum()
        assert travelled == pytest.approx(15.0 * 5.0, rel=2e-3)
    assert abs(forecast.s_m[0, -1] - forecast.s_m[1, -1]) > 2.0  # inner and outer lanes differ in s


def test_emato_retimes_along_the_same_path_and_ends_at_the_candidate_end(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, lambda s: 0.03 * np.sin(np.asarray(s) / 80.0), "QF-M", config, HORIZON)
    emato = EmatoFrenet(planner, HOLISTIC)
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    step = emato.retime_choice(choice)
    assert not step.fallback and step.status.startswith("emato")
    trajectory, quintic = step.trajectory, candidate_trajectory(choice.candidates, choice.index)
    # Homotopic: every re-timed point lies on the candidate's path: at the time the candidate
    # passes the re-timed s (s is monotonic), the candidate's d is the re-timed d.
    t_fine = np.linspace(0.0, 5.0, 50001)
    i = choice.index
    s_fine, d_fine = choice.candidates.s_poly.evaluate(t_fine)[i], choice.candidates.d_poly.evaluate(t_fine)[i]
    assert np.all(np.diff(s_fine) > 0)
    np.testing.assert_allclose(np.interp(trajectory.s_m, s_fine, d_fine), trajectory.d_m, atol=1e-6)
    # Same start and end state; the re-timed path speed is the NLP's.
    for name in ("s_m", "d_m", "s_dot_mps", "d_dot_mps"):
        assert getattr(trajectory, name)[0] == pytest.approx(getattr(quintic, name)[0], abs=1e-6)
        assert getattr(trajectory, name)[-1] == pytest.approx(getattr(quintic, name)[-1], abs=5e-3)
    recomputed = path_speed(0.0, 0.0, trajectory.s_dot_mps, trajectory.d_m, trajectory.d_dot_mps)
    np.testing.assert_allclose(recomputed, trajectory.v_mps, atol=2e-3)
    assert step.xi_m > 0.0 and step.solve_ms > 0.0


def test_emato_is_executed_when_its_retimed_motion_passes_the_checks_whatever_the_shift(truck, straight):
    """Decision 15: the re-check of the re-timed motion is the rule; the shift xi is only
    recorded (the old rule 'xi > clearance' rejected this plan)."""
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-M", config, HORIZON)
    emato = EmatoFrenet(planner, HOLISTIC)
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(config, (180.0, 4.0, 16.0)))
    choice.candidates.clearance_m[choice.index] = 0.0  # the chosen candidate just grazes the safety radius
    step = emato.retime_choice(choice)
    assert not step.fallback and step.status.startswith("emato") and step.xi_m > 0.0


def test_emato_executes_the_quintic_when_the_retimed_motion_fails_the_recheck(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-M", config, HORIZON)
    emato = EmatoFrenet(planner, HOLISTIC)
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    retimed = emato.retime_choice(choice).trajectory
    # A car standing where the re-timed motion puts the ego after 3 s (front bumper 3.75 m
    # ahead of the centre of the truck's 7.5 m body).
    blocking = cars(config, (float(retimed.s_m[30]) - 3.75, float(retimed.d_m[30]), 0.0))
    step = emato.retime_choice(replace(choice, traffic=blocking))
    assert step.fallback and "inside the safety distance" in step.status
    np.testing.assert_array_equal(step.trajectory.s_m, choice.candidates.s[0][choice.index])
    # The reference's method (reference.unchecked_retiming: true) executes the re-timed motion all the same.
    unchecked = EmatoFrenet(QuinticFrenetPlanner(truck, straight, flat, "QF-M", config, HORIZON), HOLISTIC, check_retimed=False)
    step = unchecked.retime_choice(replace(choice, traffic=blocking))
    assert not step.fallback and step.status.startswith("emato")
    np.testing.assert_allclose(step.trajectory.s_m, retimed.s_m, atol=1e-6)


def test_with_no_feasible_candidate_the_policy_continues_the_previous_trajectory_while_it_is_safe(truck, straight):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    policy = HighwayPolicy(planner)
    first = policy.plan(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    assert not first.fallback
    # Every new candidate infeasible (checks failed), the road still empty: the previous plan goes on.
    choose = planner.choose

    def nothing_feasible(state, traffic):
        choice = choose(state, traffic)
        for name in choice.candidates.checks:
            choice.candidates.checks[name][:] = False
        return FrenetChoice(choice.candidates, None, choice.traffic, choice.plan_ms)

    planner.choose = nothing_feasible
    second = policy.plan(first.trajectory.state(1), cars(config))
    assert second.fallback and "no feasible candidate" in second.status and "previous trajectory" in second.status
    np.testing.assert_allclose(second.trajectory.s_m, first.trajectory.s_m[1:])


def test_a_previous_trajectory_that_now_runs_into_traffic_gives_way_to_the_least_infeasible_candidate(truck, straight):
    config = FrenetSettings()
    policy = HighwayPolicy(QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON))
    first = policy.plan(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    # Boxed in: slow cars 6 m ahead of the truck's centre in every reachable lateral position.
    boxed = cars(config, *[(102.0 + 6.0, d, 5.0) for d in (-4.0, -2.0, 0.0, 2.0, 4.0)])
    second = policy.plan(first.trajectory.state(1), boxed)
    assert second.fallback and "no feasible candidate" in second.status and "least infeasible" in second.status
    choice = policy.planner.choose(first.trajectory.state(1), boxed)
    cands = choice.candidates
    assert cands.size == choice.generated  # none feasible: every candidate was evaluated, for the ranking
    drivable = cands.checks["jerk"] & cands.checks["curvature"] & cands.checks["bounds"]
    best = np.flatnonzero(drivable & cands.checks["footprint"]) if (drivable & cands.checks["footprint"]).any() else np.flatnonzero(drivable)
    chosen = int(np.flatnonzero(np.all(cands.s[0] == second.trajectory.s_m, axis=1))[0])
    assert chosen in best and cands.clearance_m[chosen] == cands.clearance_m[best].max()


@pytest.mark.parametrize("weights", ["holistic", "png"])
@pytest.mark.parametrize("cost", ["QF-V", "QF-E"])
@pytest.mark.parametrize("vehicle", ["truck", "sedan"])
def test_emato_f_plans_never_worse_than_its_candidate(straight, vehicle: str, weights: str, cost: str):
    """The candidate is (to its discretisation) a feasible point of EMATO's problem, same
    start and end: EMATO's objective is never above the candidate's in the NLP's own terms,
    and with the fuel-dominated weights (png) neither is its planned fuel."""
    config = FrenetSettings()
    model = vehicles.load(vehicle)
    planner = QuinticFrenetPlanner(model, straight, flat, cost, config, HORIZON)
    emato = EmatoFrenet(planner, PRESETS[weights])
    for v0, a0, car_ahead_m in ((V_D, 0.0, 25.0), (15.0, 0.5, 25.0), (17.0, -0.5, 40.0), (12.0, 1.0, 60.0)):
        choice = planner.choose(FrenetState(100.0, v0, a0, 0.0), cars(config, (100.0 + car_ahead_m, 0.0, 14.0)))
        step = emato.retime_choice(choice)
        assert not step.fallback
        cands, i = choice.candidates, choice.index
        origin = float(cands.s[0][i, 0])
        inst = NlpInstance(start=EgoState(origin, float(cands.v_mps[i, 0]), float(cands.a_mps2[i, 0])), slope_rad=cands.slope_rad[i],
                           weights=PRESETS[weights], end_s_m=origin + float(cands.l_m[i, -1]), end_v_mps=float(cands.v_mps[i, -1]),
                           end_a_mps2=float(cands.a_mps2[i, -1]))
        plan = emato.nlp.to_plan(emato.nlp.last_outcome, 0.0, "sqp")
        candidate = plan_from_motion(model, 0.1, origin + cands.l_m[i], cands.v_mps[i], cands.a_mps2[i],
                                     np.append(np.diff(cands.a_mps2[i]) / 0.1, 0.0), cands.slope_rad[i])
        assert emato.nlp.objective_of(inst, plan) <= emato.nlp.objective_of(inst, candidate) + 1e-9
        if weights == "png":
            assert planned_fuel_ml(model, plan) <= planned_fuel_ml(model, candidate) + 1e-9


def test_a_candidates_clearance_depends_on_its_own_motion_only(truck, straight):
    """With a car already inside the safety radius (the "no closer than now" rule) each
    candidate is judged from its own start: the margins of a batch are those of each alone."""
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, straight, flat, "QF-V", config, HORIZON)
    traffic = cars(config, (97.0, 3.0, V_D))  # beside the truck's centre (s = 96.25 m), about 3.1 m away: inside 5 m
    cands = planner.evaluate(FrenetState(100.0, V_D, 0.0, 0.0), traffic)
    rows = slice(0, 40)
    batch, _ = clearance_to_traffic(cands.x_m[rows], cands.y_m[rows], cands.heading_rad[rows], cands.s[0][rows], cands.d[0][rows],
                                    traffic, truck.sumo.length_m, truck.sumo.width_m, config)
    alone = [clearance_to_traffic(cands.x_m[i:i + 1], cands.y_m[i:i + 1], cands.heading_rad[i:i + 1], cands.s[0][i:i + 1],
                                  cands.d[0][i:i + 1], traffic, truck.sumo.length_m, truck.sumo.width_m, config)[0][0]
             for i in range(40)]
    np.testing.assert_array_equal(batch, alone)
    assert (batch <= 0.05 + 1e-9).all() and np.ptp(batch) > 0  # no closer than each one's own present (tolerance 5 cm)


# -- the reference: switches (FrenetReference): each changes what it claims to, all off changes nothing --

CRUISE_MPS = 19.44  # 70 km/h


def cruise_rate(vehicle, v: float) -> float:
    """The raw rate of steady flat cruise at ``v`` [mL/s]."""
    a_t, _, _ = vehicle.traction_brake(v, 0.0, 0.0)
    return float(vehicle.fuel_rate(v, a_t))


@pytest.mark.parametrize(("name", "change"), [("sedan", 0.0604), ("truck", -0.0099)])
def test_fuel_o4_v2_changes_the_cruise_rate_at_70_kmh_as_method_1_4_says(request, name: str, change: float):
    vehicle = request.getfixturevalue(name)
    typo = FrenetReference(fuel_o4_v2=True).fuel_vehicle(vehicle)
    o4 = vehicle.fuel.o[4]
    v = np.linspace(0.0, 27.0, 28)
    a_t = np.linspace(0.0, 3.0, 28)
    # Exactly the term o4 (v^2 - v^4) added, whatever the traction; nothing else of the vehicle changes.
    np.testing.assert_allclose(typo.fuel_rate(v, a_t) - vehicle.fuel_rate(v, a_t), o4 * (v**2 - v**4), rtol=1e-9, atol=1e-12)
    assert cruise_rate(typo, CRUISE_MPS) - cruise_rate(vehicle, CRUISE_MPS) == pytest.approx(change, abs=5e-5)
    assert typo.model_dump(exclude={"fuel"}) == vehicle.model_dump(exclude={"fuel"})
    assert (typo.fuel.c, typo.fuel.idle_mlps, typo.fuel.braking) == (vehicle.fuel.c, vehicle.fuel.idle_mlps, vehicle.fuel.braking)


def test_all_switches_off_leave_the_vehicle_and_the_settings_as_they_are(truck):
    off = FrenetReference()
    settings = FrenetSettings()
    assert off.fuel_vehicle(truck) is truck
    assert off.candidate_settings(settings) is settings


def test_fuel_accounting_drops_the_idle_clamp_only(sedan):
    unclamped = FrenetReference(fuel_accounting=True).fuel_vehicle(sedan)
    # Sedan coasting (a_t = 0: decelerating at the resistance): the polynomial is below the 0.052 idle
    # rate above 22.04 m/s and negative above 24.70 m/s (METHOD 1.3).
    v = np.array([10.0, 22.5, 24.0, 26.0])
    coast = -sedan.resistance(v, 0.0)
    raw = sedan.fuel_rate(v, 0.0)
    assert raw[1] < sedan.fuel.idle_mlps and raw[3] < 0.0 < raw[2]
    np.testing.assert_allclose(sedan.executed_fuel_rate(v, coast, 0.0), np.maximum(raw, 0.052))
    np.testing.assert_allclose(unclamped.executed_fuel_rate(v, coast, 0.0), np.maximum(raw, 0.0))
    assert unclamped.fuel.o == sedan.fuel.o


def test_fuel_accounting_sums_every_candidate_sample(truck):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-E", config, HORIZON)
    cands = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(config)).candidates
    ours = dict(cands.costs)
    score(cands, config, HORIZON.dt_s, every_sample=True)
    extra = cands.fuel_rate_mlps[:, -1] * HORIZON.dt_s / (cands.s[0][:, -1] - cands.s[0][:, 0])
    np.testing.assert_allclose(cands.costs["QF-E"] - ours["QF-E"], extra, rtol=1e-9)
    np.testing.assert_allclose(cands.costs["QF-M"] - ours["QF-M"], 100.0 * extra, rtol=1e-9)
    np.testing.assert_array_equal(cands.costs["QF-V"], ours["QF-V"])


def test_candidate_grid_is_the_references_and_changes_nothing_else():
    settings = FrenetSettings(look_ahead_m=80.0)
    grid = FrenetReference(candidate_grid=True).candidate_settings(settings)
    assert grid.lateral_offsets_m == REFERENCE_LATERAL_OFFSETS_M == tuple(np.arange(-5.0, 5.0, 1.0))
    assert grid.acc_min_gap_m is None
    assert grid == replace(settings, lateral_offsets_m=REFERENCE_LATERAL_OFFSETS_M, acc_min_gap_m=None)


def test_circle_only_keeps_the_radius_from_a_vehicle_already_inside_it_and_drops_footprint_and_bounds(truck):
    config = FrenetSettings()
    ours = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-V", config, HORIZON)
    circle = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-V", config, HORIZON, FrenetReference(circle_only=True))
    state = FrenetState(100.0, V_D, 0.0, 0.0)
    # A car alongside, 4 m left of the truck's centre: inside the 5 m radius now.
    alongside = cars(config, (96.25, 4.0, V_D))
    mine, theirs = ours.evaluate(state, alongside), circle.evaluate(state, alongside)  # every candidate, both ways
    # The same motions; the circle's margin is taken from 5 m instead of the present ~4 m less 0.05 m.
    np.testing.assert_array_equal(theirs.s[0], mine.s[0])
    assert (theirs.clearance_m <= mine.clearance_m - 1.0).all() and (theirs.clearance_m < 0.0).all()
    assert mine.checks["collision"].sum() > 10 and not theirs.checks["collision"].any()
    # Same speed, same lane, 5.5 m between centres: the footprint test fails, circle-only does not look.
    overlapping = cars(config, (101.75, 0.0, 15.0))
    slow = FrenetState(100.0, 15.0, 0.0, 0.0)
    mine, theirs = ours.evaluate(slow, overlapping), circle.evaluate(slow, overlapping)
    assert not mine.checks["footprint"].all() and theirs.checks["footprint"].all()
    np.testing.assert_array_equal(theirs.checks["bounds"], theirs.s[1].min(axis=1) >= 0.0)
    for name in ("jerk", "jerk_sum", "curvature"):
        np.testing.assert_array_equal(theirs.checks[name], mine.checks[name])
    margin, footprint = clearance_to_traffic(theirs.x_m, theirs.y_m, theirs.heading_rad, theirs.s[0], theirs.d[0], overlapping,
                                             truck.sumo.length_m, truck.sumo.width_m, config, circle_only=True)
    np.testing.assert_array_equal(margin, theirs.clearance_m)
    assert footprint.all()


def test_unchecked_retiming_executes_the_retimed_motion_the_check_rejects(truck):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-M", config, HORIZON)
    checked, unchecked = EmatoFrenet(planner, PRESETS["holistic"]), EmatoFrenet(planner, PRESETS["holistic"], check_retimed=False)
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    retimed = checked.retime_choice(choice)
    blocking = cars(config, (float(retimed.trajectory.s_m[30]) - 3.75, float(retimed.trajectory.d_m[30]), 0.0))
    rejected, executed = checked.retime_choice(replace(choice, traffic=blocking)), unchecked.retime_choice(replace(choice, traffic=blocking))
    assert rejected.fallback and not executed.fallback and executed.status.endswith("(unchecked)")
    np.testing.assert_allclose(executed.trajectory.s_m, retimed.trajectory.s_m, atol=1e-9)
    assert executed.xi_m == pytest.approx(retimed.xi_m)


def test_replay_last_quintic_replays_the_candidate_not_the_retimed_plan_one_sample_further_each_step(truck):
    config = FrenetSettings()
    planner = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-M", config, HORIZON)
    policy = HighwayPolicy(planner, EmatoFrenet(planner, PRESETS["holistic"]), replay_last_quintic=True)
    first = policy.plan(FrenetState(100.0, V_D, 0.0, 0.0), cars(config))
    assert not first.fallback and first.status.startswith("emato")
    quintic = policy.last_quintic
    assert not np.allclose(quintic.s_m, first.trajectory.s_m)
    choose = planner.choose

    def nothing_feasible(state, traffic):
        choice = choose(state, traffic)
        return FrenetChoice(choice.candidates, None, choice.traffic, choice.plan_ms)

    planner.choose = nothing_feasible
    state = first.trajectory.state(1)
    for k in (1, 2, 3):
        step = policy.plan(state, cars(config))
        assert step.fallback and "replayed quintic" in step.status
        np.testing.assert_array_equal(step.trajectory.s_m, quintic.s_m[k:])  # its sample 1 is the quintic's sample k + 1
        state = step.trajectory.state(1)
    policy.infeasible_steps = HORIZON.n - 2  # the quintic is used up (the reference stopped): the project's fallback
    assert "previous trajectory" in policy.plan(state, cars(config)).status


# -- the reference's chord coordinate (reference.chord_coordinate): the planners' s is the spline parameter t --


@pytest.fixture(scope="module")
def flat_highway():
    return network.road_geometry("three_lane", road.named("flat"))


def test_chord_coordinate_off_keeps_the_road_and_slope_on_switches_to_the_chord_road(flat_highway):
    road_, slope = FrenetReference().coordinate(flat_highway, flat)
    assert road_ is flat_highway and slope is flat
    chord, chord_slope = FrenetReference(chord_coordinate=True).coordinate(flat_highway, lambda s: 1e-3 * np.asarray(s))
    assert isinstance(chord, geometry.ChordRoad) and chord.line is flat_highway.line
    np.testing.assert_allclose(chord_slope(np.array([100.0, 500.0])), 1e-3 * chord.road_m(np.array([100.0, 500.0])))


def test_in_the_chord_coordinate_the_path_speed_factor_is_dh_dt_times_the_roads(flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    line = flat_highway.line
    t = np.array([100.0, 500.0, 583.0, 1500.0, 2300.0])
    dh_dt = np.hypot(line.spline_x(t, 1), line.spline_y(t, 1))
    for d in (-4.0, 0.0, 4.0):
        np.testing.assert_allclose(lane_speed_factor(chord, flat, t, np.full(t.shape, d)),
                                   dh_dt * lane_speed_factor(flat_highway, flat, chord.road_m(t), np.full(t.shape, d)), rtol=1e-9)
    np.testing.assert_allclose(lane_speed_factor(chord, flat, t, np.zeros(t.shape)), dh_dt, rtol=1e-9)  # on the reference line


def test_chord_candidates_keep_the_desired_speed_in_units_of_t_and_move_at_dh_dt_times_it(truck, flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    planner = QuinticFrenetPlanner(truck, chord, flat, "QF-V", FrenetSettings(), HORIZON, FrenetReference(chord_coordinate=True))
    choice = planner.choose(FrenetState(100.0, V_D, 0.0, 0.0), cars(FrenetSettings()).head(HORIZON.n))
    cands, i = choice.candidates, choice.index
    # The speed-keeping set ends at v_d along t, and QF-V keeps s' near v_d along t: 1.381 x 19.44 = 26.9 m/s of road at t = 100,
    # and as the road's metres per unit of t fall, so does the path speed.
    assert not cands.is_acc.any() and np.all(cands.s[1][:, -1] == pytest.approx(V_D))
    assert np.abs(cands.s[1][i] - V_D).max() < 1.0
    assert cands.v_mps[i, 0] == pytest.approx(26.86, abs=0.01) and cands.v_mps[i, -1] < 25.0
    # Every candidate's path speed is the road's path speed at s(t) with s' scaled by dh/dt.
    s_road = chord.road_m(cands.s[0])
    _, _, kappa = flat_highway.plane_frame(s_road, cands.d[0])
    np.testing.assert_allclose(cands.v_mps, path_speed(0.0, kappa, chord.stretch(cands.s[0]) * cands.s[1], cands.d[0], cands.d[1]), rtol=1e-9)


def test_constant_rate_forecast_keeps_each_vehicles_rate_along_t(flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    t0, d = np.array([120.0, 480.0, 1500.0]), np.array([-4.0, 0.0, 4.0])
    rate = 56.0 / 3.6
    v = rate * lane_speed_factor(chord, flat, t0, d)  # the path speeds SUMO reports for vehicles keeping the rate
    ids, ones = ("a", "b", "c"), np.ones(3)
    forecast = lane_keeping_forecast(ids, t0, d, v, 4.5 * ones, 2.0 * ones, chord, flat, HORIZON.n, HORIZON.dt_s, constant_rate=True)
    np.testing.assert_allclose(forecast.s_m, t0[:, None] + rate * HORIZON.times_s[None, :], rtol=1e-12)
    np.testing.assert_allclose(forecast.v_mps, rate, rtol=1e-12)
    # Without constant_rate the same speeds are kept as path speeds: the vehicle at t = 480 (0.68 m per unit) gains on t.
    kept = lane_keeping_forecast(ids, t0, d, v, 4.5 * ones, 2.0 * ones, chord, flat, HORIZON.n, HORIZON.dt_s)
    assert abs(kept.s_m[1, -1] - forecast.s_m[1, -1]) > 0.5


# -- the reference's plane-point kinematics (reference.plane_point_kinematics, decision 26 undone) --

PLANE_POINTS = FrenetReference(chord_coordinate=True, plane_point_kinematics=True)


def test_plane_point_kinematics_are_forward_differences_of_the_references_points_and_leave_the_motion(truck, flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    state, traffic = FrenetState(100.0, V_D, 0.0, 0.0), cars(FrenetSettings()).head(HORIZON.n)
    ours = QuinticFrenetPlanner(truck, chord, flat, "QF-E", FrenetSettings(), HORIZON, FrenetReference(chord_coordinate=True)).evaluate(state, traffic)
    theirs = QuinticFrenetPlanner(truck, chord, flat, "QF-E", FrenetSettings(), HORIZON, PLANE_POINTS).evaluate(state, traffic)
    assert ours.plane is None
    for name in ("x_m", "y_m", "heading_rad", "v_mps", "a_mps2", "l_m"):  # the motion executed is the candidates' own
        np.testing.assert_array_equal(getattr(theirs, name), getattr(ours, name))
    # v = |dP| / dt of the reference's points (the last repeated), a its forward differences, l = [0, cumsum(dl)[:-1]].
    x, y = geometry.reference_points(chord.line, theirs.s[0], theirs.d[0])
    dl = np.hypot(np.diff(x), np.diff(y))
    plane = theirs.plane
    np.testing.assert_allclose(plane.v_mps[:, :-1], dl / HORIZON.dt_s, rtol=1e-12)
    np.testing.assert_array_equal(plane.v_mps[:, -1], plane.v_mps[:, -2])
    np.testing.assert_allclose(plane.a_mps2[:, :-1], np.diff(plane.v_mps) / HORIZON.dt_s, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(plane.l_m[:, 1:], np.cumsum(dl, axis=1), rtol=1e-12)
    # Where a unit of t is 1.381 m the points jump by up to 0.038 m at every table sample: against the same differences
    # of the motion's own points the speed swings by up to 2 x 0.038 / 0.1 m/s, the acceleration by m/s^2; the jumps
    # telescope, so the length stays within 2 x 0.038 m of the motion's polyline.
    motion_dl = np.hypot(np.diff(theirs.x_m), np.diff(theirs.y_m))
    swing = np.abs(plane.v_mps[:, :-1] - motion_dl / HORIZON.dt_s).max()
    assert 0.3 < swing < 2 * 0.0381 / HORIZON.dt_s + 0.01 and np.abs(plane.a_mps2 - theirs.a_mps2).max() > 4.0
    assert np.abs(plane.l_m[:, -1] - motion_dl.sum(axis=1)).max() < 2 * 0.0381 + 1e-3
    # The fuel rate (so the costs) is the model's on the plane-point speed and acceleration.
    np.testing.assert_allclose(theirs.fuel_rate_mlps, truck.executed_fuel_rate(plane.v_mps, plane.a_mps2, 0.0), rtol=1e-12)
    cheapest = int(np.argmin(ours.costs["QF-E"]))  # the least fuel per unit of t: the jumps' positive accelerations cost fuel
    assert theirs.costs["QF-E"][cheapest] > 1.2 * ours.costs["QF-E"][cheapest]
    np.testing.assert_array_equal(theirs.costs["QF-V"], ours.costs["QF-V"])


def test_plane_point_kinematics_charge_the_first_rate_and_start_and_end_emato_at_the_plane_points(truck, flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    state, traffic = FrenetState(100.0, V_D, 0.0, 0.0), cars(FrenetSettings()).head(HORIZON.n)
    planner = QuinticFrenetPlanner(truck, chord, flat, "QF-V", FrenetSettings(), HORIZON, PLANE_POINTS)
    choice = planner.choose(state, traffic)
    cands, i = choice.candidates, choice.index
    qf = HighwayPolicy(planner).plan(state, traffic)
    # QF: the step is charged f_r[0] of the chosen candidate, whose motion (the path speed) is executed.
    assert qf.reference_fuel_rate_mlps == cands.fuel_rate_mlps[i, 0] != pytest.approx(cands.fuel_rate_mlps[i, 1], rel=0.01)
    np.testing.assert_array_equal(qf.trajectory.v_mps, cands.v_mps[i])
    # EMATO-F: the NLP starts and ends at the candidate's plane-point speed and acceleration, on its plane-point length,
    # and the step is charged the rate of its first speed and acceleration (fu[0]).
    step = HighwayPolicy(planner, EmatoFrenet(planner, HOLISTIC, check_retimed=False)).plan(state, traffic)
    v, a, _ = (values[i] for values in cands.planned)
    assert not step.fallback and step.status.startswith("emato")
    retimed = step.trajectory
    assert (retimed.v_mps[0], retimed.a_mps2[0]) == pytest.approx((v[0], a[0]), abs=1e-6)
    assert (retimed.v_mps[-1], retimed.a_mps2[-1]) == pytest.approx((v[-1], a[-1]), abs=1e-4)
    assert abs(v[0] - cands.v_mps[i, 0]) > 1e-3 and a[-1] == 0.0  # the plane points' own, not the motion's
    np.testing.assert_allclose(retimed.s_m[-1], cands.s[0][i, -1], atol=1e-3)  # the whole plane-point length, to the candidate's end
    assert step.reference_fuel_rate_mlps == pytest.approx(float(truck.executed_fuel_rate(v[0], a[0], 0.0)), rel=1e-6)
    # Off: nothing charged.
    off = QuinticFrenetPlanner(truck, chord, flat, "QF-V", FrenetSettings(), HORIZON, FrenetReference(chord_coordinate=True))
    assert np.isnan(HighwayPolicy(off).plan(state, traffic).reference_fuel_rate_mlps)


def test_interpolated_retiming_differences_the_interpolated_positions_and_keeps_the_nlps_speed(truck):
    config, state = FrenetSettings(), FrenetState(100.0, V_D, 0.0, 0.0)
    exact = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-M", config, HORIZON)
    theirs = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-M", config, HORIZON, FrenetReference(interpolated_retiming=True))
    choice = exact.choose(state, cars(config))
    cands, i, t = choice.candidates, choice.index, HORIZON.times_s
    # A re-timing that reaches each point 10 % later: L(t) = l_c(0.9 t).
    length = np.interp(0.9 * t, t, cands.l_m[i])
    speed, accel = 0.9 * np.interp(0.9 * t, t, cands.v_mps[i]), 0.81 * np.interp(0.9 * t, t, cands.a_mps2[i])
    a, b = retime(choice, i, length, speed, accel, exact), retime(choice, i, length, speed, accel, theirs)
    np.testing.assert_array_equal(b.v_mps, a.v_mps)  # the commanded path speed is V either way
    np.testing.assert_allclose(a.s_m, cands.s_poly.states(0.9 * t)[0][i], atol=1e-6)  # exact: the candidate at tau = 0.9 t
    np.testing.assert_allclose(b.s_m, np.interp(length, cands.l_m[i], cands.s[0][i]), rtol=1e-15)  # linear in l
    np.testing.assert_allclose(b.s_dot_mps, np.gradient(b.s_m, HORIZON.dt_s), rtol=1e-12)
    np.testing.assert_allclose(b.s_ddot_mps2, np.gradient(b.s_dot_mps, HORIZON.dt_s), rtol=1e-12)
    # Linear interpolation between samples 0.1 s apart moves the positions by millimetres, the central differences the
    # rates by centimetres per second and the accelerations by more (most at the one-sided ends).
    assert np.abs(b.s_m - a.s_m).max() < 0.01 and np.abs(b.s_dot_mps - a.s_dot_mps)[1:-1].max() < 0.05
    assert np.abs(b.s_ddot_mps2 - a.s_ddot_mps2).max() > 1e-3


def test_unchecked_solves_execute_ipopts_failed_iterate_and_charge_its_first_rate(truck, flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    state, traffic = FrenetState(100.0, V_D, 0.0, 0.0), cars(FrenetSettings()).head(HORIZON.n)
    planner = QuinticFrenetPlanner(truck, chord, flat, "QF-V", FrenetSettings(), HORIZON, PLANE_POINTS)
    one_iteration = SolverSettings(ipopt_max_iter=1)  # the first (cold) solve is IPOPT's: it stops after one iteration
    executing = EmatoFrenet(planner, HOLISTIC, one_iteration, check_retimed=False, execute_failed=True)
    step = HighwayPolicy(planner, executing).plan(state, traffic)
    outcome = executing.nlp.last_outcome
    assert not outcome.success and outcome.status == "Maximum_Iterations_Exceeded" and outcome.iterations == 1
    iterate = executing.nlp.to_plan(outcome, 0.0, "ipopt")
    assert not step.fallback and step.status.startswith("emato: ipopt failed iterate: Maximum_Iterations_Exceeded")
    np.testing.assert_array_equal(step.trajectory.v_mps, iterate.v_mps)  # the iterate is re-timed and executed
    np.testing.assert_array_equal(step.trajectory.a_mps2, iterate.a_mps2)
    assert step.reference_fuel_rate_mlps == pytest.approx(float(truck.executed_fuel_rate(iterate.v_mps[0], iterate.a_mps2[0], 0.0)), rel=1e-12)
    # Off: the same failure drives the quintic, charged the candidate's first rate.
    checking = EmatoFrenet(planner, HOLISTIC, one_iteration, check_retimed=False)
    fallback = HighwayPolicy(planner, checking).plan(state, traffic)
    choice = planner.choose(state, traffic)
    assert fallback.fallback and fallback.status == "quintic: EMATO failed (Maximum_Iterations_Exceeded)"
    np.testing.assert_array_equal(fallback.trajectory.v_mps, candidate_trajectory(choice.candidates, choice.index).v_mps)
    assert fallback.reference_fuel_rate_mlps == choice.candidates.fuel_rate_mlps[choice.index, 0]
    # A non-finite iterate (a solver error) keeps the fallback; a success is no failed iterate.
    nan = replace(outcome, x=np.full(outcome.x.size, np.nan))
    assert executing.nlp.failed_iterate(nan, 0.0) is None and executing.nlp.failed_iterate(replace(outcome, success=True), 0.0) is None
    assert executing.nlp.check_reach is False and checking.nlp.check_reach is True


def test_point_vehicles_test_from_the_front_bumpers_and_find_the_leader_between_them(truck, straight):
    config = FrenetSettings()
    bodies = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-V", config, HORIZON, FrenetReference(circle_only=True))
    points = QuinticFrenetPlanner(truck, STRAIGHT, flat, "QF-V", config, HORIZON, FrenetReference(circle_only=True, point_vehicles=True))
    assert bodies.ego_length_m == truck.sumo.length_m == 7.5 and points.ego_length_m == 0.0
    state = FrenetState(100.0, V_D, 0.0, 0.0)
    # A car 4 m ahead, same lane and speed: as a point (the forecast holds its front bumper) it is 4 m from the
    # truck's front bumper, inside the 5 m circle; as bodies the truck's centre lies 3.75 m further back.
    ahead = cars(config, (104.0, 0.0, V_D))
    mine, theirs = bodies.evaluate(state, ahead), points.evaluate(state, ahead)
    # The leader test (more than 5 m ahead): 4 m between the points, 7.75 m between the bodies' reference points;
    # so only the bodies' planner adds ACC candidates behind it.
    assert leading_vehicle(state, ahead, points.ego_length_m) is None
    assert leading_vehicle(state, ahead, bodies.ego_length_m).ids == ("car0",)
    assert not theirs.is_acc.any() and mine.is_acc.sum() == mine.size - theirs.size > 0
    np.testing.assert_array_equal(theirs.s[0], mine.s[0][~mine.is_acc])
    plane = np.hypot(theirs.x_m[:, None, :] - ahead.x_m[None], theirs.y_m[:, None, :] - ahead.y_m[None]).min(axis=2)
    np.testing.assert_allclose(theirs.clearance_m, plane.min(axis=1) - config.safety_radius_m, rtol=0, atol=1e-12)
    assert (theirs.clearance_m[theirs.d[0][:, -1] == 0.0] < 0.0).all() and (mine.clearance_m[mine.d[0][:, -1] == 0.0] > 0.0).any()


def test_point_vehicles_need_the_circle_only_test() -> None:
    with pytest.raises(InputError, match="needs reference.circle_only: true") as error:
        scenario.load_mapping({"kind": "frenet", "reference": {"point_vehicles": True}})
    assert "reference.point_vehicles" in str(error.value)
    run = scenario.load_mapping({"kind": "frenet", "reference": {"point_vehicles": True, "circle_only": True}}).runs[0]
    assert run.scenario.reference.point_vehicles


def test_ipopt_solves_start_the_references_ipopt_from_the_candidate_and_keep_no_warm_start(truck, flat_highway):
    chord = geometry.ChordRoad.of(flat_highway)
    state, traffic = FrenetState(100.0, V_D, 0.0, 0.0), cars(FrenetSettings()).head(HORIZON.n)
    planner = QuinticFrenetPlanner(truck, chord, flat, "QF-V", FrenetSettings(), HORIZON, PLANE_POINTS)
    capped = SolverSettings(ipopt_max_iter=1)  # our IPOPT's cap, which the reference's options do not read
    reference = EmatoFrenet(planner, HOLISTIC, capped, check_retimed=False, solve_from_candidate=True)
    ours = EmatoFrenet(planner, HOLISTIC, SolverSettings(), check_retimed=False)
    choice = planner.choose(state, traffic)
    theirs, mine = HighwayPolicy(planner, reference).plan(state, traffic), HighwayPolicy(planner, ours).plan(state, traffic)
    outcome = reference.nlp.last_outcome
    assert theirs.status.startswith("emato: ipopt_defaults: Solve_Succeeded") and outcome.iterations > 1
    assert reference.nlp.warm_start is None  # every solve starts from its candidate
    np.testing.assert_allclose(theirs.trajectory.v_mps, mine.trajectory.v_mps, rtol=0, atol=1e-5)  # the same optimum
    # The guess is the candidate's planned motion (plane-point speed and acceleration) along its path length.
    guess = reference._candidate_motion(choice, float(choice.candidates.s[0][choice.index, 0]))
    v, a, length = (values[choice.index] for values in choice.candidates.planned)
    np.testing.assert_array_equal(guess.v_mps, v)
    np.testing.assert_array_equal(guess.s_m, choice.candidates.s[0][choice.index, 0] + length)
    np.testing.assert_allclose(guess.jerk_mps3[:-1], np.diff(a) / HORIZON.dt_s, rtol=1e-12)
