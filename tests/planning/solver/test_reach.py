"""End values out of reach: recognised before the solvers, never for a feasible instance."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import END_OUT_OF_REACH, NlpInstance, NlpSolver, Variant, nlp_problem
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS
from emato_sumo.world import road
from emato_sumo.world.vehicles import transition

N, DT = 50, 0.1
WEIGHTS = PRESETS["acc_2024"]
FLAT = np.zeros(N)
FLAT_LOOKUP = road.named("flat").slope_rad


def instance(start: EgoState, end: tuple[float, float, float], leader_s_m: float) -> NlpInstance:
    """An ACC instance behind a leader standing at ``leader_s_m``, end target ``end`` (s, v, a)."""
    return NlpInstance(start=start, slope_rad=FLAT, weights=WEIGHTS, end_s_m=end[0], end_v_mps=end[1], end_a_mps2=end[2],
                       leader_s_m=np.full(N, leader_s_m), gap_min_m=30.0, gap_max_m=230.0)


# Recorded on NYCC (truck, flat, EMATO-B, acc_combined.yaml): the leader stopped 0.11 m before the
# ego's ACC target was reached; before, the SQP failed and IPOPT took 100-150 ms a step to find
# the instance infeasible (90 such steps, all of the run's fallbacks).
STOPPED = (EgoState(111.6961489829346, 0.0, 0.0), (111.58839237777775, 0.0, 0.0), 141.58839237777775)
# The same stop 2.1 m too short, recorded while the truck still braked from 13.1 m/s.
BRAKING = (EgoState(80.72277380463103, 13.139083372955879, -1.0), (109.52828816481434, 0.0, 0.0), 139.52828816481434)
# The HWFET start with hard end targets (sedan): the target speed 15.5 m/s cannot be reached within
# the 27.2 m to the target position, though each alone can (the joint, backward bound).
HWFET_START = (EgoState(47.302785, 11.533603, 0.8046700000000051), (74.51277405000002, 15.476486000000024, 0.8046700000000051), 104.51277405)


@pytest.mark.parametrize("case, vehicle_name, elastic", [(STOPPED, "truck", True), (BRAKING, "truck", True), (HWFET_START, "sedan", False)],
                         ids=["stopped", "braking", "hwfet-hard-end"])
def test_an_end_out_of_reach_goes_to_no_solver(case, vehicle_name, elastic, request):
    vehicle = request.getfixturevalue(vehicle_name)
    problem = nlp_problem(vehicle, Variant.B, N, DT, SolverSettings(), elastic_end=elastic)
    inst = instance(*case)
    solver = NlpSolver(problem)
    assert solver.out_of_reach(inst)
    outcome, _ = solver.solve(inst)
    assert (outcome.success, outcome.status, outcome.iterations) == (False, END_OUT_OF_REACH, 0)
    assert solver.warm_start is None  # a cold solve that fails leaves no warm start, as before
    # IPOPT confirms it: the instance is infeasible.
    reference = NlpSolver(problem).solve_reference(inst, None)
    assert not reference.success and reference.status == "Infeasible_Problem_Detected"
    # Without the reach check (reference.unchecked_solves) IPOPT runs, as the reference's did, and returns a finite iterate.
    unchecked = NlpSolver(problem, check_reach=False)
    outcome, name = unchecked.solve(inst)
    assert (outcome.success, outcome.status, name) == (False, "Infeasible_Problem_Detected", "ipopt") and outcome.iterations > 0
    iterate = unchecked.failed_iterate(outcome, 0.0)
    assert iterate is not None and np.isfinite(iterate.v_mps).all() and iterate.status.startswith("ipopt failed iterate")


def test_after_an_end_out_of_reach_the_warm_start_is_the_shifted_last_solution(truck):
    """As when the solvers failed: the SQP's start point (the last solution shifted), without multipliers."""
    problem = nlp_problem(truck, Variant.B, N, DT, SolverSettings(), elastic_end=True)
    solver = NlpSolver(problem)
    start = BRAKING[0]
    feasible = instance(start, (start.s_m + 60.0, 0.0, 0.0), start.s_m + 90.0)
    assert solver.solve(feasible)[0].success
    last = solver.warm_start["x"].copy()
    calls = []
    real_call = solver._call
    solver._call = lambda name, *args: calls.append(name) or real_call(name, *args)
    outcome, _ = solver.solve(instance(*BRAKING))
    assert outcome.status == END_OUT_OF_REACH
    assert calls == [], "the first out-of-reach step after a solved one goes to no solver (before: a failed SQP solve first)"
    layout = problem.layout
    warm = solver.warm_start
    np.testing.assert_array_equal(warm["lam_x"], 0.0)
    np.testing.assert_array_equal(warm["lam_g"], 0.0)
    # Stage k of the new start is stage k + 1 of the last solution (its first stage fixed to the start).
    s = layout.variable("s")
    np.testing.assert_allclose(warm["x"][s][1:-1], last[s][2:], rtol=0, atol=1e-12)
    assert warm["x"][s][0] == start.s_m


