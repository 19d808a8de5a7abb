"""The full-step SQP loop on small NLPs with known solutions."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.newton_sqp import PROBE_INTERVAL, PROBE_WEIGHT, NewtonSqp, SqpFunctions


def hyperbola_nlp() -> tuple[dict, ca.DM, ca.DM]:
    """min (x0 - p0)^2 + (x1 - p0)^2  s.t.  x0 x1 >= 1 (optimum (1, 1) for p0 < 1)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    return {"x": x, "p": p, "f": ca.sumsqr(x - p[0]), "g": x[0] * x[1]}, ca.DM([1.0]), ca.DM([np.inf])


def solver(max_iter: int = 20) -> tuple[NewtonSqp, np.ndarray]:
    nlp, lbg, ubg = hyperbola_nlp()
    parameters = np.zeros(1)
    return NewtonSqp(SqpFunctions.symbolic("test_hyperbola", nlp, lbg, ubg, 100), parameters, max_iter, 1e-10, 1e-10), parameters


def test_it_converges_to_the_constrained_optimum_with_its_multiplier() -> None:
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    result = sqp.solve()
    assert result.converged and result.status == "Solve_Succeeded" and 2 <= result.iterations <= 8
    np.testing.assert_allclose(sqp.x, [1.0, 1.0], atol=1e-9)
    assert result.objective == pytest.approx(0.5, abs=1e-9)
    # Stationarity 2 (x - p) + lam_g grad(x0 x1) = 0 at (1, 1): lam_g = -1 (CasADi's sign).
    assert sqp.lam_g[0] == pytest.approx(-1.0, abs=1e-8)
    assert sqp.g[0] == pytest.approx(1.0, abs=1e-9) and result.violation <= 1e-10


def test_an_active_variable_bound_and_the_parameter_buffer_are_honoured() -> None:
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 2.0), (1.25, -10.0), 10.0
    assert sqp.solve().converged
    np.testing.assert_allclose(sqp.x, [1.25, 0.8], atol=1e-9)  # x0 at its bound, x1 = 1 / x0
    parameters[0] = 3.0  # the unconstrained optimum (3, 3) is feasible: the constraint lets go
    assert sqp.solve().converged
    np.testing.assert_allclose(sqp.x, [3.0, 3.0], atol=1e-9)
    assert sqp.lam_g[0] == pytest.approx(0.0, abs=1e-9)


def test_an_iteration_cap_is_reported_as_not_converged() -> None:
    sqp, parameters = solver(max_iter=1)
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (3.0, 0.4), -10.0, 10.0
    result = sqp.solve()
    assert not result.converged and result.iterations == 1 and result.status == "Maximum_Iterations_Exceeded"


def test_a_warm_start_on_the_same_active_set_needs_no_active_set_qp() -> None:
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    assert sqp.solve().converged
    parameters[0] = 0.6  # the constraint stays active: every step is the predicted one
    result = sqp.solve()
    assert result.converged and result.iterations >= 1 and result.qp_solves == 0
    np.testing.assert_allclose(sqp.x, [1.0, 1.0], atol=1e-9)
    assert sqp.lam_g[0] == pytest.approx(-0.8, abs=1e-8)  # 2 (1 - 0.6) + lam_g = 0
    parameters[0] = 3.0  # the constraint lets go: the predicted step is rejected, qrqp solves
    result = sqp.solve()
    assert result.converged and result.qp_solves >= 1
    np.testing.assert_allclose(sqp.x, [3.0, 3.0], atol=1e-9)


def test_two_failed_qps_in_a_row_end_the_solve() -> None:
    nlp, lbg, ubg = hyperbola_nlp()
    parameters = np.array([0.5])
    # No qrqp iteration at all: every QP fails, and its start (a zero step) is taken once.
    sqp = NewtonSqp(SqpFunctions.symbolic("test_hyperbola_qp_cap", nlp, lbg, ubg, qp_max_iter=0), parameters, 20, 1e-10, 1e-10)
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    result = sqp.solve()
    assert not result.converged and result.qp_failed and result.status == "QP_Failed"
    assert result.qp_solves == 2 and result.iterations == 1


def test_predictions_that_keep_failing_are_only_probed() -> None:
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    assert sqp.solve().converged
    sqp.acceptance = 0.0  # as after a long run of rejected predictions
    iterations = qp_solves = 0
    for k in range(PROBE_INTERVAL):
        parameters[0] = 0.6 + 0.01 * k  # same active set: a probe is accepted
        result = sqp.solve()
        assert result.converged
        iterations, qp_solves = iterations + result.iterations, qp_solves + result.qp_solves
        if iterations < PROBE_INTERVAL:
            assert qp_solves == iterations and sqp.acceptance == 0.0, "no prediction before the probe"
    assert iterations >= PROBE_INTERVAL and qp_solves < iterations
    assert sqp.acceptance >= PROBE_WEIGHT, "an accepted probe stands for its interval"
