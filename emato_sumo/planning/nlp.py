"""The EMATO nonlinear program, built once and re-solved with new parameters and warm starts.

The problem (docs/method.md section 5) over ``k = 0 .. N-1`` samples of ``dt``:

    minimise  w_v sum (V - v_ref)^2 + w_a sum A^2 + w_b sum B^2 + w_j sum J^2
              + w_f sum_k f_r(V_k, U_k) / D  [+ rho sum sigma]
    subject to  A = U - B - a_r(V, theta),  V+ = V + A dt,  S+ = S + V dt + A dt^2/2,
                A+ = A + J dt,  bounds on V, A, J, U, B,  start and end values,
                [ d_min - sigma <= SL - S <= d_min + d_max + sigma,  sigma >= 0 ]

with ``theta_k`` the slope at the predicted positions (a parameter, paper Remark 1), ``SL``
the predicted leader, ``D = S_(N-1) - S_0`` the planned distance. This is the reference's
objective, which produced the paper's numbers; the paper's Eq. (objective) writes the fuel
term as the integral of ``f_r / v``, the reference as the sum of rates over the planned
distance (that integral per metre without the ``dt`` factor).

How it is written down, for speed (the problem is the same):

* decision variables per stage, stage-interleaved so every matrix is banded: position ``S``,
  speed ``V``, apparent acceleration ``A``, jerk ``J``, traction ``U``, brake ``B``, the
  cumulative fuel-rate sum ``F`` (so the ratio term ``w_f F_(N-1) / D`` couples only the
  last stage; a plain sum over all stages divided by ``S_(N-1)`` would fill the QP's
  factorisation) and, with a gap constraint, the gap slack ``sigma``;
* start and end values are variable bounds;
* ``D`` is smoothed below about a metre, ``D = (d + sqrt(d^2 + 1)) / 2``, so a standstill
  plan keeps a finite objective (a relative change below 3e-5 once d > 100 m);
* the minimum (and maximum) gap is soft: a non-negative slack with an exact L1 penalty
  (decision 9), so the problem stays feasible when the gap is already below ``d_min``;
* ``J_(N-1)`` appears only in the objective (it goes to zero), as in the reference;
* a Tikhonov term ``1e-6 sum (U^2 + B^2 + J^2)`` keeps the optimum unique when a weight set
  leaves variables without cost (the ablation's "Jerk" set prices neither U nor B, so any
  split U = B + const is optimal; "Efficiency" leaves the last jerk free); against the
  paper's weights it changes the objective by about 1e-7 relative.

Variants (:class:`Variant`): ``B`` end S, V, A fixed; ``R`` end S within a tolerance; ``V`` no
end constraint, start acceleration free; ``FRENET`` end S, V, A fixed, no gap; ``PNG`` end S,
V fixed, end A free, no gap.

Solvers: ``sqp`` (full-step SQP with the exact Hessian and CasADi's ``qrqp`` active-set QP
solver, primal and dual warm starts, compiled functions: :mod:`emato_sumo.planning.newton_sqp`;
the default) and ``ipopt``. The first (cold) solve, and any solve the fast solver fails, is
made by IPOPT.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from emato_sumo.planning.buffered import BoundFunction
from emato_sumo.planning.compiled import compiled_functions
from emato_sumo.planning.newton_sqp import (
    NewtonSqp,
    NewtonSqpResult,
    relative_violation,
)
from emato_sumo.planning.types import EgoState, Plan
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.vehicles import VehicleModel, transition

log = logging.getLogger(__name__)

FIELDS = ("s", "v", "a", "j", "u", "b", "f")
DISTANCE_SMOOTHING_M = 1.0
DEFAULT_GAP_PENALTY = 1e4  # per metre of gap violation and sample (exact L1 penalty)
FEASIBILITY_TOLERANCE = 1e-6  # relative to 1 + |bound|
IPOPT_TOLERANCE = 1e-8
IPOPT_MAX_ITER = 500  # a rescue that needs more is of no use 0.1 s later (infeasible instances)
SOLVERS = ("sqp", "ipopt")
N_SCALARS = 8  # w_v, w_a, w_b, w_j, w_f, rho, gap_min, gap_max
N_BOUNDS = 9  # s0, v0, a0, then low/high of s, v, a at the last sample
MULTIPLIER_THRESHOLD = 1e-6
REGULARIZATION = 1e-6  # keeps the optimum unique when a weight set leaves U, B or J without cost


class Variant(str, enum.Enum):
    """Which boundary and gap constraints the NLP has."""

    B = "EMATO-B"
    R = "EMATO-R"
    V = "EMATO-V"
    FRENET = "FRENET"
    PNG = "PNG"

    @property
    def has_gap(self) -> bool:
        """Whether the problem keeps a gap to a predicted leader."""
        return self in (Variant.B, Variant.R, Variant.V)


@dataclass(frozen=True)
class NlpInstance:
    """Everything that changes between solves.

    ``slope_rad`` (N values) is the slope at the predicted positions, fixed during the solve.
    End values: ``end_s_m`` (B, R, FRENET, PNG; R accepts ``end_s_tolerance_m``),
    ``end_v_mps`` (B, FRENET, PNG), ``end_a_mps2`` (B, FRENET). Gap (B, R, V): the
    predicted leader positions ``leader_s_m`` (N values) and the gap band
    ``[gap_min_m, gap_max_m]`` [m]. ``v_ref_mps`` (N values) is the speed-tracking reference
    of the ``w_v`` term (zero when not given).
    """

    start: EgoState
    slope_rad: np.ndarray
    weights: ObjectiveWeights
    end_s_m: float | None = None
    end_s_tolerance_m: float = 0.0
    end_v_mps: float | None = None
    end_a_mps2: float | None = None
    leader_s_m: np.ndarray | None = None
    gap_min_m: float = 0.0
    gap_max_m: float = np.inf
    v_ref_mps: np.ndarray | None = None


@dataclass(frozen=True)
class SolveOutcome:
    """Result of one solver call: the primal solution ``x``, the values kept for the next
    warm start (``warm``: x, lam_x, lam_g, lbx, ubx) and the verdict (all numpy)."""

    success: bool
    status: str
    iterations: int
    x: np.ndarray
    objective: float
    violation: float
    warm: dict | None = None

    def active_bounds(self, tolerance: float = 1e-6) -> frozenset[int]:
        """Indices of the variable bounds the solution sits on (fixed variables excluded);
        ``-i - 1`` marks a lower bound, ``i`` an upper bound of variable ``i``."""
        lbx, ubx = self.warm["lbx"], self.warm["ubx"]
        free = lbx < ubx
        lower = np.flatnonzero(free & (self.x - lbx <= tolerance))
        upper = np.flatnonzero(free & (ubx - self.x <= tolerance))
        return frozenset((-lower - 1).tolist() + upper.tolist())


class SolverCall:
    """An NLP solver wrapped with the warm-start preparation and the check, on numpy buffers.

    Inputs ``(x, lam_x, lam_g, shift, use_duals, p)`` (``p`` is the caller's parameter
    buffer, read in place); outputs ``(x, lam_x, lam_g, lbx, ubx, f, violation)``.
    """

    def __init__(self, function: ca.Function, solver: ca.Function, parameters: np.ndarray):
        self.solver = solver
        self._call = BoundFunction(function, {5: parameters})
        self._memory = -1

    def set_start(self, x: np.ndarray, lam_x: np.ndarray | float, lam_g: np.ndarray | float, shift: bool, use_duals: bool) -> None:
        """The start point: primal and dual values, shifted one stage or not, duals used or not."""
        for array, value in zip(self._call.inputs[:5], (x, lam_x, lam_g, float(shift), float(use_duals)), strict=True):
            array[:] = value

    def evaluate(self) -> list[np.ndarray]:
        """Evaluate; the outputs are the buffers, overwritten by the next call."""
        return self._call()

    def solver_stats(self) -> dict:
        """The solver's statistics of the last evaluation (its memory slot inside the
        function is found on the first call)."""
        if self._memory >= 0:
            return self.solver.stats(self._memory)
        for candidate in range(8):
            try:
                stats = self.solver.stats(candidate)
            except RuntimeError:
                continue
            self._memory = candidate
            return stats
        return {}


class NewtonSqpCall:
    """:class:`NewtonSqp` behind the same preparation and check as :class:`SolverCall`."""

    def __init__(self, prepare: ca.Function, newton: NewtonSqp, parameters: np.ndarray):
        self.newton = newton
        # The preparation writes the start point and bounds straight into the SQP's buffers.
        starts = (newton.x, newton.lam_x, newton.lam_g, newton.lbx, newton.ubx)
        self._prepare = BoundFunction(prepare, {4: parameters}, dict(enumerate(starts)))
        self._use_duals = True
        self._objective, self._violation = np.zeros(1), np.zeros(1)
        self._result: NewtonSqpResult | None = None

    def set_start(self, x: np.ndarray, lam_x: np.ndarray | float, lam_g: np.ndarray | float, shift: bool, use_duals: bool) -> None:
        """The start point: primal and dual values, shifted one stage or not, duals used or not."""
        for array, value in zip(self._prepare.inputs[:4], (x, lam_x, lam_g, float(shift)), strict=True):
            array[:] = value
        self._use_duals = use_duals

    def evaluate(self) -> list[np.ndarray]:
        """Prepare, iterate, check; the outputs are buffers, overwritten by the next call."""
        self._prepare()
        newton = self.newton
        if not self._use_duals:
            newton.lam_x[:] = newton.lam_g[:] = 0.0
        self._result = newton.solve()
        self._objective[0], self._violation[0] = self._result.objective, self._result.violation
        return [newton.x, newton.lam_x, newton.lam_g, newton.lbx, newton.ubx, self._objective, self._violation]

    def solver_stats(self) -> dict:
        """Verdict, status and iterations of the last evaluation."""
        result = self._result
        return {"success": result.converged, "return_status": result.status, "iter_count": result.iterations}


class EmatoNlp:
    """One EMATO problem for a vehicle, horizon ``n`` samples of ``dt_s`` and a variant.

    Build once, then call :meth:`solve` every step with a new :class:`NlpInstance`. Warm
    starts (the previous solution shifted by one step, primal and dual) stay inside CasADi:
    one compiled call per solve shifts the warm start, sets the bounds, solves and measures
    the constraint violation; only the parameter vector crosses from numpy.
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        variant: Variant,
        n: int = 50,
        dt_s: float = 0.1,
        solver: str = "sqp",
        accel_bounds: tuple[float, float] | None = None,
        jerk_max: float | None = None,
        gap_penalty: float = DEFAULT_GAP_PENALTY,
        cold_solver: str = "ipopt",
    ):
        for value in (solver, cold_solver):
            if value not in SOLVERS:
                raise ValueError(f"unknown NLP solver {value!r}: allowed {', '.join(SOLVERS)}")
        if n < 3:
            raise ValueError("the horizon needs at least three samples")
        self.vehicle, self.variant, self.n, self.dt_s = vehicle, Variant(variant), n, dt_s
        self.solver_name, self.cold_solver = solver, cold_solver
        self.gap_penalty = gap_penalty
        self.fields = FIELDS + (("slack",) if self.variant.has_gap else ())
        self.nx = len(self.fields)
        limits = vehicle.limits
        self.accel_bounds = accel_bounds or limits.a_mps2
        self.jerk_max = limits.jerk_max_mps3 if jerk_max is None else jerk_max
        low = {"s": -np.inf, "v": limits.v_mps[0], "a": self.accel_bounds[0], "j": -self.jerk_max, "u": limits.a_traction_mps2[0], "b": limits.a_brake_mps2[0], "f": -np.inf, "slack": 0.0}
        high = {"s": np.inf, "v": limits.v_mps[1], "a": self.accel_bounds[1], "j": self.jerk_max, "u": limits.a_traction_mps2[1], "b": limits.a_brake_mps2[1], "f": np.inf, "slack": np.inf}
        self._stage_low = [low[f] for f in self.fields]
        self._stage_high = [high[f] for f in self.fields]
        self._nlp, self._lbg, self._ubg, rows_first = self._build()
        self._prepare, self._violation = self._helpers(rows_first)
        self._calls: dict[str, SolverCall | NewtonSqpCall] = {}
        self._warm: dict | None = None
        self._p_buffer = np.zeros(self.n_parameters)
        self.last_outcome: SolveOutcome | None = None
        self._call_function(self.solver_name)  # build (and compile) the configured solver now

    # -- construction -----------------------------------------------------------------------

    def index(self, field: str) -> slice:
        """Slice of the decision vector holding ``field`` at every stage."""
        return slice(self.fields.index(field), None, self.nx)

    @property
    def n_parameters(self) -> int:
        """Length of the parameter vector: slope, speed reference, [leader,] scalars, bounds."""
        return self.n * (3 if self.variant.has_gap else 2) + N_SCALARS + N_BOUNDS

    def _build(self) -> tuple[dict, ca.DM, ca.DM, int]:
        n, dt, veh = self.n, self.dt_s, self.vehicle
        x = ca.SX.sym("x", self.nx * n)
        col = {f: x[self.index(f)] for f in self.fields}
        S, V, A, J, U, B, F = (col[f] for f in FIELDS)
        p = ca.SX.sym("p", self.n_parameters)
        theta, v_ref = p[0:n], p[n : 2 * n]
        leader = p[2 * n : 3 * n] if self.variant.has_gap else None
        scalars = p[self.n_parameters - N_SCALARS - N_BOUNDS : self.n_parameters - N_BOUNDS]
        w_v, w_a, w_b, w_j, w_f, rho, gap_min, gap_max = (scalars[i] for i in range(N_SCALARS))
        s0 = p[self.n_parameters - N_BOUNDS]
        rows, lbg, ubg = [], [], []

        def row(expression: ca.SX, low: float, high: float) -> None:
            rows.append(expression)
            lbg.append(low)
            ubg.append(high)

        for k in range(n):
            if k > 0:
                s_next, v_next, a_next = transition(S[k - 1], V[k - 1], A[k - 1], J[k - 1], dt)
                row(V[k] - v_next, 0.0, 0.0)
                row(S[k] - s_next, 0.0, 0.0)
                row(A[k] - a_next, 0.0, 0.0)
            row(A[k] - U[k] + B[k] + veh.resistance(V[k], theta[k]), 0.0, 0.0)
            row(F[k] - (F[k - 1] if k > 0 else 0.0) - veh.fuel_rate(V[k], U[k]), 0.0, 0.0)
            if self.variant.has_gap:  # gap_min - sigma <= leader - S <= gap_max + sigma
                sigma = col["slack"][k]
                row(S[k] - sigma - leader[k] + gap_min, -np.inf, 0.0)
                row(S[k] + sigma - leader[k] + gap_max, 0.0, np.inf)
        distance = S[n - 1] - s0
        distance = 0.5 * (distance + ca.sqrt(distance * distance + DISTANCE_SMOOTHING_M**2))
        objective = (
            w_v * ca.sumsqr(V - v_ref) + w_a * ca.sumsqr(A) + w_b * ca.sumsqr(B) + w_j * ca.sumsqr(J)
            + w_f * F[n - 1] / distance
            + REGULARIZATION * (ca.sumsqr(U) + ca.sumsqr(B) + ca.sumsqr(J))
        )
        if self.variant.has_gap:
            objective += rho * ca.sum1(col["slack"])
        nlp = {"x": x, "p": p, "f": objective, "g": ca.vertcat(*rows)}
        return nlp, ca.DM(lbg), ca.DM(ubg), 4 if self.variant.has_gap else 2  # rows of stage 0

    def _helpers(self, rows_first: int) -> tuple[ca.Function, ca.Function]:
        """CasADi functions that keep the per-solve bookkeeping out of Python.

        ``prepare(x, lam_x, lam_g, shift, p) -> (x0, lam_x0, lam_g0, lbx, ubx)``: with
        ``shift = 1`` the previous solution moves one stage earlier (the last stage
        extrapolated by one transition with its own jerk, the fuel sum re-based) and so do the
        multipliers but those of the last two stages; the last
        ``N_BOUNDS`` parameters, start (s, v, a) and end bounds (s, v, a low/high), define the
        variable bounds; ``x0`` is clipped into them.
        ``violation(x, g, lbx, ubx)``: :func:`relative_violation`.
        """
        n, nx, dt = self.n, self.nx, self.dt_s
        ng = self._lbg.numel()
        x = ca.SX.sym("x", nx, n)  # column k = stage k
        lam_x = ca.SX.sym("lam_x", nx, n)
        lam_g = ca.SX.sym("lam_g", ng)
        shift = ca.SX.sym("shift")
        p = ca.SX.sym("p", self.n_parameters)
        q = p[self.n_parameters - N_BOUNDS :]
        s, v, a, j, f = (self.fields.index(k) for k in ("s", "v", "a", "j", "f"))
        last = ca.SX(x[:, n - 1])
        last[s], last[v], last[a] = transition(x[s, n - 1], x[v, n - 1], x[a, n - 1], x[j, n - 1], dt)
        last[f] = x[f, n - 1] + (x[f, n - 1] - x[f, n - 2])
        moved = ca.horzcat(x[:, 1:], last)
        moved[f, :] = moved[f, :] - x[f, 0]
        later = rows_first + 3
        # Multipliers move one stage earlier too, except on the last two stages, which keep
        # their own: what is active at the end of the horizon (the gap the fuel term presses
        # to d_min, the end target) moves with the end, not with time (10-17 % fewer QP
        # iterations in the EMATO-R and -V benchmark loops).
        row_map = (list(range(3 + rows_first, rows_first + later)) + list(range(rows_first + later, ng - later))
                   + list(range(ng - 2 * later, ng)))
        lam_x0 = ca.if_else(shift, ca.horzcat(lam_x[:, 1 : n - 1], lam_x[:, n - 2 :]), lam_x)
        x0 = ca.if_else(shift, moved, x)
        lam_g0 = ca.if_else(shift, lam_g[row_map], lam_g)
        # An active-set QP solver reads every non-zero multiplier as an active constraint;
        # interior-point results (IPOPT) carry tiny multipliers on inactive ones: drop them.
        lam_x0 = ca.if_else(ca.fabs(lam_x0) > MULTIPLIER_THRESHOLD, lam_x0, 0)
        lam_g0 = ca.if_else(ca.fabs(lam_g0) > MULTIPLIER_THRESHOLD, lam_g0, 0)
        lbx = ca.SX(ca.repmat(ca.DM(self._stage_low), 1, n))
        ubx = ca.SX(ca.repmat(ca.DM(self._stage_high), 1, n))
        fixed_start = ("s", "v") + (() if self.variant is Variant.V else ("a",))
        for i, field in enumerate(("s", "v", "a")):
            row = self.fields.index(field)
            if field in fixed_start:
                lbx[row, 0] = ubx[row, 0] = q[i]
            # End bounds inside the variable's own bounds (a leader's acceleration of
            # 2 + 1e-15 m/s^2 as an end target must not make lbx > ubx).
            low, high = lbx[row, n - 1], ubx[row, n - 1]
            lbx[row, n - 1] = ca.fmin(ca.fmax(q[3 + 2 * i], low), high)
            ubx[row, n - 1] = ca.fmax(ca.fmin(q[4 + 2 * i], high), low)
        x0 = ca.fmin(ca.fmax(x0, lbx), ubx)
        flat = lambda m: ca.reshape(m, -1, 1)  # noqa: E731 - column-major: stage after stage
        prepare = ca.Function(
            "emato_prepare", [flat(x), flat(lam_x), lam_g, shift, p], [flat(x0), flat(lam_x0), lam_g0, flat(lbx), flat(ubx)]
        )
        xs, gs, lo, hi = (ca.SX.sym(name, size) for name, size in (("x", nx * n), ("g", ng), ("lbx", nx * n), ("ubx", nx * n)))
        violation = ca.Function("emato_violation", [xs, gs, lo, hi], [relative_violation(xs, gs, lo, hi, self._lbg, self._ubg)])
        return tuple(compiled_functions([prepare, violation]))

    def _call_function(self, name: str) -> SolverCall | NewtonSqpCall:
        """Preparation, solve and check for solver ``name`` on numpy buffers (built on first use)."""
        if name not in self._calls:
            if name == "sqp":
                newton = NewtonSqp(f"emato_{self.variant.name.lower()}", self._nlp, self._lbg, self._ubg, self._p_buffer,
                                   SQP_MAX_ITER, SQP_TOLERANCE, SQP_TOLERANCE, QP_OPTIONS)
                self._calls[name] = NewtonSqpCall(self._prepare, newton, self._p_buffer)
                return self._calls[name]
            solver = _make_ipopt(name, self._nlp)
            xp, lxp = ca.MX.sym("x", self.nx * self.n), ca.MX.sym("lam_x", self.nx * self.n)
            lgp, shift, p = ca.MX.sym("lam_g", self._lbg.numel()), ca.MX.sym("shift"), ca.MX.sym("p", self.n_parameters)
            x0, lam_x0, lam_g0, lbx, ubx = self._prepare(xp, lxp, lgp, shift, p)
            use_duals = ca.MX.sym("use_duals")
            r = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg, lam_x0=use_duals * lam_x0, lam_g0=use_duals * lam_g0)
            call = ca.Function(
                f"emato_{name}_call",
                [xp, lxp, lgp, shift, use_duals, p],
                [r["x"], r["lam_x"], r["lam_g"], lbx, ubx, r["f"], self._violation(r["x"], r["g"], lbx, ubx)],
            )
            self._calls[name] = SolverCall(call, solver, self._p_buffer)
        return self._calls[name]

    # -- solving ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the warm start (the next solve is a cold one)."""
        self._warm = None

    def _parameters(self, inst: NlpInstance) -> None:
        """Write the parameter vector of ``inst`` into the buffer every solver call reads."""
        n = self.n
        p = self._p_buffer
        p[0:n] = inst.slope_rad
        p[n : 2 * n] = 0.0 if inst.v_ref_mps is None else inst.v_ref_mps
        if self.variant.has_gap:
            if inst.leader_s_m is None:
                raise ValueError(f"{self.variant.value} needs the predicted leader positions")
            p[2 * n : 3 * n] = inst.leader_s_m
        tail = self.n_parameters - N_SCALARS - N_BOUNDS
        p[tail : tail + N_SCALARS] = (*inst.weights.as_tuple(), self.gap_penalty, inst.gap_min_m, min(inst.gap_max_m, 1e9))
        p[tail + N_SCALARS :] = self._start_end_bounds(inst)

    def _start_end_bounds(self, inst: NlpInstance) -> list[float]:
        """``[s0, v0, a0, s_low, s_high, v_low, v_high, a_low, a_high]`` of the last sample."""
        inf = np.inf
        variant = self.variant
        if variant in (Variant.B, Variant.FRENET, Variant.PNG):
            needed = {"s": inst.end_s_m, "v": inst.end_v_mps} | ({} if variant is Variant.PNG else {"a": inst.end_a_mps2})
            missing = [k for k, value in needed.items() if value is None]
            if missing:
                raise ValueError(f"{variant.value} needs the end value of {', '.join(missing)}")
            end_a = (-inf, inf) if variant is Variant.PNG else (inst.end_a_mps2, inst.end_a_mps2)
            end = [inst.end_s_m, inst.end_s_m, inst.end_v_mps, inst.end_v_mps, *end_a]
        elif variant is Variant.R:
            if inst.end_s_m is None:
                raise ValueError("EMATO-R needs the end position target")
            tol = inst.end_s_tolerance_m
            end = [inst.end_s_m - tol, inst.end_s_m + tol, -inf, inf, -inf, inf]
        else:
            end = [-inf, inf] * 3
        return [inst.start.s_m, inst.start.v_mps, inst.start.a_mps2, *end]

    def initial_guess(self, inst: NlpInstance) -> np.ndarray:
        """A cold-start guess: the start speed held over the horizon."""
        x = np.zeros(self.nx * self.n)
        tau = np.arange(self.n) * self.dt_s
        v0 = np.full(self.n, max(inst.start.v_mps, 0.0))
        x[self.index("s")] = inst.start.s_m + v0 * tau
        x[self.index("v")] = v0
        a_r = self.vehicle.resistance(v0, np.asarray(inst.slope_rad, dtype=float))
        x[self.index("b")] = np.maximum(-a_r, 0.0)
        x[self.index("f")] = np.cumsum(self.vehicle.fuel_rate(v0, np.maximum(a_r, 0.0)))
        return x

    def _call(self, name: str, inst: NlpInstance, warm: dict | None, use_duals: bool) -> SolveOutcome:
        call = self._call_function(name)
        self._parameters(inst)
        if warm is None:
            call.set_start(self.initial_guess(inst), 0.0, 0.0, shift=False, use_duals=False)
        else:
            call.set_start(warm["x"], warm["lam_x"], warm["lam_g"], shift=True, use_duals=use_duals)
        try:
            x, lam_x, lam_g, lbx, ubx, f, violation = call.evaluate()
        except RuntimeError as exc:  # an evaluation error inside the solver
            log.warning("%s %s raised: %s", self.variant.value, name, exc)
            return SolveOutcome(False, f"error: {exc}", 0, np.full(self.nx * self.n, np.nan), np.nan, np.inf)
        stats = call.solver_stats()
        violation = float(violation[0])
        success = bool(stats.get("success", False)) and bool(np.isfinite(x).all()) and violation <= FEASIBILITY_TOLERANCE
        warm_next = {"x": x.copy(), "lam_x": lam_x.copy(), "lam_g": lam_g.copy(), "lbx": lbx.copy(), "ubx": ubx.copy()}
        return SolveOutcome(success, str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0)), warm_next["x"], float(f[0]), violation, warm_next)

    def solve(self, inst: NlpInstance) -> tuple[SolveOutcome, str]:
        """Solve one instance; returns the outcome and the solver that produced it.

        With a warm start the configured solver runs from it (shifted, primal and dual);
        without one the cold solver runs (IPOPT by default). A failed fast solve is redone
        by IPOPT from the shifted primal guess. A successful result becomes the next warm
        start; a failure clears it.
        """
        if self._warm is None:
            attempts = [(self.cold_solver, False)] + ([("ipopt", False)] if self.cold_solver != "ipopt" else [])
        else:
            attempts = [(self.solver_name, True)] + ([("ipopt", False)] if self.solver_name != "ipopt" else [])
        outcome: SolveOutcome | None = None
        for name, use_duals in attempts:
            outcome = self._call(name, inst, self._warm, use_duals)
            self.last_outcome = outcome
            if outcome.success:
                self._warm = outcome.warm
                return outcome, name
            log.info("%s: %s failed (%s, violation %.2g)", self.variant.value, name, outcome.status, outcome.violation)
        self._warm = None
        return outcome, attempts[-1][0]

    def solve_reference(self, inst: NlpInstance, warm: dict | None) -> SolveOutcome:
        """IPOPT at a tight tolerance from the shifted ``warm`` result (checks the fast solver)."""
        return self._call("ipopt_tight", inst, warm, False)

    @property
    def warm_start(self) -> dict | None:
        """What the next solve starts from (``None`` before the first solve)."""
        return self._warm

    def to_plan(self, outcome: SolveOutcome, inst: NlpInstance, solve_ms: float, solver: str) -> Plan:
        """The plan held by a solver outcome (its own arrays: ``outcome.x`` is not shared)."""
        column = dict(zip(self.fields, outcome.x.reshape(self.n, self.nx).T, strict=True))
        return Plan(
            dt_s=self.dt_s,
            s_m=column["s"],
            v_mps=column["v"],
            a_mps2=column["a"],
            jerk_mps3=column["j"],
            a_traction_mps2=column["u"],
            a_brake_mps2=column["b"],
            status=f"{solver}: {outcome.status}",
            fallback=False,
            solve_ms=solve_ms,
            iterations=outcome.iterations,
            objective=outcome.objective,
            gap_slack_m=column.get("slack"),
        )

    def timed_solve(self, inst: NlpInstance) -> tuple[Plan | None, SolveOutcome, float]:
        """Solve and time it [ms]; the plan is ``None`` when every solver failed."""
        start = time.perf_counter()
        outcome, solver = self.solve(inst)
        elapsed_ms = 1e3 * (time.perf_counter() - start)
        return (self.to_plan(outcome, inst, elapsed_ms, solver) if outcome.success else None), outcome, elapsed_ms


