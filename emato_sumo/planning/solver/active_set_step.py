"""The QP step on a given active set: one sparse QR solve, and the next active set to try.

An SQP iteration solves

    min_d  d' H d / 2 + q' d   s.t.  lba <= A d <= uba,  lbd <= d <= ubd.

Warm-started from the previous iterate's multipliers, the QP's active set is nearly always
the one those multipliers mark: a bound or constraint whose multiplier is non-zero (CasADi's
sign convention: negative at the lower, positive at the upper bound) or whose two bounds are
equal, except that a row whose variables are all held is not (the bounds hold it; holding
it too makes the system singular). With that set fixed the QP's optimality conditions are one linear system in the step
and the constraint multipliers,

    inactive variable i:    (H d + A' lam_a)_i = -q_i      active variable i:    d_i = bound
    inactive constraint j:  lam_a_j = 0                     active constraint j:  (A d)_j = bound

(the rows of ``qrqp``'s KKT system, solved with the same sparse QR), after which the bound
multipliers are ``lam_x = -(H d + A' lam_a + q)`` on the active variables. When the solution
keeps every inactive bound and constraint (to ``PRIMAL_TOLERANCE``), every active multiplier
has the sign of its side (to ``DUAL_TOLERANCE``) and solves the system (residual), it satisfies
the QP's optimality conditions, i.e. it is the QP's solution (``accepted``). Otherwise the next
active set to try is returned, a primal-dual active-set update: inactive bounds and rows the
step violates become active on the violated side, active ones whose multiplier has the wrong
sign are released. ``qrqp`` needs two factorisations of that system even when the active set
is right (one to take the step, one to confirm convergence); this needs one. Like ``qrqp``,
it takes the QP to be convex on the active set (the conditions checked are first-order ones).

The SQP takes this step from its twin :mod:`emato_sumo.planning.solver.kkt_step` (the same
verdicts and marks from a sparse ``L D L'`` in C, about three times faster) wherever a C
compiler is at hand; this one is the reference the twin is tested against and the step
without a compiler. (Measured and dropped: a straight-line ``L D L'`` generated as CasADi
expressions, whose 4 MB of C took a minute to compile and whose assembly cost more than the
factorisation saved; CasADi's own sparse ``ldl`` solver, which returns wrong results on these
matrices.)
"""

from __future__ import annotations

import casadi as ca

PRIMAL_TOLERANCE = 1e-8  # bound and constraint violation [their units], as qrqp's constr_viol_tol
DUAL_TOLERANCE = 1e-8  # wrong-sign multiplier, as qrqp's dual_inf_tol
RESIDUAL_TOLERANCE = 1e-9  # of the linear system, relative to 1 + its largest right-hand side


def active_set_step(name: str, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity) -> ca.Function:
    """``name(h, q, a, lba, uba, lbd, ubd, lam_x, lam_a) -> (accepted, d, lam_a_step, lam_x_step,
    next_lam_x, next_lam_a)`` for QPs with these sparsities of ``H`` (full, symmetric) and
    ``A``: the step on the active set the marks ``lam_x``, ``lam_a`` give, ``accepted`` = 1 when
    it is the QP's solution, else the marks of the next active set to try (see module doc)."""
    nx, na = h_sparsity.size1(), a_sparsity.size1()
    labels = ("h", "q", "a", "lba", "uba", "lbd", "ubd", "lam_x", "lam_a")
    shapes = (h_sparsity, nx, a_sparsity, na, na, nx, nx, nx, na)
    # Matrix operations throughout: the generated code is loops (it compiles in seconds;
    # element-wise expressions of the 3 000 KKT entries take gcc half a minute).
    inputs = [ca.MX.sym(label, shape) for label, shape in zip(labels, shapes, strict=True)]
    h, q, a, lba, uba, lbd, ubd, lam_x, lam_a = inputs

    def held(lam: ca.MX, low: ca.MX, high: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """Active (1/0); the side held, +1 upper, -1 lower, 0 both (equal bounds) or inactive;
        the bound held."""
        fixed = low == high
        active = ca.logic_or(lam != 0, fixed)
        return active, (1 - fixed) * ca.sign(lam), ca.if_else(active, ca.if_else(lam > 0, high, low), 0)

    active_x, side_x, bound_x = held(lam_x, lbd, ubd)
    # A row whose variables are all held is held by them: holding it too would make the
    # system singular (the start stage's force balance with traction and brake at zero).
    has_free = ca.mtimes(ca.fabs(a), 1 - active_x) > 0
    active_a, side_a, bound_a = held(lam_a * has_free, ca.if_else(has_free, lba, -ca.inf), ca.if_else(has_free, uba, ca.inf))
    at = a.T
    # Rows of [H A'; A 0] kept where the optimality condition applies, identity rows elsewhere.
    unit = ca.vertcat(active_x, 1 - active_a)
    kkt = ca.mtimes(ca.diag(1 - unit), ca.blockcat([[h, at], [a, ca.MX(na, na)]])) + ca.diag(unit)
    rhs = ca.vertcat(ca.if_else(active_x, bound_x, -q), bound_a)  # bounds are 0 where inactive: no 0 * inf
    z = ca.solve(kkt, rhs, "qr", {"eps": 0.0})  # singular (a wrong active set): NaN, not an error
    d = z[:nx]
    lam_a_step = active_a * z[nx:]  # exact zeros off the active set: any non-zero reads as active
    lam_x_step = -active_x * (ca.mtimes(h, d) + q + ca.mtimes(at, lam_a_step))
    ad = ca.mtimes(a, d)
    below_x, above_x = ca.if_else(active_x, 0, lbd - d), ca.if_else(active_x, 0, d - ubd)  # > 0: violated
    below_a, above_a = ca.if_else(active_a, 0, lba - ad), ca.if_else(active_a, 0, ad - uba)
    primal = ca.mmax(ca.vertcat(below_x, above_x, below_a, above_a))
    wrong_x, wrong_a = -side_x * lam_x_step, -side_a * lam_a_step  # > 0: the multiplier pulls the wrong way
    dual = ca.mmax(ca.vertcat(wrong_x, wrong_a))
    residual = ca.norm_inf(ca.mtimes(kkt, z) - rhs)
    # mmax and norm_inf skip NaN: the sum carries any NaN or infinity into the verdict.
    finite = ca.fabs(ca.sum1(z) + ca.sum1(lam_x_step) + residual) < ca.inf
    accepted = finite * (primal <= PRIMAL_TOLERANCE) * (dual <= DUAL_TOLERANCE) * (residual <= RESIDUAL_TOLERANCE * (1 + ca.norm_inf(rhs)))

    def next_marks(step_lam: ca.MX, wrong: ca.MX, below: ca.MX, above: ca.MX) -> ca.MX:
        """Keep active marks of the right sign, release the wrong ones, hold what the step violates."""
        kept = ca.if_else(wrong > DUAL_TOLERANCE, 0, step_lam)
        return ca.if_else(below > PRIMAL_TOLERANCE, -1, ca.if_else(above > PRIMAL_TOLERANCE, 1, kept))

    outputs = [accepted, d, lam_a_step, lam_x_step, next_marks(lam_x_step, wrong_x, below_x, above_x),
               next_marks(lam_a_step, wrong_a, below_a, above_a)]
    return ca.Function(name, inputs, outputs, list(labels), ["accepted", "d", "lam_a_step", "lam_x_step", "next_lam_x", "next_lam_a"])