@pytest.mark.parametrize("variant, elastic", [(Variant.B, True), (Variant.B, False), (Variant.R, False), (Variant.V, True)])
def test_no_instance_a_solver_solves_is_out_of_reach(truck, variant, elastic):
    """A closed loop behind a leader braking to a stop and starting again: every instance a
    solver solves is not flagged, and every instance flagged is one the solvers fail."""
    planner = EmatoAcc(truck, variant, AccSettings(elastic_end=elastic), WEIGHTS, Horizon(N, DT))
    solver = planner.emato.nlp
    slope = road.named("rolling").slope_rad
    ego, a_applied, solved = EgoState(40.0, 12.0, 0.0), 0.0, 0
    s_l, v_l = 80.0, 12.0
    for step in range(60):
        a_l = -2.5 if step < 48 else 1.0
        leader = constant_acceleration_prediction(s_l, v_l, a_l if v_l > 0 or a_l > 0 else 0.0, N + 1, DT)
        inst = planner.instance(ego, leader, slope)
        out = solver.out_of_reach(inst)
        plan = planner.plan(ego, leader, slope)
        solved += not plan.fallback
        assert not (out and not plan.fallback)
        if out:
            assert END_OUT_OF_REACH in plan.status
        ego, a_applied = execute_first_step(ego, plan, a_applied, truck.limits.jerk_max_mps3, DT)
        s_l, v_next_l, _ = transition(s_l, v_l, a_l, 0.0, DT)
        v_l = max(v_next_l, 0.0)
    assert solved > 0


def test_after_fallbacks_the_sqp_starts_from_the_executed_motion_and_reaches_the_optimum(sedan):
    """Hard end targets at a start too close behind the leader (as HWFET's): the first steps'
    targets are out of reach and fall back; the first solvable step is then solved by the SQP
    from the fallback plan (before: a cold IPOPT solve, the failures having left no warm
    start), to IPOPT's optimum."""
    planner = EmatoAcc(sedan, Variant.B, AccSettings(elastic_end=False), WEIGHTS, Horizon(N, DT))
    solver = planner.emato.nlp
    ego, a_applied = EgoState(0.0, 11.5, 0.8), 0.8
    s_l, v_l, a_l = 14.25 + 4.5, 11.5, 0.8  # front to front: a 14.25 m gap below d_min = 30 m
    fallbacks = 0
    for _ in range(200):
        leader = constant_acceleration_prediction(s_l, v_l, a_l, N + 1, DT)
        inst = planner.instance(ego, leader, FLAT_LOOKUP)
        warm = solver.warm_start
        plan = planner.plan(ego, leader, FLAT_LOOKUP)
        if not plan.fallback and fallbacks:
            break
        fallbacks += plan.fallback
        ego, a_applied = execute_first_step(ego, plan, a_applied, sedan.limits.jerk_max_mps3, DT)
        s_l, v_l, _ = transition(s_l, v_l, a_l, 0.0, DT)
    assert fallbacks > 10
    assert plan.status.startswith("sqp: Solve_Succeeded")
    reference = solver.solve_reference(inst, warm)
    assert reference.success
    assert abs(plan.objective - reference.objective) <= 1e-8 * max(1.0, abs(reference.objective))
