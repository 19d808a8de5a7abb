"""Plain planner data: the horizon, the constant-acceleration prediction, plan continuation."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.planning.types import Horizon, Plan, constant_acceleration_prediction


def test_a_horizon_counts_both_ends() -> None:
    horizon = Horizon.spanning(5.0, 0.1)
    assert horizon.n == 51 and horizon.duration_s == pytest.approx(5.0)
    np.testing.assert_allclose(horizon.times_s, np.arange(51) * 0.1)
    assert Horizon.spanning(4.9, 0.1).n == 50  # the reference's ACC NLP: t0 ... t0 + 4.9 s


@pytest.mark.parametrize(("n", "dt"), [(2, 0.1), (10, 0.0), (10, -0.1)])
def test_a_degenerate_horizon_is_refused(n: int, dt: float) -> None:
    with pytest.raises(ValueError, match="at least 3 samples"):
        Horizon(n, dt)


def test_constant_acceleration_prediction_integrates_exactly() -> None:
    p = constant_acceleration_prediction(100.0, 15.0, 0.4, 51, 0.1)
    t = np.arange(51) * 0.1
    np.testing.assert_allclose(p.s_m, 100.0 + 15.0 * t + 0.2 * t**2)
    np.testing.assert_allclose(p.v_mps, 15.0 + 0.4 * t)
    np.testing.assert_allclose(p.a_mps2, 0.4)


def test_a_braking_vehicle_is_predicted_to_stop_and_stay() -> None:
    p = constant_acceleration_prediction(50.0, 4.0, -2.0, 51, 0.1)  # stops after 2 s, 4 m further
    assert p.v_mps.min() == 0.0 and np.all(np.diff(p.s_m) >= 0)
    np.testing.assert_allclose(p.s_m[20:], 54.0)
    np.testing.assert_allclose(p.a_mps2[21:], 0.0)
    assert p.a_mps2[0] == -2.0


def test_a_plan_tail_is_a_continuation() -> None:
    n = 6
    plan = Plan(0.1, *(np.arange(n, dtype=float) * k for k in (1, 2, 3, 4, 5, 6)), status="x", solve_ms=3.0, iterations=4)
    tail = plan.tail(2)
    assert tail.n == 4 and tail.s_m[0] == 2.0 and tail.a_brake_mps2[-1] == 30.0
    assert np.isnan(tail.solve_ms) and tail.iterations == 0 and tail.status == "x"
