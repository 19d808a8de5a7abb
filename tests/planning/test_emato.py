"""EmatoPlanner's fallback chain: the shifted previous plan for at most half a horizon, else the reference."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.planning.emato import EmatoPlanner, predicted_positions
from emato_sumo.planning.longitudinal import bounded_rollout, limit_violation
from emato_sumo.planning.solver.nlp import NlpInstance, Variant
from emato_sumo.planning.types import EgoState
from emato_sumo.planning.weights import PRESETS

DT = 0.1
N = 10
THETA = np.zeros(N)


def instance(start: EgoState, end_s_m: float) -> NlpInstance:
    return NlpInstance(start=start, slope_rad=THETA, weights=PRESETS["holistic"], end_s_m=end_s_m, end_v_mps=15.0, end_a_mps2=0.0)


def infeasible(s_m: float) -> NlpInstance:
    """Braking at 3 m/s^2 at 0.05 m/s: the next speed is below zero whatever the plan."""
    return instance(EgoState(s_m, 0.05, -3.0), s_m + 1.0)


def reference_for(truck, start: EgoState):
    return lambda: bounded_rollout(truck, start, np.zeros(N), THETA, DT)


def test_failures_shift_the_previous_plan_for_half_a_horizon_then_use_the_reference(truck) -> None:
    planner = EmatoPlanner(truck, Variant.FRENET, N, DT)
    start = EgoState(0.0, 15.0, 0.0)
    good = planner.plan(instance(start, 15.0 * (N - 1) * DT), reference_for(truck, start))
    assert not good.fallback and good.status.startswith("ipopt")  # the first solve is a cold one
    previous, sources = good, []
    for _ in range(N // 2 + 2):  # every solve fails
        state = EgoState(float(previous.s_m[1]), float(previous.v_mps[1]), float(previous.a_mps2[1]))
        plan = planner.plan(infeasible(state.s_m), reference_for(truck, state))
        assert plan.fallback and limit_violation(plan, truck.limits) <= 1e-9
        if plan.status.endswith("previous plan shifted"):
            np.testing.assert_allclose(plan.s_m[:-1], previous.s_m[1:])
        sources.append(plan.status.rsplit(": ", 1)[-1])
        previous = plan
    assert sources == ["previous plan shifted"] * (N // 2) + ["reference"] * 2
    warm = planner.nlp.warm_start
    assert warm is not None and not warm["lam_x"].any() and not warm["lam_g"].any(), "a failure keeps the primal warm start only"
    recovered = planner.plan(instance(start, 15.0 * (N - 1) * DT), reference_for(truck, start))
    assert not recovered.fallback and recovered.status.startswith("sqp"), "warm: solved by the fast solver"
    again = planner.plan(infeasible(0.0), reference_for(truck, start))
    assert again.status.endswith("previous plan shifted"), "a success resets the count"


def test_a_shifted_plan_the_caller_does_not_admit_is_replaced_by_the_reference(truck) -> None:
    planner = EmatoPlanner(truck, Variant.FRENET, N, DT)
    start = EgoState(0.0, 15.0, 0.0)
    assert not planner.plan(instance(start, 15.0 * (N - 1) * DT), reference_for(truck, start)).fallback
    seen = []
    plan = planner.plan(infeasible(0.0), reference_for(truck, start), admits=lambda p: seen.append(p) or False)
    assert len(seen) == 1 and seen[0].status.endswith("previous plan shifted")
    assert plan.fallback and plan.status.endswith(": reference")


def test_reset_forgets_the_previous_plan_and_the_warm_start(truck) -> None:
    planner = EmatoPlanner(truck, Variant.FRENET, N, DT)
    start = EgoState(0.0, 15.0, 0.0)
    planner.plan(instance(start, 15.0 * (N - 1) * DT), reference_for(truck, start))
    assert planner.previous is not None and planner.nlp.warm_start is not None
    planner.reset()
    assert planner.previous is None and planner.nlp.warm_start is None
    assert planner.plan(infeasible(0.0), reference_for(truck, start)).status.endswith(": reference")


def test_predicted_positions_shift_the_previous_plan_or_hold_the_speed(truck) -> None:
    state = EgoState(5.0, 10.0, 0.0)
    np.testing.assert_allclose(predicted_positions(None, state, 4, DT), [5.0, 6.0, 7.0, 8.0])
    plan = bounded_rollout(truck, state, np.full(4, 1.0), np.zeros(4), DT)
    np.testing.assert_array_equal(predicted_positions(plan, state, 4, DT), np.append(plan.s_m[1:], plan.s_m[-1]))
    np.testing.assert_allclose(predicted_positions(plan, state, 5, DT), 5.0 + 10.0 * np.arange(5) * DT,
                               err_msg="a plan of another length is ignored")


def test_a_restart_warm_starts_the_next_png_segment_from_the_last_solution(truck) -> None:
    """Each PnG segment is the same problem from a new start: the second one starts from the
    first one's solution moved to its start, and the fast solver takes it in a few iterations."""
    from emato_sumo.planning.png import EmatoPng
    from emato_sumo.planning.settings import PngSettings
    from emato_sumo.world import road

    flat = road.named("flat").slope_rad
    planner = EmatoPng(truck, PngSettings(v_desired_mps=20.0, segment_m=150.0), PRESETS["png"], DT)
    first = planner.plan_segment(EgoState(0.0, 20.0, 0.0), flat)
    assert first.status.startswith("ipopt") and not first.fallback, "the first segment is a cold solve"
    start = EgoState(float(first.s_m[-1]), float(first.v_mps[-1]), float(first.a_mps2[-1]))
    second = planner.plan_segment(start, flat)
    assert second.status.startswith("sqp") and second.iterations <= 3 and not second.fallback
    assert second.s_m[0] == start.s_m and second.s_m[-1] == pytest.approx(start.s_m + 150.0, abs=1e-6)
    assert second.objective <= first.objective + 1e-6, "at least as good as the cold solve of the same problem"
