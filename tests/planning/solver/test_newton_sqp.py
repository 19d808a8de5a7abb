"""The full-step SQP loop on small NLPs with known solutions, with each QP path: the ``L D L'``
step and its homotopy in C, and CasADi's QR step with its primal-dual updates."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.solver import kkt_step, newton_sqp
from emato_sumo.planning.solver.newton_sqp import NewtonSqp, SqpFunctions


@pytest.fixture(autouse=True, params=["ldl", "qr"])
def qp_path(request, monkeypatch) -> str:
    """Every test with each QP path (``qr``: as without a C compiler)."""
    if request.param == "qr":
        monkeypatch.setattr(newton_sqp, "kkt_library", lambda: None)
    elif kkt_step.kkt_library() is None:
        pytest.skip("the LDL' step needs a C compiler")
    return request.param


def no_active_set_changes(monkeypatch) -> None:
    """Only the step on the marked active set: no updates, no homotopy steps."""
    monkeypatch.setattr(newton_sqp, "ACTIVE_SET_UPDATES", 0)
    monkeypatch.setattr(newton_sqp, "HOMOTOPY_STEPS", 0)


def hyperbola_nlp() -> tuple[dict, ca.DM, ca.DM]:
    """min (x0 - p0)^2 + (x1 - p0)^2  s.t.  x0 x1 >= 1 (optimum (1, 1) for p0 < 1)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    return {"x": x, "p": p, "f": ca.sumsqr(x - p[0]), "g": x[0] * x[1]}, ca.DM([1.0]), ca.DM([np.inf])


def solver(max_iter: int = 20) -> tuple[NewtonSqp, np.ndarray]:
    nlp, lbg, ubg = hyperbola_nlp()
    parameters = np.zeros(1)
    return NewtonSqp(SqpFunctions.symbolic("test_hyperbola", nlp, lbg, ubg, 100, 1e-10), parameters, max_iter), parameters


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
    parameters[0] = 0.6  # the constraint stays active: every step is on the marked set
    result = sqp.solve()
    assert result.converged and result.iterations >= 1 and result.updates == result.qp_solves == 0
    np.testing.assert_allclose(sqp.x, [1.0, 1.0], atol=1e-9)
    assert sqp.lam_g[0] == pytest.approx(-0.8, abs=1e-8)  # 2 (1 - 0.6) + lam_g = 0
    parameters[0] = 3.0  # the constraint lets go: one active-set update releases it, no qrqp
    result = sqp.solve()
    assert result.converged and result.updates >= 1 and result.qp_solves == 0
    np.testing.assert_allclose(sqp.x, [3.0, 3.0], atol=1e-9)
    assert sqp.lam_g[0] == 0.0, "released: an exact zero"


def test_a_cold_start_finds_the_active_constraint_by_active_set_changes() -> None:
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0  # multipliers zero: nothing marked
    result = sqp.solve()
    assert result.converged and result.updates >= 1 and result.qp_solves == 0
    np.testing.assert_allclose(sqp.x, [1.0, 1.0], atol=1e-9)


def test_qrqp_solves_the_qp_when_the_active_set_steps_do_not(monkeypatch) -> None:
    no_active_set_changes(monkeypatch)
    sqp, parameters = solver()
    parameters[0] = 0.5
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    result = sqp.solve()
    assert result.converged and result.qp_solves >= 1 and result.updates == 0
    np.testing.assert_allclose(sqp.x, [1.0, 1.0], atol=1e-9)


def test_two_failed_qps_in_a_row_end_the_solve(monkeypatch) -> None:
    no_active_set_changes(monkeypatch)
    nlp, lbg, ubg = hyperbola_nlp()
    parameters = np.array([0.5])
    # No qrqp iteration at all: every QP fails, and its start (a zero step) is taken once.
    sqp = NewtonSqp(SqpFunctions.symbolic("test_hyperbola_qp_cap", nlp, lbg, ubg, 0, 1e-10), parameters, 20)
    sqp.x[:], sqp.lbx[:], sqp.ubx[:] = (2.0, 0.8), -10.0, 10.0
    result = sqp.solve()
    assert not result.converged and result.qp_failed and result.status == "QP_Failed"
    assert result.qp_solves == 2 and result.iterations == 1
