"""The EMATO NLP: optimum vs IPOPT, bounds, dynamics, warm starts, fallbacks (no SUMO)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from emato_sumo.planning.acc import EmatoAcc, QuinticAcc
from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import (
    SafeFollowing,
    bounded_rollout,
    execute_first_step,
    limit_violation,
    plan_from_motion,
    shifted,
)
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import NlpInstance, NlpSolver, Variant, nlp_problem
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS
from emato_sumo.world import road
from emato_sumo.world.vehicles import transition

DT = 0.1
N = 50
HORIZON = Horizon(N, DT)
WEIGHTS = PRESETS["acc_2024"]
SLOPE = road.named("rolling").slope_rad


def leader_at(step: int) -> tuple[float, float, float]:
    """A leader cruising at 15 m/s with a gentle speed wave (s, v, a)."""
    t = step * DT
    w = 2 * np.pi / 20
    return 100.0 + 15.0 * t + 2.0 / w * (1 - np.cos(w * t)), 15.0 + 2.0 * np.sin(w * t), 2.0 * w * np.cos(w * t)


def acc_instance(planner: EmatoAcc, ego: EgoState, step: int) -> NlpInstance:
    leader = constant_acceleration_prediction(*leader_at(step), planner.horizon.n + 1, DT)
    return planner.instance(ego, leader, SLOPE)


def run_loop(planner, vehicle, steps: int):
    """Closed loop behind the leader; yields (ego, leader prediction, plan) per step."""
    ego, a_prev = EgoState(48.0, 15.0, 0.0), 0.0
    for step in range(steps):
        leader = constant_acceleration_prediction(*leader_at(step), N + 1, DT)
        plan = planner.plan(ego, leader, SLOPE)
        yield ego, leader, plan
        ego, a_prev = execute_first_step(ego, plan, a_prev, vehicle.limits.jerk_max_mps3, DT)


def assert_dynamics_exact(plan, tol: float = 1e-8) -> None:
    s, v, a, j = plan.s_m, plan.v_mps, plan.a_mps2, plan.jerk_mps3
    np.testing.assert_allclose(s[1:], s[:-1] + v[:-1] * DT + 0.5 * a[:-1] * DT**2, atol=tol)
    np.testing.assert_allclose(v[1:], v[:-1] + a[:-1] * DT, atol=tol)
    np.testing.assert_allclose(a[1:], a[:-1] + j[:-1] * DT, atol=tol)


@pytest.mark.parametrize("algorithm", ["EMATO-B", "EMATO-R", "EMATO-V"])
def test_acc_plans_match_ipopt_respect_bounds_and_integrate_exactly(truck, algorithm: str) -> None:
    planner = EmatoAcc(truck, Variant(algorithm), AccSettings(), WEIGHTS, HORIZON)
    nlp = planner.emato.nlp
    gaps, compared = [], 0
    ego, a_prev = EgoState(48.0, 15.0, 0.0), 0.0
    for step in range(40):
        leader = constant_acceleration_prediction(*leader_at(step), N + 1, DT)
        inst = planner.instance(ego, leader, SLOPE)
        warm = nlp.warm_start
        plan = planner.plan(ego, leader, SLOPE)
        assert limit_violation(plan, truck.limits) <= 1e-6
        if not plan.fallback:
            assert_dynamics_exact(plan)
            if warm is not None and step % 10 == 5:
                reference = nlp.solve_reference(inst, warm)
                assert reference.success
                gaps.append(abs(nlp.last_outcome.objective - reference.objective) / abs(reference.objective))
                assert nlp.last_outcome.active_bounds(1e-5) == reference.active_bounds(1e-5)
                compared += 1
        ego, a_prev = execute_first_step(ego, plan, a_prev, truck.limits.jerk_max_mps3, DT)
    assert compared >= 3 and max(gaps) < 1e-6


def test_the_gap_band_holds_once_open(truck) -> None:
    planner = EmatoAcc(truck, Variant("EMATO-R"), AccSettings(), WEIGHTS, HORIZON)
    for _ego, leader, plan in run_loop(planner, truck, 60):
        gap = leader.s_m[: plan.n] - plan.s_m
        assert gap.min() >= 30.0 - 1e-6 and gap.max() <= 230.0 + 1e-6
        assert np.max(plan.gap_slack_m) <= 1e-6


def test_a_gap_below_the_minimum_is_opened_gently(truck) -> None:
    """The HWFET start, 14.25 m behind the leader: the plan's gap floor is the gentle opening
    (relative deceleration 0.5 m/s^2 reached at 2.5 m/s^3), which the plan meets without
    slack; with the plain d_min floor the exact penalty brakes at the bound (-3 m/s^2)."""
    ego = EgoState(100.0 - 14.25, 15.0, 0.0)
    leader = constant_acceleration_prediction(100.0, 15.0, 0.0, N + 1, DT)
    planner = EmatoAcc(truck, Variant("EMATO-R"), AccSettings(), WEIGHTS, HORIZON)
    inst = planner.instance(ego, leader, SLOPE)
    floor = inst.gap_min_m - (inst.leader_s_m - leader.s_m[:N])  # the floor enters as leader positions moved ahead
    assert floor[0] == pytest.approx(14.25) and np.all(np.diff(floor) >= -1e-12) and floor.max() <= 30.0
    plan = planner.plan(ego, leader, SLOPE)
    assert not plan.fallback and np.max(plan.gap_slack_m) <= 1e-6
    gap = leader.s_m[:N] - plan.s_m
    assert np.all(gap >= floor - 1e-6) and gap[-1] > gap[0] + 8.0
    assert plan.a_mps2.min() > -1.5  # the objective shapes the opening above the floor
    plain = EmatoAcc(truck, Variant("EMATO-R"), AccSettings(opening_decel_mps2=None), WEIGHTS, HORIZON).plan(ego, leader, SLOPE)
    assert not plain.fallback and plain.gap_slack_m[0] == pytest.approx(30.0 - 14.25, abs=1e-6)  # the gap now is what it is
    assert plain.a_mps2.min() == pytest.approx(truck.limits.a_mps2[0], abs=1e-6)  # an emergency stop


def test_the_gap_floor_is_met_exactly_by_the_gentle_opening() -> None:
    """The floor is the gap of the opening motion itself (the plans' transition), so it is
    feasible at the opening's jerk; at or above d_min it is d_min."""
    settings = AccSettings()
    leader = constant_acceleration_prediction(100.0, 15.0, 0.5, N, DT)
    assert settings.gap_floor(EgoState(60.0, 15.0, 0.5), leader, N, DT, 5.0) == 30.0
    ego = EgoState(80.0, 15.0, 0.5)
    floor = settings.gap_floor(ego, leader, N, DT, 5.0)
    s, v, a = [ego.s_m], ego.v_mps, ego.a_mps2
    for _ in range(N - 1):
        s_next, v, _ = transition(s[-1], v, a, 0.0, DT)
        s.append(s_next)
        a = max(a - settings.opening_jerk_mps3 * DT, 0.5 - settings.opening_decel_mps2)
    np.testing.assert_allclose(floor, np.minimum(30.0, leader.s_m - np.array(s)), atol=1e-9)
    assert floor[0] == pytest.approx(20.0) and 25.0 < floor[-1] < 30.0


def test_warm_started_resolves_take_fewer_iterations_than_cold_ones(truck) -> None:
    problem = nlp_problem(truck, Variant.R, N, DT, SolverSettings(cold_method="sqp"))
    warm_nlp = NlpSolver(problem)
    planner = EmatoAcc(truck, Variant("EMATO-R"), AccSettings(), WEIGHTS, HORIZON)
    ego = EgoState(48.0, 15.0, 0.0)
    first = acc_instance(planner, ego, 0)
    outcome, _ = warm_nlp.solve(first)
    assert outcome.success
    plan = warm_nlp.to_plan(outcome, 0.0, "sqp")
    ego, _ = execute_first_step(ego, plan, ego.a_mps2, truck.limits.jerk_max_mps3, DT)  # the first step: against the start acceleration
    second = acc_instance(planner, ego, 1)
    warm, _ = warm_nlp.solve(second)
    cold, _ = NlpSolver(problem).solve(second)
    assert warm.success and cold.success
    assert warm.iterations < cold.iterations
    assert warm.objective == pytest.approx(cold.objective, rel=1e-8)


def test_an_infeasible_instance_falls_back_within_bounds(truck) -> None:
    planner = EmatoPlanner(truck, Variant.FRENET, 51, DT)
    theta = np.zeros(51)
    # Braking at 3 m/s^2 at 0.05 m/s: the next speed, 0.05 - 0.3 m/s, is below zero whatever the plan.
    ego = EgoState(0.0, 0.05, -3.0)
    inst = NlpInstance(start=ego, slope_rad=theta, weights=WEIGHTS, end_s_m=1.0, end_v_mps=0.0, end_a_mps2=0.0)
    reference = lambda: bounded_rollout(truck, ego, np.zeros(51), theta, DT)  # noqa: E731
    plan = planner.plan(inst, reference)
    assert plan.fallback and "fallback" in plan.status
    # Within the speed and acceleration bounds (the roll-out ramps the braking off faster than
    # the jerk limit allows: the physical bound wins from such a start).
    assert limit_violation(plan, truck.limits, jerk_max_mps3=np.inf) <= 1e-9
    # The next failure shifts the previous (fallback) plan.
    later = planner.plan(NlpInstance(start=EgoState(0.01, 0.04, -3.0), slope_rad=theta, weights=WEIGHTS, end_s_m=1.0, end_v_mps=0.0, end_a_mps2=0.0), reference)
    assert later.fallback and "previous plan shifted" in later.status
    np.testing.assert_allclose(later.s_m[:-1], plan.s_m[1:])
    assert limit_violation(later, truck.limits, jerk_max_mps3=np.inf) <= 1e-9


@pytest.mark.parametrize("variant", [Variant.B, Variant.R])
def test_an_end_target_out_of_reach_is_missed_by_the_least_it_must(truck, variant: Variant) -> None:
    """300 m in 4.9 s from 15 m/s is out of reach (a <= 2 m/s^2, v <= 27 m/s): the elastic end
    target gives the plan that gets closest (full acceleration) instead of a failure."""
    planner = EmatoPlanner(truck, variant, 50, DT)
    theta = np.zeros(50)
    inst = NlpInstance(start=EgoState(0.0, 15.0, 0.0), slope_rad=theta, weights=WEIGHTS, end_s_m=300.0, end_v_mps=15.0, end_a_mps2=0.0,
                       leader_s_m=np.linspace(400.0, 500.0, 50), gap_min_m=30.0, gap_max_m=500.0)
    plan = planner.plan(inst, lambda: pytest.fail("no fallback expected"))
    assert not plan.fallback and "end out of reach: s missed by" in plan.status
    assert limit_violation(plan, truck.limits) <= 1e-6
    layout = planner.nlp.problem.layout
    x = planner.nlp.last_outcome.x
    assert x[layout.end_slack("s")] == pytest.approx(300.0 - plan.s_m[-1], abs=1e-6)
    assert plan.s_m[-1] > 15.0 * 4.9 + 10.0, "it accelerates toward the target"


@pytest.mark.parametrize("variant", [Variant.B, Variant.R])
def test_a_hard_end_makes_the_same_target_a_fallback(truck, variant: Variant) -> None:
    """With ``elastic_end=False`` (the reference's method, ``acc.elastic_end: false``) the end
    target is a bound: the out-of-reach target above has no feasible point, the planner falls
    back, and a target in reach gives the elastic problem's plan (its slack is zero there)."""
    hard = EmatoPlanner(truck, variant, 50, DT, elastic_end=False)
    assert hard.nlp.problem.layout.ends == () and "(hard end)" in hard.nlp.problem.description
    theta = np.zeros(50)
    out_of_reach = NlpInstance(start=EgoState(0.0, 15.0, 0.0), slope_rad=theta, weights=WEIGHTS, end_s_m=300.0, end_v_mps=15.0,
                               end_a_mps2=0.0, leader_s_m=np.linspace(400.0, 500.0, 50), gap_min_m=30.0, gap_max_m=500.0)
    fallback = hard.plan(out_of_reach, lambda: bounded_rollout(truck, out_of_reach.start, np.zeros(50), theta, DT))
    assert fallback.fallback
    acc = EmatoAcc(truck, variant, AccSettings(), WEIGHTS, HORIZON)
    reachable = acc_instance(acc, EgoState(48.0, 15.0, 0.0), 0)
    plans = [EmatoPlanner(truck, variant, N, DT, elastic_end=elastic).plan(reachable, lambda: pytest.fail("no fallback expected"))
             for elastic in (True, False)]
    np.testing.assert_allclose(plans[1].s_m, plans[0].s_m, atol=1e-4)
    assert plans[1].objective == pytest.approx(plans[0].objective, rel=1e-6)


@pytest.mark.parametrize("variant", [Variant.B, Variant.R])
def test_objective_of_an_elastic_end_plan_prices_its_end_slack(truck, variant: Variant) -> None:
    """objective_of rebuilds the end slack and offset of EMATO-B and -R: at the solver's plan it
    is the solver's objective, target in reach or not, and moving the end position target 1 m
    further costs the slack penalty per metre exactly where the plan falls short of the target
    (EMATO-R inside its window: nothing)."""
    acc = EmatoAcc(truck, variant, AccSettings(), WEIGHTS, HORIZON)
    reachable = acc_instance(acc, EgoState(48.0, 15.0, 0.0), 0)
    unreachable = NlpInstance(start=EgoState(0.0, 15.0, 0.0), slope_rad=np.zeros(N), weights=WEIGHTS, end_s_m=300.0, end_v_mps=15.0,
                              end_a_mps2=0.0, leader_s_m=np.linspace(400.0, 500.0, N), gap_min_m=30.0, gap_max_m=500.0)
    penalty = SolverSettings().gap_penalty
    for inst, short_of_target in ((reachable, variant is Variant.B), (unreachable, True)):
        planner = EmatoPlanner(truck, variant, N, DT)
        plan = planner.plan(inst, lambda: pytest.fail("no fallback expected"))
        assert not plan.fallback
        objective = planner.nlp.objective_of(inst, plan)
        # The cold (IPOPT) solve leaves every slack about 2.5e-11 above zero (interior point), priced 1e4 each.
        assert objective == pytest.approx(plan.objective, rel=1e-8, abs=(N + 3) * 2.5e-11 * penalty)
        further = planner.nlp.objective_of(replace(inst, end_s_m=inst.end_s_m + 1.0), plan)
        assert further - objective == (pytest.approx(penalty, rel=1e-8) if short_of_target else pytest.approx(0.0, abs=1e-6))


def test_bounded_rollout_respects_every_bound_even_for_a_wild_reference(truck) -> None:
    rng = np.random.default_rng(3)
    reference = rng.uniform(-8, 8, 300)
    plan = bounded_rollout(truck, EgoState(0.0, 2.0, 0.0), reference, SLOPE(np.linspace(0, 2000, 300)), DT)
    assert limit_violation(plan, truck.limits) <= 1e-9
    assert_dynamics_exact(plan)


def test_shifted_plan_keeps_the_bounds_and_the_samples(truck) -> None:
    base = bounded_rollout(truck, EgoState(0.0, 25.0, 1.5), np.full(50, 2.0), np.zeros(50), DT)
    assert limit_violation(base, truck.limits) <= 1e-9 and base.v_mps.max() == pytest.approx(27.0, abs=0.02)
    moved = shifted(truck, base, np.zeros(50))
    np.testing.assert_allclose(moved.s_m[:-1], base.s_m[1:])
    assert limit_violation(moved, truck.limits) <= 1e-9
    assert moved.v_mps[-1] <= 27.0


def test_execute_first_step_clips_the_acceleration_jump_and_integrates(truck) -> None:
    plan = bounded_rollout(truck, EgoState(0.0, 10.0, 1.5), np.full(5, 1.5), np.zeros(5), DT)
    state, applied = execute_first_step(EgoState(0.0, 10.0, 1.5), plan, a_applied_prev=0.0, jerk_max_mps3=5.0, dt_s=DT)
    assert applied == pytest.approx(0.5)  # the jump from 0 to 1.5 m/s^2 held to jerk_max dt
    assert state.s_m == pytest.approx(10.0 * DT + 0.5 * 0.5 * DT**2)
    assert state.v_mps == pytest.approx(10.0 + 0.5 * DT)
    _, applied = execute_first_step(EgoState(0.0, 10.0, 1.5), plan, 1.2, 5.0, DT)
    assert applied == 1.5  # within jerk_max dt of the previous acceleration: as planned


def test_a_stop_neither_winds_up_the_acceleration_state_nor_leaves_it_braking(sedan) -> None:
    """Decision 34: a standing ego whose plan starts a hair below zero (A0 = -1e-7 m/s^2, its
    speed -1e-8 m/s: within the solver's tolerance) stays where it is, and its next start
    acceleration is the plan's own A1, not the stop's 0 plus the plan's jerk (before: 2e-7,
    twice A1: the error doubled at every stop and ratcheted a standing ego forward); and the
    state never asks for more than stopping within the next step (at a standstill: >= 0)."""
    jerk = sedan.limits.jerk_max_mps3

    def plan_of(a: list[float], v0: float = 0.0):
        a = np.array(a)
        v = v0 + np.concatenate(([0.0], np.cumsum(a[:-1]) * DT))
        s = 100.0 + np.concatenate(([0.0], np.cumsum(0.5 * (v[:-1] + v[1:]) * DT)))
        return plan_from_motion(sedan, DT, s, v, a, np.append(np.diff(a) / DT, 0.0), np.zeros(a.size))

    state, applied = execute_first_step(EgoState(100.0, 0.0, -1e-7), plan_of([-1e-7, 1e-7, 0.0]), -1e-7, jerk, DT)
    assert (applied, state.s_m, state.v_mps) == (0.0, 100.0, 0.0)
    assert state.a_mps2 == pytest.approx(1e-7, rel=1e-9)
    # Creeping off at 1e-7 m/s^2 (1e-8 m/s after the step), the plan's A1 = -3e-7 would stop it within the next step: -1e-7.
    state, _ = execute_first_step(EgoState(100.0, 0.0, 1e-7), plan_of([1e-7, -3e-7, 0.0]), 1e-7, jerk, DT)
    assert state.v_mps == pytest.approx(1e-8, rel=1e-9) and state.a_mps2 == pytest.approx(-1e-7, rel=1e-9)
    # A stop within the step from 0.2 m/s (commanded -2.5 m/s^2, applied -2): the standing ego's state is 0, not -2.5 + J0 dt.
    state, applied = execute_first_step(EgoState(0.0, 0.2, -2.5), plan_of([-2.5, -2.0, -1.5], v0=0.2), -2.5, jerk, DT)
    assert applied == pytest.approx(-2.0) and (state.s_m, state.v_mps, state.a_mps2) == (pytest.approx(0.01), 0.0, 0.0)
    # Without a stop, the state is the applied acceleration plus the plan's jerk, bit for bit as before.
    plan = bounded_rollout(sedan, EgoState(0.0, 10.0, 1.5), np.full(5, 1.5), np.zeros(5), DT)
    state, applied = execute_first_step(EgoState(0.0, 10.0, 1.5), plan, 0.0, jerk, DT)
    assert state.a_mps2 == transition(0.0, 10.0, applied, float(plan.jerk_mps3[0]), DT)[2]


def test_safe_speed_stops_the_ego_the_standstill_gap_behind_the_leader(truck) -> None:
    leader = constant_acceleration_prediction(100.0, 10.0, -1.0, 20, DT)
    following = SafeFollowing.for_vehicle(truck, leader, standstill_m=30.0, dt_s=DT)
    assert following.decel_mps2 == 3.0 and following.reaction_s == pytest.approx(DT + 3.0 / 5.0)
    s = np.linspace(0.0, 60.0, 20)
    v = following.speed_mps(np.arange(20), s)
    b, tau = following.decel_mps2, following.reaction_s
    # Reaction distance plus braking distance = the room left behind the leader's stop.
    np.testing.assert_allclose(v * tau + v**2 / (2 * b), leader.s_m - s - 30.0 + leader.v_mps**2 / (2 * b), rtol=1e-12)
    assert following.speed_mps(0, 100.0) == 0.0  # no room: stand still


@pytest.mark.slow
def test_acc_fallback_brakes_for_a_stopping_leader_and_keeps_the_standstill_gap(sedan) -> None:
    """EMATO-B's exact end target is out of reach here on the unsafe side (the ego cannot slow
    down to it), so nearly every plan is a fallback; at 27 m/s, 110 m behind a leader braking
    from 12 m/s to a stop, they must stop the ego d_min behind."""
    planner = EmatoAcc(sedan, Variant("EMATO-B"), AccSettings(), WEIGHTS, HORIZON)
    ego, a_prev, leader_s, leader_v, gaps, fallbacks = EgoState(0.0, 27.0, 0.0), 0.0, 110.0, 12.0, [], 0
    for _ in range(100):
        leader_a = -1.39 if leader_v > 0 else 0.0
        plan = planner.plan(ego, constant_acceleration_prediction(leader_s, leader_v, leader_a, N + 1, DT), lambda s: np.zeros_like(s))
        assert limit_violation(plan, sedan.limits) <= 1e-9
        fallbacks += plan.fallback
        ego, a_prev = execute_first_step(ego, plan, a_prev, sedan.limits.jerk_max_mps3, DT)
        next_v = max(leader_v + leader_a * DT, 0.0)
        leader_s, leader_v = leader_s + 0.5 * (leader_v + next_v) * DT, next_v
        gaps.append(leader_s - ego.s_m)
    assert fallbacks > 40
    assert min(gaps) >= 30.0 - 0.5 and ego.v_mps < 1.0


def test_quintic_baseline_reaches_the_acc_target(truck) -> None:
    spacing = AccSettings()
    planner = QuinticAcc(truck, spacing, HORIZON)
    leader = constant_acceleration_prediction(150.0, 15.0, 0.2, N + 1, DT)
    plan = planner.plan(EgoState(90.0, 14.0, 0.0), leader, SLOPE)
    assert plan.n == N and plan.s_m[0] == 90.0
    # Extrapolating the last sample by one step lands on the target T = N dt = 5 s ahead.
    target_s, target_v, _ = spacing.target(leader, N)
    assert target_s == pytest.approx(150.0 + 15.0 * 5 + 0.5 * 0.2 * 25 - (1.5 * (15.0 + 0.2 * 5) + 30.0))
    assert plan.v_mps[-1] == pytest.approx(target_v, abs=0.2)


@pytest.mark.parametrize("variant", list(Variant))
def test_missing_instance_data_is_a_clear_error(truck, variant: Variant) -> None:
    nlp = NlpSolver(nlp_problem(truck, variant, 10, DT, SolverSettings(method="ipopt")))
    inst = NlpInstance(start=EgoState(0.0, 10.0, 0.0), slope_rad=np.zeros(10), weights=WEIGHTS)
    if variant is Variant.V:
        with pytest.raises(ValueError, match="leader"):
            nlp.solve(inst)
    else:
        with pytest.raises(ValueError, match="needs the"):
            nlp.solve(inst)


def test_unknown_solver_and_short_horizon_are_rejected(truck) -> None:
    with pytest.raises(ValueError, match="allowed sqp, ipopt"):
        SolverSettings(method="snopt")
    with pytest.raises(ValueError, match="at least 3 samples"):
        nlp_problem(truck, Variant.R, 2, DT, SolverSettings())


@pytest.mark.slow
def test_compiled_functions_give_the_same_solution(truck, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("EMATO_CACHE", str(tmp_path))
    inst = NlpInstance(start=EgoState(0.0, 15.0, 0.0), slope_rad=SLOPE(np.linspace(0, 29, 20)), weights=WEIGHTS,
                       end_s_m=29.0, end_v_mps=15.5, end_a_mps2=0.0)
    solver = lambda compiled: NlpSolver(nlp_problem(truck, Variant.FRENET, 20, DT, SolverSettings(cold_method="sqp", compiled=compiled)))  # noqa: E731
    plain = solver(False).solve(inst)[0]
    compiled = solver(True).solve(inst)[0]
    assert list((tmp_path / "nlp").glob("nlp_*.so")), "the compiled library is cached"
    assert plain.success and compiled.success
    np.testing.assert_allclose(compiled.x, plain.x, atol=1e-9)
