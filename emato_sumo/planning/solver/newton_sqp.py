"""Full-step SQP with the exact Hessian: one QP step per iteration.

Iteration ``k`` linearises the constraints and takes the Hessian of the Lagrangian
``f + lam_g' g`` at ``(x_k, lam_g_k)``, solves

    min_d  d' H d / 2 + grad f' d   s.t.  lbg - g <= A d <= ubg - g,  lbx - x <= d <= ubx - x

warm-started from the current multipliers, and moves to ``x_k + d`` with the QP's
multipliers. The loop stops when the point is feasible to ``tol`` (:func:`relative_violation`)
and the gradient of the Lagrangian is below ``tol`` (infinity norm). These are the iterates of
CasADi's ``sqpmethod`` with an exact Hessian and no line search.

How the QP is solved (:mod:`emato_sumo.planning.solver.active_set_step`): first on the active set
the current multipliers mark, with one solve of its KKT system; when that set is not the QP's
(the step leaves a bound or a multiplier has the wrong sign), on the set a primal-dual update
gives, at most ``ACTIVE_SET_UPDATES`` times; then, where a C compiler is at hand, by a
homotopy of such steps from the current iterate (one change per step, at the first bound or
multiplier sign the way to the set's solution meets, at most ``HOMOTOPY_STEPS`` steps, given
up when it solves on one active set for the ``HOMOTOPY_VISITS``-th time: it cycles); only
when those do not find the solution does CasADi's active-set solver ``qrqp`` solve it. The
steps are the sparse ``L D L'`` steps in C (:mod:`emato_sumo.planning.solver.kkt_step`), or without a
compiler CasADi's QR steps (:class:`UpdatedStep`). Where the ``L D L'`` meets a zero pivot on
the marked set (its step is not finite: a held row eliminated before the variables it couples,
the ``1 / REGULARIZATION`` terms cancelling; EMATO-B at the truck's top speed), the QR step
and its updates try that set before ``qrqp``. Each iteration is one compiled call
(``point``: the convergence measures and the QP's matrices at the current point) and the QP's
steps.

Why the homotopy may take up to 200 steps (docs/method.md 5.7, "Slow solves", with the
counts): the QPs of the step after a 1 Hz drive-cycle sample (the warm start far off) need up
to about 160; ``qrqp``'s "successful" results on them violate the QP's constraints (the
Hessian is indefinite there), and with the cap at 25 those solves ran to the iteration cap and
IPOPT rescued them (EMATO-B, truck, seven cycles: 74 rescues on the flat road, 6 now). A
line search on an l1 merit was measured and dropped: it made those counts worse.

Measured on the closed loops of ``benchmarks/solver.py`` (truck, 200 steps per case; steps on
sets per solve, iterations included): with the ``acc_2024`` weights EMATO-R takes 1.57 on
average, with the ``jerk`` and ``general`` weights, whose active sets move by a few bounds
every step, 1.8-1.9. With the fuel-only ``efficiency`` weights the QPs are nearly linear
programs: on a wrong active set the step runs far along directions only the Tikhonov term
prices and the updates then hold nearly every bound; before the homotopy qrqp (0.75-1.2 ms a
QP) was needed in about two of three EMATO-R solves, now in none (5.0 steps per solve). The
homotopy alone (no updates first) took 9-15 steps per solve with the ``jerk`` and ``general``
weights and left about a quarter of their QPs to qrqp. EMATO-B with the ``efficiency`` weights
still needs qrqp in 17 of 200 solves (6 then rescued by IPOPT; 11.9 steps per solve).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from emato_sumo.planning.solver.active_set_step import active_set_step
from emato_sumo.planning.solver.buffered import BoundFunction
from emato_sumo.planning.solver.kkt_step import KktPattern, KktStep, kkt_library

ACTIVE_SET_UPDATES = 4  # primal-dual updates of one QP's marked active set, then the homotopy (or, without it, qrqp)
HOMOTOPY_STEPS = 200  # steps of one QP's homotopy (the LDL' step in C) before qrqp solves it (see the module doc)
HOMOTOPY_VISITS = 3  # the homotopy gives up (qrqp follows) when it solves on one active set this many times: it cycles


def relative_violation(x: ca.SX, g: ca.SX, lbx: ca.SX, ubx: ca.SX, lbg: ca.DM, ubg: ca.DM) -> ca.SX:
    """The largest bound or constraint violation, each relative to ``1 + |bound|`` (0 when
    every bound holds; solvers relax bounds proportionally)."""
    excess = ca.vertcat(  # -inf where unbounded
        (lbx - x) / (1 + ca.fabs(lbx)), (x - ubx) / (1 + ca.fabs(ubx)),
        (lbg - g) / (1 + ca.fabs(lbg)), (g - ubg) / (1 + ca.fabs(ubg)), 0,
    )
    return ca.mmax(excess)


@dataclass(frozen=True)
class NewtonSqpResult:
    """How a solve ended: converged or not, after ``iterations`` QP steps (``updates`` of the
    active set in all, ``qp_solves`` by qrqp), at objective ``objective`` with the
    :func:`relative_violation` ``violation``; ``qp_failed`` when it stopped because qrqp
    failed twice in a row."""

    converged: bool
    iterations: int
    objective: float
    violation: float
    updates: int = 0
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

    ``point(x, p, lam_x, lam_g, lbx, ubx) -> (infeasibility, stationarity, f, g, h, grad, a,
    lba, uba, lbd, ubd)``: the convergence measures at the point and the QP's matrices and
    step bounds (as the QP solver reads them); ``step``: the step on a marked active set
    (:func:`~emato_sumo.planning.solver.active_set_step.active_set_step`), ``kkt``: the pattern of its
    ``L D L'`` twin (:mod:`emato_sumo.planning.solver.kkt_step`); ``qp``: ``qrqp``.
    """

    point: ca.Function
    step: ca.Function
    kkt: KktPattern
    qp: ca.Function
    tolerance: float

    @classmethod
    def symbolic(cls, name: str, nlp: dict, lbg: ca.DM, ubg: ca.DM, qp_max_iter: int, tolerance: float) -> SqpFunctions:
        """The functions of the NLP ``{x, p, f, g}`` with constraint bounds ``lbg``, ``ubg``
        (uncompiled: :attr:`point` can be compiled and replaced)."""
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
        return cls(point, step, KktPattern.of(hessian.sparsity(), jacobian.sparsity()), qp, tolerance)


