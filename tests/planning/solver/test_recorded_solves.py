"""The SQP from start points recorded in real runs (EMATO-B, truck, flat, ``acc_combined.yaml``):
where a QP needs more than 25 homotopy steps, and where the ``L D L'`` meets a zero pivot.

Each file in ``data/`` holds the SQP's buffers at the start of one solve as the run had them
(``x``, ``lam_x``, ``lam_g``, ``lbx``, ``ubx``: the prepared warm start and bounds; ``p``: the
parameters), recorded with compiled functions; the suite's uncompiled ones give the same
iterations.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.solver.kkt_step import KktStep, kkt_library
from emato_sumo.planning.solver.newton_sqp import NewtonSqp
from emato_sumo.planning.solver.nlp import Variant, nlp_problem
from emato_sumo.planning.solver.solver_settings import SolverSettings

DATA = Path(__file__).with_name("data")
# NYCC, the 303rd SQP solve, the step after a drive-cycle sample: the first QP needs 92 homotopy
# steps. With at most 25 it went to qrqp, whose step violated the QP's rows by 0.9, and so did
# every later one: the SQP stopped at its 10-iteration cap and IPOPT rescued the solve.
CAP = "nycc_truck_b_cap.npz"
# EUDC at the truck's top speed: the marked set is the QP's, but the L D L' meets a zero pivot
# on it (two held rows of stage 48 eliminated first, pivots -1e-10, then the gap slack's 1e10
# and the position's, which cancels to 0); before, qrqp solved the QP.
ZERO_PIVOT = "eudc_truck_b_zero_pivot.npz"


@pytest.fixture(scope="module")
def problem(truck):
    return nlp_problem(truck, Variant.B, 50, 0.1, SolverSettings())


def recorded(problem, name: str, max_iter: int = 10) -> tuple[NewtonSqp, dict]:
    """The SQP state of ``problem`` with the recorded buffers of ``name``."""
    data = dict(np.load(DATA / name))
    sqp = NewtonSqp(problem.sqp, data["p"].copy(), max_iter)
    for key in ("x", "lam_x", "lam_g", "lbx", "ubx"):
        getattr(sqp, key)[:] = data[key]
    return sqp, data


def ipopt_solution(problem, data: dict) -> tuple[np.ndarray, float]:
    """IPOPT at tolerance 1e-11 from the recorded start: its solution and objective."""
    result = problem.ipopt_tight(x0=data["x"], p=data["p"], lbx=data["lbx"], ubx=data["ubx"], lbg=problem.lbg, ubg=problem.ubg)
    assert problem.ipopt_tight.stats()["success"]
    return np.asarray(result["x"]).ravel(), float(result["f"])


@pytest.mark.skipif(kkt_library() is None, reason="the homotopy needs a C compiler")
def test_a_qp_beyond_25_homotopy_steps_converges_in_three_iterations_to_ipopts_solution(problem):
    sqp, data = recorded(problem, CAP)
    result = sqp.solve()
    # Before (at most 25 homotopy steps): Maximum_Iterations_Exceeded after 10 iterations, 10 qrqp QPs.
    assert result.converged and result.iterations == 3 and result.qp_solves == 0
    x, objective = ipopt_solution(problem, data)
    assert np.abs(sqp.x - x).max() < 1e-6
    assert result.objective == pytest.approx(objective, rel=1e-9)
    assert result.objective == pytest.approx(640.0309871, rel=1e-8)


def qp_at(problem, sqp: NewtonSqp) -> list[np.ndarray]:
    """The QP at the SQP's current point as flat arrays ``h, q, a, lba, uba, lbd, ubd`` (nonzeros of h, a)."""
    outputs = problem.sqp.point(sqp.x, sqp._point.inputs[1], sqp.lam_x, sqp.lam_g, sqp.lbx, sqp.ubx)
    return [np.asarray(ca.DM(m).nonzeros(), dtype=float) for m in outputs[4:11]]


@pytest.mark.skipif(kkt_library() is None, reason="the L D L' step needs a C compiler")
def test_a_zero_pivot_of_the_ldl_step_is_solved_by_the_qr_step_not_qrqp(problem):
    sqp, data = recorded(problem, ZERO_PIVOT)
    matrices = qp_at(problem, sqp)
    marks = (data["lam_x"].copy(), data["lam_g"].copy())
    accepted, d, *_ = KktStep(kkt_library(), problem.sqp.kkt, (*matrices, *marks))()
    assert accepted[0] == 0 and not np.isfinite(d).any()  # the breakdown: every value NaN
    h, q, a, *bounds = matrices
    H, A = ca.DM(problem.sqp.point.sparsity_out(4), h), ca.DM(problem.sqp.point.sparsity_out(6), a)
    qr = problem.sqp.step(H, q, A, *bounds, *marks)
    assert float(qr[0]) == 1.0  # the marked set is the QP's: CasADi's QR step solves it
    qrqp = problem.sqp.qp(h=H, g=q, a=A, lba=bounds[0], uba=bounds[1], lbx=bounds[2], ubx=bounds[3], lam_x0=marks[0], lam_a0=marks[1])
    assert np.abs(np.asarray(qr[1]).ravel() - np.asarray(qrqp["x"]).ravel()).max() < 1e-6
    result = sqp.solve()
    # Before: the same iteration, its QP by qrqp (qp_solves 1).
    assert result.converged and result.iterations == 1 and result.qp_solves == 0 and result.updates == 1
    x, objective = ipopt_solution(problem, data)
    assert np.abs(sqp.x - x).max() < 1e-6 and result.objective == pytest.approx(objective, rel=1e-9)
