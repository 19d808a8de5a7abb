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

from emato_sumo.planning.solver import newton_sqp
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


# NYCC, the 4th SQP solve (hard end targets, acc_combined.yaml as it is now): a stop the ego
# cannot make; the first QP's homotopy falls into a cycle of two active sets at its 57th step
# and, before the homotopy gave up on cycles, ran to its 200-step cap (204 steps on sets).
CYCLE = "nycc_truck_b_cycle.npz"


@pytest.fixture(scope="module")
def hard_end_problem(truck):
    return nlp_problem(truck, Variant.B, 50, 0.1, SolverSettings(), elastic_end=False)


def first_qp_step(problem, name: str) -> tuple[KktStep, tuple[np.ndarray, np.ndarray], dict]:
    """The L D L' step on the first QP of the recorded solve ``name``, and its marks' buffers."""
    sqp, data = recorded(problem, name)
    marks = (data["lam_x"].copy(), data["lam_g"].copy())
    return KktStep(kkt_library(), problem.sqp.kkt, (*qp_at(problem, sqp), *marks)), marks, data


def solve_from_marks(step: KktStep, marks: tuple[np.ndarray, np.ndarray], data: dict, max_visits: int) -> tuple[list[np.ndarray], int]:
    """``step.solve`` from the recorded multipliers (the SQP's limits), outputs copied."""
    marks[0][:], marks[1][:] = data["lam_x"], data["lam_g"]
    outputs, steps = step.solve(newton_sqp.ACTIVE_SET_UPDATES, newton_sqp.HOMOTOPY_STEPS, max_visits)
    return [o.copy() for o in outputs], steps


@pytest.mark.skipif(kkt_library() is None, reason="the homotopy needs a C compiler")
def test_a_cycling_homotopy_gives_up_at_the_third_visit_of_a_set(hard_end_problem):
    step, marks, data = first_qp_step(hard_end_problem, CYCLE)
    outputs, steps = solve_from_marks(step, marks, data, 0)
    assert outputs[0][0] == 0 and steps == 204  # without the test: the cap (1 + 4 updates + 199 homotopy steps)
    # Two sets in turn from the 57th step: each more visit allowed costs two steps.
    visits_steps = {visits: solve_from_marks(step, marks, data, visits)[1] for visits in (2, 3, 4)}
    assert visits_steps == {2: 59, 3: 61, 4: 63}
    outputs, _ = solve_from_marks(step, marks, data, newton_sqp.HOMOTOPY_VISITS)
    assert outputs[0][0] == 0 and np.isfinite(outputs[1]).all()  # not solved, finite: qrqp follows, as at the cap


@pytest.mark.skipif(kkt_library() is None, reason="the homotopy needs a C compiler")
def test_giving_up_a_cycling_homotopy_leaves_the_sqp_iterates_unchanged(hard_end_problem, monkeypatch):
    runs = []
    for visits in (newton_sqp.HOMOTOPY_VISITS, 0):  # 0: the homotopy runs to its cap, as before
        monkeypatch.setattr(newton_sqp, "HOMOTOPY_VISITS", visits)
        sqp, _ = recorded(hard_end_problem, CYCLE)
        runs.append((sqp.solve(), sqp.x.copy(), sqp.lam_x.copy(), sqp.lam_g.copy()))
    (given_up, *point), (capped, *capped_point) = runs
    # Both QPs of the solve cycle and go to qrqp, which fails on them: a failed solve either way.
    assert capped.status == given_up.status == "QP_Failed" and capped.qp_solves == given_up.qp_solves == 2
    assert (capped.updates, given_up.updates) == (406, 135)
    assert (given_up.iterations, given_up.objective, given_up.violation) == (capped.iterations, capped.objective, capped.violation)
    for ours, theirs in zip(point, capped_point, strict=True):
        np.testing.assert_array_equal(ours, theirs)


@pytest.mark.skipif(kkt_library() is None, reason="the homotopy needs a C compiler")
def test_the_cycle_test_leaves_a_long_solved_homotopy_alone(problem):
    step, marks, data = first_qp_step(problem, CAP)
    (with_test, steps), (without, steps_without) = (solve_from_marks(step, marks, data, visits) for visits in (newton_sqp.HOMOTOPY_VISITS, 0))
    assert with_test[0][0] == 1 and steps == steps_without == 93  # steps on sets, updates included
    for ours, theirs in zip(with_test, without, strict=True):
        np.testing.assert_array_equal(ours, theirs)