class NewtonSqp:
    """The SQP state of one solver user: its buffers.

    :meth:`solve` starts from :attr:`x`, :attr:`lam_x`, :attr:`lam_g` (buffers the caller
    fills) with the variable bounds :attr:`lbx`, :attr:`ubx` and the parameters in
    ``parameters`` (the caller's buffer, read in place), and leaves the last iterate in the
    same buffers; :attr:`g` holds the constraint values there.
    """

    def __init__(self, functions: SqpFunctions, parameters: np.ndarray, max_iter: int):
        self.max_iter, self.tolerance = max_iter, functions.tolerance
        self._point = BoundFunction(functions.point, {1: parameters})
        self.x, _, self.lam_x, self.lam_g, self.lbx, self.ubx = self._point.inputs
        self._measures = self._point.outputs[:3]
        self.g, h, grad, a, lba, uba, lbd, ubd = self._point.outputs[3:]
        matrices = (h, grad, a, lba, uba, lbd, ubd)
        self._marks = (np.zeros(self.x.size), np.zeros(self.g.size))
        library = kkt_library()
        qr_step = UpdatedStep(BoundFunction(functions.step, dict(enumerate((*matrices, *self._marks)))), self._marks)
        if library is None:
            self._step, self._qr_step = qr_step, None
        else:
            self._step, self._qr_step = KktStep(library, functions.kkt, (*matrices, *self._marks)), qr_step
        # QP inputs h, g, a, lba, uba, lbx, ubx, x0 (the step starts at 0), lam_x0, lam_a0.
        self._qp = BoundFunction(functions.qp, dict(enumerate((*matrices, np.zeros(self.x.size), self.lam_x, self.lam_g))))

    def solve(self) -> NewtonSqpResult:
        """Iterate from the point in the buffers until it converges, after ``max_iter`` QP
        steps, or when qrqp fails twice in a row. (The last iterate of a failed qrqp solve is
        taken as the step: from a cold start it is often a good one. A second failure in a row
        means the iterates are stuck where the QP solver cannot solve the QP; each failure
        costs its full iteration cap.)"""
        iterations = updates = qp_solves = failed_in_a_row = 0
        while True:
            self._point()
            infeasibility, stationarity, objective = (float(m[0]) for m in self._measures)
            converged = infeasibility <= self.tolerance and stationarity <= self.tolerance
            if converged or iterations == self.max_iter or not np.isfinite(infeasibility + stationarity):
                return NewtonSqpResult(converged, iterations, objective, infeasibility, updates, qp_solves)
            step, lam_g, lam_x, tries = self._active_set_step()
            updates += tries
            if step is None:
                step, _, lam_g, lam_x = self._qp()
                qp_solves += 1
                failed_in_a_row = 0 if self._qp.stats()["success"] else failed_in_a_row + 1
                if failed_in_a_row == 2:
                    return NewtonSqpResult(False, iterations, objective, infeasibility, updates, qp_solves, qp_failed=True)
            else:
                failed_in_a_row = 0
            self.x += step
            self.lam_x[:], self.lam_g[:] = lam_x, lam_g
            iterations += 1

    def _active_set_step(self) -> tuple[np.ndarray | None, np.ndarray, np.ndarray, int]:
        """The QP's step and multipliers ``(d, lam_g, lam_x)`` from the active set the current
        multipliers mark (``d`` is ``None`` when the active-set steps did not find the QP's
        solution), and the number of active-set changes made."""
        self._marks[0][:], self._marks[1][:] = self.lam_x, self.lam_g
        (accepted, d, lam_a, lam_x, _, _), steps = self._step.solve(ACTIVE_SET_UPDATES, HOMOTOPY_STEPS, HOMOTOPY_VISITS)
        if not accepted[0] and self._qr_step is not None and not np.isfinite(d).all():
            # The L D L' met a zero pivot on the marked set (module doc): CasADi's QR step and its updates.
            self._marks[0][:], self._marks[1][:] = self.lam_x, self.lam_g
            (accepted, d, lam_a, lam_x, _, _), more = self._qr_step.solve(ACTIVE_SET_UPDATES, HOMOTOPY_STEPS, HOMOTOPY_VISITS)
            steps += more
        return (d if accepted[0] else None), lam_a, lam_x, steps - 1


class UpdatedStep:
    """The QP by CasADi's step (:func:`~emato_sumo.planning.solver.active_set_step.active_set_step`,
    the path without a C compiler) on the marked active set and primal-dual updates of it:
    :meth:`solve` has the interface of :meth:`~emato_sumo.planning.solver.kkt_step.KktStep.solve`,
    without the homotopy."""

    def __init__(self, step: BoundFunction, marks: tuple[np.ndarray, np.ndarray]):
        self._step, self._marks = step, marks

    def solve(self, max_updates: int, max_steps: int, max_visits: int) -> tuple[list[np.ndarray], int]:
        """The outputs of the last step (``accepted`` = 1: the QP's solution) and the steps
        taken: at most ``max_updates`` updates (``max_steps`` and ``max_visits``, the
        homotopy's, are not used)."""
        outputs, steps = self._step(), 1
        while not outputs[0][0] and steps <= max_updates and np.isfinite(outputs[1]).all():
            self._marks[0][:], self._marks[1][:] = outputs[4], outputs[5]  # the next marks
            outputs, steps = self._step(), steps + 1
        return outputs, steps
