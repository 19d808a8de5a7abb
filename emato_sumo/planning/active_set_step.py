"""The QP step on a predicted active set: one sparse QR solve instead of an active-set QP.

An SQP iteration solves

    min_d  d' H d / 2 + q' d   s.t.  lba <= A d <= uba,  lbd <= d <= ubd.

Warm-started from the previous iterate's multipliers, the QP's active set is nearly always
the one those multipliers mark: a bound or constraint whose multiplier is non-zero (CasADi's
sign convention: negative at the lower, positive at the upper bound) or whose two bounds are
equal. With that set fixed the QP's optimality conditions are one linear system in the step
and the constraint multipliers,

    inactive variable i:    (H d + A' lam_a)_i = -q_i      active variable i:    d_i = bound
    inactive constraint j:  lam_a_j = 0                     active constraint j:  (A d)_j = bound

(the rows of ``qrqp``'s KKT system, solved with the same sparse QR), after which the bound
multipliers are ``lam_x = -(H d + A' lam_a + q)`` on the active variables. When the solution
keeps every inactive bound and constraint (to ``PRIMAL_TOLERANCE``), every active multiplier
has the sign of its side (to ``DUAL_TOLERANCE``) and solves the system (residual), it satisfies
the QP's optimality conditions, i.e. it is the QP's solution; otherwise it is rejected and an
active-set QP solver runs. ``qrqp`` needs two factorisations of that system even when the
active set is right (one to take the step, one to confirm convergence); this needs one.
Like ``qrqp``, it takes the QP to be convex on the active set (the conditions checked are
first-order ones).
"""

from __future__ import annotations

import casadi as ca

PRIMAL_TOLERANCE = 1e-8  # bound and constraint violation [their units], as qrqp's constr_viol_tol
DUAL_TOLERANCE = 1e-8  # wrong-sign multiplier, as qrqp's dual_inf_tol
RESIDUAL_TOLERANCE = 1e-9  # of the linear system, relative to 1 + its largest right-hand side


def active_set_step(name: str, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity) -> ca.Function:
    """``name(h, q, a, lba, uba, lbd, ubd, lam_x, lam_a) -> (accepted, d, lam_a_step, lam_x_step)``
    for QPs with these sparsities of ``H`` (full, symmetric) and ``A``: the step on the active
    set the multipliers mark, ``accepted`` = 1 when it is the QP's solution (see module doc)."""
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
        return ca.logic_or(lam != 0, fixed), (1 - fixed) * ca.sign(lam), ca.if_else(lam > 0, high, low)

    active_x, side_x, bound_x = held(lam_x, lbd, ubd)
    active_a, side_a, bound_a = held(lam_a, lba, uba)
    at = a.T
    # Rows of [H A'; A 0] kept where the optimality condition applies, identity rows elsewhere.
    unit = ca.vertcat(active_x, 1 - active_a)
    kkt = ca.mtimes(ca.diag(1 - unit), ca.blockcat([[h, at], [a, ca.MX(na, na)]])) + ca.diag(unit)
    rhs = ca.vertcat(ca.if_else(active_x, bound_x, -q), ca.if_else(active_a, bound_a, 0))  # no 0 * inf
    z = ca.solve(kkt, rhs, "qr")
    d = z[:nx]
    lam_a_step = active_a * z[nx:]  # exact zeros off the active set: any non-zero reads as active
    lam_x_step = -active_x * (ca.mtimes(h, d) + q + ca.mtimes(at, lam_a_step))
    ad = ca.mtimes(a, d)
    primal = ca.mmax(ca.vertcat(ca.fmax(lbd - d, d - ubd), ca.fmax(lba - ad, ad - uba)))  # 0 on the active set
    dual = ca.mmax(ca.vertcat(-side_x * lam_x_step, -side_a * lam_a_step))
    residual = ca.norm_inf(ca.mtimes(kkt, z) - rhs)
    # mmax and norm_inf skip NaN: the sum carries any NaN or infinity into the verdict.
    finite = ca.fabs(ca.sum1(z) + ca.sum1(lam_x_step) + residual) < ca.inf
    accepted = finite * (primal <= PRIMAL_TOLERANCE) * (dual <= DUAL_TOLERANCE) * (residual <= RESIDUAL_TOLERANCE * (1 + ca.norm_inf(rhs)))
    return ca.Function(name, inputs, [accepted, d, lam_a_step, lam_x_step], list(labels), ["accepted", "d", "lam_a_step", "lam_x_step"])
