"""Longitudinal plans from motion: the force balance, fuel of executed steps, bounds (no SUMO)."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.planning.longitudinal import (
    execute_first_step,
    fuel_ml,
    limit_violation,
    plan_from_motion,
    sample_polynomial,
)
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.types import EgoState

DT = 0.1


def test_a_plan_from_motion_keeps_the_force_balance(truck) -> None:
    v = np.linspace(5.0, 20.0, 30)
    a = 1.5 * np.sin(np.linspace(0, 6, 30))
    theta = np.full(30, 0.03)
    plan = plan_from_motion(truck, DT, np.cumsum(v) * DT, v, a, np.zeros(30), theta)
    np.testing.assert_allclose(plan.a_traction_mps2 - plan.a_brake_mps2 - truck.resistance(v, theta), a, atol=1e-12)
    assert (plan.a_traction_mps2 >= 0).all() and (plan.a_brake_mps2 >= 0).all()
    assert not (plan.a_traction_mps2 * plan.a_brake_mps2).any()  # never both


def test_fuel_of_a_plan_is_the_executed_rate_of_all_but_the_last_sample(truck) -> None:
    v, a, theta = np.array([10.0, 12.0, 14.0, 15.0]), np.array([2.0, 2.0, 1.0, 0.0]), np.array([0.0, 0.01, 0.02, 0.0])
    plan = plan_from_motion(truck, DT, np.zeros(4), v, a, np.zeros(4), theta)
    expected = sum(truck.executed_fuel_rate(v[k], a[k], theta[k]) for k in range(3)) * DT
    assert fuel_ml(truck, plan, theta) == pytest.approx(expected, rel=1e-12)
    assert fuel_ml(truck, plan, theta, steps=1) == pytest.approx(truck.executed_fuel_rate(10.0, 2.0, 0.0) * DT)


def test_sampled_quintic_speed_is_clipped_at_zero() -> None:
    s, v, a, j = sample_polynomial(quintic(0.0, 3.0, 0.0, 0.5, 0.0, 0.0, 2.0), 21, DT)
    raw = quintic(0.0, 3.0, 0.0, 0.5, 0.0, 0.0, 2.0).evaluate(np.arange(21) * DT, 1)
    assert raw.min() < 0 and v.min() == 0.0 and s.shape == (21,)


@pytest.mark.parametrize(("field", "value", "excess"), [("v_mps", 28.0, 1.0), ("a_mps2", -3.5, 0.5), ("a_traction_mps2", 3.25, 0.25),
                                                        ("a_brake_mps2", 5.5, 0.5), ("jerk_mps3", 6.0, 1.0)])
def test_limit_violation_names_the_largest_excess(truck, field: str, value: float, excess: float) -> None:
    arrays = {name: np.zeros(5) for name in ("s_m", "v_mps", "a_mps2", "jerk_mps3", "a_traction_mps2", "a_brake_mps2")}
    arrays["v_mps"][:] = 10.0
    arrays[field][1] = value
    plan = plan_from_motion(truck, DT, arrays["s_m"], arrays["v_mps"], arrays["a_mps2"], arrays["jerk_mps3"], np.zeros(5))
    plan = plan.with_status(a_traction_mps2=arrays["a_traction_mps2"] if field == "a_traction_mps2" else plan.a_traction_mps2,
                            a_brake_mps2=arrays["a_brake_mps2"] if field == "a_brake_mps2" else plan.a_brake_mps2)
    assert limit_violation(plan, truck.limits) == pytest.approx(excess)


def test_a_step_never_brakes_past_standstill(truck) -> None:
    plan = plan_from_motion(truck, DT, np.zeros(3), np.array([0.2, 0.0, 0.0]), np.full(3, -3.0), np.zeros(3), np.zeros(3))
    state, applied = execute_first_step(EgoState(0.0, 0.2, -3.0), plan, -3.0, 5.0, DT)
    assert applied == pytest.approx(-2.0) and state.v_mps == 0.0  # -v/dt, not -3
    assert state.s_m == pytest.approx(0.2 * DT - 0.5 * 2.0 * DT**2)