# Iteration caps: warm-started solves take 1-3 SQP iterations of a few QP iterations each. On
# the rare instances where the exact Hessian is far from convex (crawling at a few m/s, where
# the fuel-per-distance term bends sharply; the sedan above 30 m/s on EUDC) qrqp can wander
# for hundreds of iterations; with the caps, and the SQP ending at the second failed QP in a
# row, such a solve fails within tens of milliseconds and IPOPT, which handles non-convexity,
# takes over (NYCC with the sedan and EMATO-V: 19.9 s -> 5.9 s of wall time, same result;
# EUDC with the sedan and EMATO-V: 241 s -> 50 s, 615 -> 631 IPOPT rescues, fuel within 1e-10).
SQP_MAX_ITER = 10
# Stopping test of the SQP: relative infeasibility and absolute stationarity. At 1e-6 the
# objective is within 5.4e-8 (relative) of IPOPT's at tol 1e-11 on the ACC variants,
# ten times closer than IPOPT at the reference's tol 1e-8 (5.4e-7), with the same active
# set (benchmarks/solver.py); over HWFET it takes 1.37 QPs per solve where 1e-8 took 1.91,
# and the run's fuel changes by 1e-9 relative.
SQP_TOLERANCE = 1e-6
QP_OPTIONS = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False, "max_iter": 100}


def _make_ipopt(name: str, nlp: dict) -> ca.Function:
    """IPOPT as ``ipopt`` or ``ipopt_tight`` (tolerance 1e-11, for checking the others)."""
    tol = IPOPT_TOLERANCE if name == "ipopt" else 1e-11
    # No bound relaxation: with the L1 gap penalty, IPOPT's default relaxation (1e-8 of a
    # bound) would let every slack go slightly negative and bias the objective.
    options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": tol,
               "ipopt.bound_relax_factor": 0.0, "ipopt.max_iter": IPOPT_MAX_ITER if name == "ipopt" else 3000,
               "calc_lam_p": False}  # the multipliers of the parameters are never used
    return ca.nlpsol(f"emato_{name}", "ipopt", nlp, options)
