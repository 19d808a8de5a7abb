"""Full-step SQP with the exact Hessian: one QP step per iteration.

Iteration ``k`` linearises the constraints and takes the Hessian of the Lagrangian
``f + lam_g' g`` at ``(x_k, lam_g_k)``, solves

    min_d  d' H d / 2 + grad f' d   s.t.  lbg - g <= A d <= ubg - g,  lbx - x <= d <= ubx - x

warm-started from the current multipliers, and moves to ``x_k + d`` with the QP's
multipliers. The QP is first solved on the active set the current multipliers mark
(:mod:`emato_sumo.planning.active_set_step`, one sparse QR solve, accepted only when it is
the QP's solution); when that active set is wrong, CasADi's active-set solver ``qrqp`` solves
it. The loop stops when the point is feasible to ``tol_pr`` (:func:`relative_violation`) and
the gradient of the Lagrangian is below ``tol_du`` (infinity norm). These are the iterates
of CasADi's ``sqpmethod`` with an exact Hessian and no line search; the loop runs here
instead because an iteration is then two or three calls on numpy buffers (one compiled
function for everything at the current point, the compiled predicted step, the QP solver
when needed) with nothing converted or recorded in between.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from emato_sumo.planning.active_set_step import active_set_step
from emato_sumo.planning.buffered import BoundFunction


def relative_violation(x: ca.SX, g: ca.SX, lbx: ca.SX, ubx: ca.SX, lbg: ca.DM, ubg: ca.DM) -> ca.SX:
    """The largest bound or constraint violation, each relative to ``1 + |bound|`` (0 when
    every bound holds; solvers relax bounds proportionally)."""
    excess = ca.vertcat(  # -inf where unbounded
        (lbx - x) / (1 + ca.fabs(lbx)), (x - ubx) / (1 + ca.fabs(ubx)),
        (lbg - g) / (1 + ca.fabs(lbg)), (g - ubg) / (1 + ca.fabs(ubg)), 0,
    )
    return ca.mmax(excess)


MIN_ACCEPTANCE = 0.6  # share of accepted predictions below which they are only probed
ACCEPTANCE_WEIGHT = 0.05  # of the latest attempt in the running average
PROBE_INTERVAL = 10  # iterations per attempt while the predictions are only probed
PROBE_WEIGHT = 1 - (1 - ACCEPTANCE_WEIGHT) ** PROBE_INTERVAL  # a probe stands for the iterations it samples


@dataclass(frozen=True)
class NewtonSqpResult:
    """How a solve ended: converged or not, after ``iterations`` QP steps (``qp_solves`` of
    them by the active-set QP solver, the others on the predicted active set), at objective
    ``objective`` with the :func:`relative_violation` ``violation``; ``qp_failed`` when it
    stopped because the QP solver failed twice in a row."""

    converged: bool
    iterations: int
    objective: float
    violation: float
    qp_solves: int = 0
    qp_failed: bool = False

    @property
    def status(self) -> str:
        """A solver-style return status."""
        if self.converged:
            return "Solve_Succeeded"
        return "QP_Failed" if self.qp_failed else "Maximum_Iterations_Exceeded"


def qp_options(max_iter: int) -> dict:
    """Options of the active-set QP solver ``qrqp``: silent, failures reported in its stats."""
    return {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False, "max_iter": max_iter}


@dataclass(frozen=True)
class SqpFunctions:
    """The functions the SQP evaluates for one NLP, shared by every :class:`NewtonSqp` of it.

    ``point(x, p, lam_x, lam_g, lbx, ubx)``: everything an iteration needs at the current
    point in one call (the convergence measures, and the QP's matrices and step bounds as the
    QP solver reads them); ``step``: the step on the predicted active set
    (:func:`~emato_sumo.planning.active_set_step.active_set_step`); ``qp``: ``qrqp``.
    """

    point: ca.Function
    step: ca.Function
    qp: ca.Function

    @classmethod
    def symbolic(cls, name: str, nlp: dict, lbg: ca.DM, ubg: ca.DM, qp_max_iter: int) -> SqpFunctions:
        """The functions of the NLP ``{x, p, f, g}`` with constraint bounds ``lbg``, ``ubg``
        (uncompiled: :attr:`point` and :attr:`step` can be compiled and replaced)."""
        x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        lam_x, lam_g = ca.SX.sym("lam_x", x.numel()), ca.SX.sym("lam_g", g.numel())
        lbx, ubx = ca.SX.sym("lbx", x.numel()), ca.SX.sym("ubx", x.numel())
        jacobian = ca.jacobian(g, x)
        gradient = ca.gradient(f, x)
        hessian = ca.hessian(f + ca.dot(lam_g, g), x)[0]
        infeasibility = relative_violation(x, g, lbx, ubx, lbg, ubg)
        stationarity = ca.mmax(ca.fabs(gradient + ca.mtimes(jacobian.T, lam_g) + lam_x))
        point = ca.Function(f"{name}_point", [x, p, lam_x, lam_g, lbx, ubx],
                            [infeasibility, stationarity, f, g, hessian, gradient, jacobian, lbg - g, ubg - g, lbx - x, ubx - x])
        step = active_set_step(f"{name}_step", hessian.sparsity(), jacobian.sparsity())
        qp = ca.conic(f"{name}_qp", "qrqp", {"h": hessian.sparsity(), "a": jacobian.sparsity()}, qp_options(qp_max_iter))
        return cls(point, step, qp)


class NewtonSqp:
    """The SQP state of one solver user: buffers, and the running share of accepted
    predicted steps (see :meth:`_predicted_step`).

    :meth:`solve` starts from :attr:`x`, :attr:`lam_x`, :attr:`lam_g` (buffers the caller
    fills) with the variable bounds :attr:`lbx`, :attr:`ubx` and the parameters in
    ``parameters`` (the caller's buffer, read in place), and leaves the last iterate in the
    same buffers; :attr:`g` holds the constraint values there.
    """

    def __init__(self, functions: SqpFunctions, parameters: np.ndarray, max_iter: int, tol_pr: float, tol_du: float):
        self.max_iter, self.tol_pr, self.tol_du = max_iter, tol_pr, tol_du
        self.acceptance = 1.0  # running share of predicted steps accepted (see _predicted_step)
        self._skipped = 0
        self._point = BoundFunction(functions.point, {1: parameters})
        self.x, _, self.lam_x, self.lam_g, self.lbx, self.ubx = self._point.inputs
        *_, self.g, h, grad, a, lba, uba, lbd, ubd = self._point.outputs
        self._step = BoundFunction(functions.step, dict(enumerate((h, grad, a, lba, uba, lbd, ubd, self.lam_x, self.lam_g))))
        # QP inputs h, g, a, lba, uba, lbx, ubx, x0 (the step starts at 0), lam_x0, lam_a0.
        self._qp = BoundFunction(functions.qp, dict(enumerate((h, grad, a, lba, uba, lbd, ubd, np.zeros(self.x.size), self.lam_x, self.lam_g))))

    def solve(self) -> NewtonSqpResult:
        """Iterate from the point in the buffers until it converges, after ``max_iter`` QP
        steps, or when the QP solver fails twice in a row. (The last iterate of a failed QP
        is taken as the step: from a cold start it is often a good one. A second failure in a
        row means the iterates are stuck where the QP solver cannot solve the QP; each failure
        costs its full iteration cap.)"""
        iterations = qp_solves = failed_in_a_row = 0
        while True:
            infeasibility, stationarity, objective, *_ = self._point()
            converged = infeasibility[0] <= self.tol_pr and stationarity[0] <= self.tol_du
            if converged or iterations == self.max_iter or not np.isfinite(infeasibility[0] + stationarity[0]):
                return NewtonSqpResult(bool(converged), iterations, float(objective[0]), float(infeasibility[0]), qp_solves)
            predicted = self._predicted_step()
            if predicted is None:
                step, _, lam_g, lam_x = self._qp()
                qp_solves += 1
                failed_in_a_row = 0 if self._qp.stats()["success"] else failed_in_a_row + 1
                if failed_in_a_row == 2:
                    return NewtonSqpResult(False, iterations, float(objective[0]), float(infeasibility[0]), qp_solves, qp_failed=True)
            else:
                step, lam_g, lam_x = predicted
                failed_in_a_row = 0
            self.x += step
            self.lam_x[:], self.lam_g[:] = lam_x, lam_g
            iterations += 1

    def _predicted_step(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Step and multipliers on the active set the current multipliers mark, or ``None``
        when that is not the QP's solution (uncompiled, a singular system raises instead of
        returning NaN: also ``None``) or not tried.

        A rejected prediction costs a QR solve on top of the QP, which costs about two thirds
        of a warm qrqp solve (100 against 145 us here): predicting pays off above about 70 %
        acceptance. The prediction is therefore tried while :attr:`acceptance`, a running
        average over about ``1 / ACCEPTANCE_WEIGHT`` attempts, is at least ``MIN_ACCEPTANCE``
        (0.6 leaves fewer steps to qrqp on HWFET than 0.7: 1 839 against 2 083 of 10 126),
        and otherwise once in ``PROBE_INTERVAL`` iterations, which keeps the average current
        (car following on HWFET accepts about 87 %; the ablation's "efficiency" weights, whose
        active set changes nearly every step, about 14 %)."""
        probing = self.acceptance < MIN_ACCEPTANCE
        if probing and self._skipped < PROBE_INTERVAL - 1:
            self._skipped += 1
            return None
        self._skipped = 0
        try:
            accepted, step, lam_g, lam_x = self._step()
        except RuntimeError:
            accepted = (0.0,)
        verdict = bool(accepted[0])
        self.acceptance += (PROBE_WEIGHT if probing else ACCEPTANCE_WEIGHT) * (verdict - self.acceptance)
        return (step, lam_g, lam_x) if verdict else None
