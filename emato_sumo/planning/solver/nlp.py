"""The EMATO nonlinear program: one problem per process and key, one solver state per ego.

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

* decision variables per stage, stage-interleaved so every matrix is banded
  (:class:`StageLayout`): position ``S``, speed ``V``, apparent acceleration ``A``, jerk
  ``J``, traction ``U``, brake ``B``, the cumulative fuel-rate sum ``F`` (so the ratio term
  ``w_f F_(N-1) / D`` couples only the last stage; a plain sum over all stages divided by
  ``S_(N-1)`` would fill the QP's factorisation) and, with a gap constraint, the gap slack
  ``sigma``;
* start and end values are variable bounds;
* ``D`` is smoothed below about a metre, ``D = (d + sqrt(d^2 + 1)) / 2``, so a standstill
  plan keeps a finite objective (a relative change below 3e-5 once d > 100 m);
* the minimum (and maximum) gap is soft: a non-negative slack with an exact L1 penalty
  (decision 9), so the problem stays feasible when the gap is already below ``d_min``;
* the end targets of EMATO-B (s, v, a) and EMATO-R (the s window) are elastic on the low side:
  the end value is ``low + offset - slack`` with the offset in ``[0, high - low]`` and a
  non-negative slack priced like the gap slack (exact L1 penalty), so a target out of reach
  because the ego cannot keep up (a leader above the ego's top speed, the ego held back by
  the start transient) is missed by the least it must instead of making the problem
  infeasible; above ``high`` the end stays a hard bound (a target the ego cannot slow down
  to is a safety matter: the fallback brakes). Before, those instances failed: 4.4 % of
  EMATO-B's steps on the seven ACC cycles (truck, flat), all 42 fallbacks of an ablation
  run with the ``jerk`` weights (``elastic_end=False`` in :func:`nlp_problem` keeps them as bounds,
  the reference's method). The Frenet and PnG BVPs keep their end values as bounds
  (a feasible candidate or the cruise reaches them);
* ``J_(N-1)`` appears only in the objective (it goes to zero), as in the reference;
* a Tikhonov term ``1e-6 sum (U^2 + B^2 + J^2)`` keeps the optimum unique when a weight set
  leaves variables without cost (the ablation's "Jerk" set prices neither U nor B, so any
  split U = B + const is optimal; "Efficiency" leaves the last jerk free); against the
  paper's weights it changes the objective by about 1e-7 relative.

Variants (:class:`Variant`): ``B`` end S, V, A fixed; ``R`` end S within a tolerance; ``V`` no
end constraint, start acceleration free; ``FRENET`` end S, V, A fixed, no gap; ``PNG`` end S,
V fixed, end A free, no gap.

Two objects: :class:`NlpProblem` is the problem (symbolic functions, compiled library,
sparsity, bounds, solvers), immutable, built once per process for each key (vehicle, variant,
N, dt, bounds, solver settings) by :func:`nlp_problem` and shared by every ego and cycle;
:class:`NlpSolver` is one ego's solver state on it (parameter and iterate buffers, warm start,
multipliers, the SQP's statistics).

Solvers (:class:`~emato_sumo.planning.solver.solver_settings.SolverSettings`): ``sqp`` (full-step
SQP with the exact Hessian, the QP solved from the warm start's active set by its updates and
a homotopy, with CasADi's ``qrqp`` when those fail, primal and dual warm starts, compiled functions:
:mod:`emato_sumo.planning.solver.newton_sqp`; the default) and ``ipopt``. The first (cold) solve,
and any solve the fast solver fails, is made by IPOPT. Warm starts: the previous solution
shifted by one stage (a receding horizon), or moved to a new start (:meth:`NlpSolver.restart`:
the PnG segments, each the same problem from the next start; from the last segment's solution
the SQP takes 0-2 iterations and under a millisecond, where IPOPT, warm or cold, takes
100-450 iterations and 75-400 ms: its interior-point iterates must approach the many bounds
a pulse-and-glide optimum sits on, traction at zero and jerk at its limit, from inside).
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass, replace
from functools import cached_property

import casadi as ca
import numpy as np

from emato_sumo.planning.solver.buffered import BoundFunction
from emato_sumo.planning.solver.compiled import compiled_functions
from emato_sumo.planning.solver.newton_sqp import NewtonSqp, SqpFunctions, relative_violation
from emato_sumo.planning.solver.reach import reach_excess
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, Plan, sample_times
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.world.vehicles import VehicleModel, transition

log = logging.getLogger(__name__)

FIELDS = ("s", "v", "a", "j", "u", "b", "f")  # variables of every stage, in this order
GAP_FIELDS = ("slack",)  # after FIELDS in the variants with a gap
TRANSITION_ROWS = ("v", "s", "a")  # rows tying stage k to stage k - 1 (k > 0): V, S, A transitions
STAGE_ROWS = ("force", "fuel")  # force balance and fuel sum of every stage
GAP_ROWS = ("gap_min", "gap_max")  # after STAGE_ROWS in the variants with a gap
DISTANCE_SMOOTHING_M = 1.0
TIGHT_IPOPT_TOLERANCE = 1e-11  # of the reference solves that check the fast solver
TIGHT_IPOPT_MAX_ITER = 3000
# The reference's IPOPT (METHOD.md 3.1): its tol, and IPOPT's default iteration cap and bound relaxation.
REFERENCE_IPOPT_TOLERANCE = 1e-8
REFERENCE_IPOPT_MAX_ITER = 3000
REFERENCE_IPOPT_BOUND_RELAX = 1e-8
N_SCALARS = 8  # w_v, w_a, w_b, w_j, w_f, rho, gap_min, gap_max
N_BOUNDS = 9  # s0, v0, a0, then low/high of s, v, a at the last sample
MULTIPLIER_THRESHOLD = 1e-6
END_SLACK_REPORTED = 1e-6  # end slack [m, m/s, m/s^2] above which a plan's status says the end was out of reach
REGULARIZATION = 1e-6  # keeps the optimum unique when a weight set leaves U, B or J without cost
# An end value beyond the reachable end state by more than this [m, m/s, m/s^2], plus 1e-5 of
# its size, is out of reach (NlpProblem._reach): far above what an accepted solution's
# violations (1e-6 relative a row) add up to over a horizon (below 2e-3 m at N = 50).
REACH_MARGIN = 1e-2
END_OUT_OF_REACH = "End_Out_Of_Reach"  # the status of a solve the reachability bound settled (no solver run)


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

    @property
    def end_values(self) -> tuple[str, ...]:
        """The values (``s``, ``v``, ``a``) the problem fixes or bounds at the last sample."""
        return {Variant.B: ("s", "v", "a"), Variant.R: ("s",), Variant.V: (), Variant.FRENET: ("s", "v", "a"), Variant.PNG: ("s", "v")}[self]

    @property
    def elastic_end(self) -> bool:
        """Whether the end values are targets the plan may fall short of (the ACC variants,
        whose targets follow a predicted leader and can be out of reach) rather than bounds
        (the Frenet and PnG BVPs, whose end values a feasible candidate or the cruise reaches)."""
        return self in (Variant.B, Variant.R)


@dataclass(frozen=True)
class StageLayout:
    """Where each stage's variables and constraint rows sit in ``x`` and ``g``.

    Stage ``k`` holds the variables ``x[k nx : (k + 1) nx]`` in the order of :attr:`fields`,
    and the rows :meth:`rows` ``(k)`` of ``g``: :data:`TRANSITION_ROWS` (not at stage 0),
    then :data:`STAGE_ROWS` and, with a gap, :data:`GAP_ROWS`. After the stages come two
    variables per end target (:attr:`ends`): its slack, how far the end value falls short of
    the target window ``[low, high]`` (:meth:`end_slack`), and its offset in the window
    (:meth:`end_offset`, within ``[0, high - low]``); after the stage rows one row per end
    target (:meth:`end_row`: ``X + slack - offset = low``). The problem builder and the
    warm-start shift both use this layout; its sizes are computed once (every solve reads them).
    """

    n: int
    has_gap: bool
    ends: tuple[str, ...] = ()

    @cached_property
    def fields(self) -> tuple[str, ...]:
        """Variables of a stage, in order."""
        return FIELDS + (GAP_FIELDS if self.has_gap else ())

    @cached_property
    def nx(self) -> int:
        """Variables per stage."""
        return len(self.fields)

    def row_names(self, k: int) -> tuple[str, ...]:
        """The rows of stage ``k``, in order."""
        return (TRANSITION_ROWS if k > 0 else ()) + STAGE_ROWS + (GAP_ROWS if self.has_gap else ())

    def rows(self, k: int) -> range:
        """Indices of stage ``k``'s rows in ``g``."""
        first = len(self.row_names(0))
        start = 0 if k == 0 else first + (k - 1) * (first + len(TRANSITION_ROWS))
        return range(start, start + len(self.row_names(k)))

    @cached_property
    def n_stage_rows(self) -> int:
        """Rows of all stages (the end rows follow them)."""
        return self.rows(self.n - 1).stop

    @cached_property
    def n_rows(self) -> int:
        """Length of ``g``."""
        return self.n_stage_rows + len(self.ends)

    def end_row(self, target: str) -> int:
        """Row ``X + slack - offset = low`` of end target ``target``."""
        return self.n_stage_rows + self.ends.index(target)

    @cached_property
    def n_stage_variables(self) -> int:
        """Variables of all stages (the end slacks follow them)."""
        return self.n * self.nx

    @cached_property
    def n_variables(self) -> int:
        """Length of ``x``."""
        return self.n_stage_variables + 2 * len(self.ends)

    def variable(self, field: str) -> slice:
        """Slice of ``x`` holding ``field`` at every stage."""
        return slice(self.fields.index(field), self.n_stage_variables, self.nx)

    def end_slack(self, target: str) -> int:
        """Index in ``x`` of the slack of end target ``target``."""
        return self.n_stage_variables + 2 * self.ends.index(target)

    def end_offset(self, target: str) -> int:
        """Index in ``x`` of the offset of end target ``target`` in its window."""
        return self.end_slack(target) + 1

    def shifted_rows(self) -> list[int]:
        """For the warm start shifted one stage earlier, the row whose multiplier each row of
        ``g`` takes: stage ``k`` that of stage ``k + 1``, but the last two stages keep their
        own (what is active at the end of the horizon, the gap the fuel term presses to
        ``d_min`` or the end target, moves with the end, not with time: 10-17 % fewer QP
        iterations in the EMATO-R and -V benchmark loops), and so do the end rows. Stage 0
        has no transition rows: it takes stage 1's rows without them."""
        n = self.n
        first = list(self.rows(1))[len(TRANSITION_ROWS):]
        moved = [r for k in range(2, n - 1) for r in self.rows(k)]
        kept = [r for k in (n - 2, n - 1) for r in self.rows(k)] + list(range(self.n_stage_rows, self.n_rows))
        return first + moved + kept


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


class NlpProblem:
    """One EMATO problem for a vehicle, variant, horizon ``n`` samples of ``dt_s``, bounds and
    solver settings: the symbolic NLP, its (compiled) functions and the solvers. Immutable
    and shared: get it from :func:`nlp_problem`, solve it through :class:`NlpSolver`.

    ``accel_bounds_mps2`` and ``jerk_max_mps3`` replace the vehicle's bounds of ``A`` and ``|J|``;
    ``elastic_end`` false makes the end targets of EMATO-B and -R hard bounds (the reference).
    """

    def __init__(self, vehicle: VehicleModel, variant: Variant, n: int, dt_s: float, settings: SolverSettings,
                 accel_bounds_mps2: tuple[float, float], jerk_max_mps3: float, elastic_end: bool = True):
        Horizon(n, dt_s)  # checks the horizon (the settings check themselves)
        started = time.perf_counter()
        self.vehicle, self.variant, self.n, self.dt_s, self.settings = vehicle, Variant(variant), n, dt_s, settings
        self.elastic_end = self.variant.elastic_end and elastic_end
        self.layout = StageLayout(n, self.variant.has_gap, self.variant.end_values if self.elastic_end else ())
        limits = vehicle.limits
        low = {"s": -np.inf, "v": limits.v_mps[0], "a": accel_bounds_mps2[0], "j": -jerk_max_mps3, "u": limits.a_traction_mps2[0], "b": limits.a_brake_mps2[0], "f": -np.inf, "slack": 0.0}
        high = {"s": np.inf, "v": limits.v_mps[1], "a": accel_bounds_mps2[1], "j": jerk_max_mps3, "u": limits.a_traction_mps2[1], "b": limits.a_brake_mps2[1], "f": np.inf, "slack": np.inf}
        self.stage_low = tuple(low[f] for f in self.layout.fields)
        self.stage_high = tuple(high[f] for f in self.layout.fields)
        self.nlp, self.lbg, self.ubg = self._build()
        functions = [*self._helpers(), self._reach()]
        sqp = None
        if "sqp" in (settings.method, settings.cold_method):
            sqp = SqpFunctions.symbolic(f"emato_{self.variant.name.lower()}", self.nlp, self.lbg, self.ubg, settings.qp_max_iter,
                                        settings.sqp_tolerance)
            functions.append(sqp.point)
        if settings.compiled:
            functions = compiled_functions(functions, self.description)
        self.prepare, self.violation, self.reach = functions[:3]
        self.sqp = None if sqp is None else replace(sqp, point=functions[3])
        self.ipopt = _make_ipopt("emato_ipopt", self.nlp, settings.ipopt_tolerance, settings.ipopt_max_iter)
        log.debug("built %s in %.2f s", self.description, time.perf_counter() - started)

    @property
    def description(self) -> str:
        """What the problem is, for messages: ``the EMATO-R problem for truck, N = 50``."""
        hard = " (hard end)" if self.variant.elastic_end and not self.elastic_end else ""
        return f"the {self.variant.value} problem{hard} for {self.vehicle.name}, N = {self.n}"

    @cached_property
    def ipopt_tight(self) -> ca.Function:
        """IPOPT at tolerance 1e-11 (checks the other solvers; built on first use)."""
        return _make_ipopt("emato_ipopt_tight", self.nlp, TIGHT_IPOPT_TOLERANCE, TIGHT_IPOPT_MAX_ITER)

    @cached_property
    def ipopt_defaults(self) -> ca.Function:
        """IPOPT with the reference's options: its tolerance 1e-8 and IPOPT's defaults
        otherwise (at most 3000 iterations, bounds relaxed by 1e-8; built on first use,
        :meth:`NlpSolver.solve_from`)."""
        return _make_ipopt("emato_ipopt_defaults", self.nlp, REFERENCE_IPOPT_TOLERANCE, REFERENCE_IPOPT_MAX_ITER,
                           REFERENCE_IPOPT_BOUND_RELAX)

    @cached_property
    def objective_function(self) -> ca.Function:
        """The objective ``f(x, p)`` (built on first use; :meth:`NlpSolver.objective_of`)."""
        return ca.Function("emato_objective", [self.nlp["x"], self.nlp["p"]], [self.nlp["f"]])

    @cached_property
    def n_parameters(self) -> int:
        """Length of the parameter vector: slope, speed reference, [leader,] scalars, bounds."""
        return self.n * (3 if self.variant.has_gap else 2) + N_SCALARS + N_BOUNDS

    @cached_property
    def scalars_offset(self) -> int:
        """Where the ``N_SCALARS`` scalars start in the parameter vector (the ``N_BOUNDS``
        start and end bounds follow them)."""
        return self.n_parameters - N_SCALARS - N_BOUNDS

    def _build(self) -> tuple[dict, ca.DM, ca.DM]:
        n, dt, veh, layout = self.n, self.dt_s, self.vehicle, self.layout
        x = ca.SX.sym("x", layout.n_variables)
        col = {f: x[layout.variable(f)] for f in layout.fields}
        S, V, A, J, U, B, F = (col[f] for f in FIELDS)
        p = ca.SX.sym("p", self.n_parameters)
        theta, v_ref = p[0:n], p[n : 2 * n]
        leader = p[2 * n : 3 * n] if self.variant.has_gap else None
        w_v, w_a, w_b, w_j, w_f, rho, gap_min, gap_max = (p[self.scalars_offset + i] for i in range(N_SCALARS))
        s0 = p[self.scalars_offset + N_SCALARS]
        end_bounds = self.end_bounds(p)
        rows, lbg, ubg = [], [], []
        for k in range(n):
            stage = {}  # row name -> (expression, low, high)
            if k > 0:
                s_next, v_next, a_next = transition(S[k - 1], V[k - 1], A[k - 1], J[k - 1], dt)
                stage.update(v=(V[k] - v_next, 0.0, 0.0), s=(S[k] - s_next, 0.0, 0.0), a=(A[k] - a_next, 0.0, 0.0))
            stage["force"] = (A[k] - U[k] + B[k] + veh.resistance(V[k], theta[k]), 0.0, 0.0)
            stage["fuel"] = (F[k] - (F[k - 1] if k > 0 else 0.0) - veh.fuel_rate(V[k], U[k]), 0.0, 0.0)
            if self.variant.has_gap:  # gap_min - sigma <= leader - S <= gap_max + sigma
                sigma = col["slack"][k]
                stage["gap_min"] = (S[k] - sigma - leader[k] + gap_min, -np.inf, 0.0)
                stage["gap_max"] = (S[k] + sigma - leader[k] + gap_max, 0.0, np.inf)
            for name in layout.row_names(k):
                expression, low, high = stage[name]
                rows.append(expression)
                lbg.append(low)
                ubg.append(high)
        end_slacks = x[layout.n_stage_variables :: 2]
        for target in layout.ends:  # X = low + offset - slack, offset in [0, high - low], slack >= 0
            rows.append(col[target][n - 1] + x[layout.end_slack(target)] - x[layout.end_offset(target)] - end_bounds[target][0])
            lbg.append(0.0)
            ubg.append(0.0)
        distance = S[n - 1] - s0
        distance = 0.5 * (distance + ca.sqrt(distance * distance + DISTANCE_SMOOTHING_M**2))
        objective = (
            w_v * ca.sumsqr(V - v_ref) + w_a * ca.sumsqr(A) + w_b * ca.sumsqr(B) + w_j * ca.sumsqr(J)
            + w_f * F[n - 1] / distance
            + REGULARIZATION * (ca.sumsqr(U) + ca.sumsqr(B) + ca.sumsqr(J))
        )
        if self.variant.has_gap:
            objective += rho * ca.sum1(col["slack"])
        objective += rho * ca.sum1(end_slacks)
        nlp = {"x": x, "p": p, "f": objective, "g": ca.vertcat(*rows)}
        return nlp, ca.DM(lbg), ca.DM(ubg)

    def end_bounds(self, p: ca.SX | ca.DM) -> dict[str, tuple[ca.SX | ca.DM, ca.SX | ca.DM]]:
        """``target -> (low, high)`` of the end values from the parameters (symbolic, or the
        numbers of a parameter vector), moved inside the variable's own bounds (a leader's
        acceleration of 2 + 1e-15 m/s^2 as an end target asks for 2 m/s^2, one above the ego's
        top speed for its top speed)."""
        q = p[self.n_parameters - N_BOUNDS :]
        bounds = {}
        for i, target in enumerate(("s", "v", "a")):
            index = self.layout.fields.index(target)
            low, high = self.stage_low[index], self.stage_high[index]
            bounds[target] = (ca.fmin(ca.fmax(q[3 + 2 * i], low), high), ca.fmax(ca.fmin(q[4 + 2 * i], high), low))
        return bounds

    def _reach(self) -> ca.Function:
        """``reach(p) -> excess``: how far [m, m/s, m/s^2] a hard side of the end values lies
        beyond the reachable end state (:func:`reach_excess`), less :data:`REACH_MARGIN` and
        1e-5 of the value; > 0: the instance is infeasible. Hard sides: the upper side of an
        elastic end (a target the ego cannot slow down to), both sides of a fixed one; the
        windows are those of :meth:`end_bounds` (``-inf`` without end values)."""
        p = ca.SX.sym("p", self.n_parameters)
        q = p[self.n_parameters - N_BOUNDS :]
        fields = self.layout.fields
        a = fields.index("a")
        windows = self.end_bounds(p)
        free = (ca.SX(-np.inf), ca.SX(np.inf))
        ends = {t: ((-np.inf if self.elastic_end else windows[t][0]), windows[t][1]) if t in self.variant.end_values else free for t in ("s", "v", "a")}
        excess = reach_excess(self.vehicle, (q[0], q[1], q[2]), p[: self.n], self.n, self.dt_s, (self.stage_low[a], self.stage_high[a]),
                              self.stage_high[fields.index("j")], ends, REACH_MARGIN, start_accel_free=self.variant is Variant.V)
        return ca.Function("emato_reach", [p], [excess])

    def _helpers(self) -> tuple[ca.Function, ca.Function]:
        """CasADi functions that keep the per-solve bookkeeping out of Python.

        ``prepare(x, lam_x, lam_g, shift, p) -> (x0, lam_x0, lam_g0, lbx, ubx)``: with
        ``shift = 0`` the previous solution is moved to the new start position (a restart
        of the same problem: the next PnG segment); with ``shift = 1`` it moves one stage
        earlier (the last stage
        extrapolated by one transition with its own jerk, the fuel sum re-based) and so do the
        multipliers but those of the last two stages (:meth:`StageLayout.shifted_rows`); the
        end slacks and their multipliers stay; the start (s, v, a) in the parameters fixes
        the first stage's bounds, the end values the last stage's bounds (fixed ends) or the
        end offsets' (elastic ends); ``x0`` is clipped into the bounds.
        ``violation(x, g, lbx, ubx)``: :func:`relative_violation`.
        """
        n, layout, dt = self.n, self.layout, self.dt_s
        nx, ng, n_end = layout.nx, layout.n_rows, len(layout.ends)
        x = ca.SX.sym("x", nx, n)  # column k = stage k
        lam_x = ca.SX.sym("lam_x", nx, n)
        end, lam_end = ca.SX.sym("end", 2 * n_end), ca.SX.sym("lam_end", 2 * n_end)  # slack, offset per end target
        lam_g = ca.SX.sym("lam_g", ng)
        shift = ca.SX.sym("shift")
        p = ca.SX.sym("p", self.n_parameters)
        q = p[self.n_parameters - N_BOUNDS :]  # s0, v0, a0 and the end bounds
        s, v, a, j, f = (layout.fields.index(k) for k in ("s", "v", "a", "j", "f"))
        last = ca.SX(x[:, n - 1])
        last[s], last[v], last[a] = transition(x[s, n - 1], x[v, n - 1], x[a, n - 1], x[j, n - 1], dt)
        last[f] = x[f, n - 1] + (x[f, n - 1] - x[f, n - 2])
        moved = ca.horzcat(x[:, 1:], last)
        moved[f, :] = moved[f, :] - x[f, 0]
        lam_x0 = ca.if_else(shift, ca.horzcat(lam_x[:, 1 : n - 1], lam_x[:, n - 2 :]), lam_x)
        restarted = ca.SX(x)
        restarted[s, :] = x[s, :] - x[s, 0] + q[0]
        x0 = ca.if_else(shift, moved, restarted)
        lam_g0 = ca.if_else(shift, lam_g[layout.shifted_rows()], lam_g)
        # An active-set QP solver reads every non-zero multiplier as an active constraint;
        # interior-point results (IPOPT) carry tiny multipliers on inactive ones: drop them.
        significant = lambda lam: ca.if_else(ca.fabs(lam) > MULTIPLIER_THRESHOLD, lam, 0)  # noqa: E731
        lbx = ca.SX(ca.repmat(ca.DM(self.stage_low), 1, n))
        ubx = ca.SX(ca.repmat(ca.DM(self.stage_high), 1, n))
        for i, field in enumerate(("s", "v") + (() if self.variant is Variant.V else ("a",))):
            row = layout.fields.index(field)
            lbx[row, 0] = ubx[row, 0] = q[i]
        end_bounds = self.end_bounds(p)
        for target in () if self.elastic_end else self.variant.end_values:
            row = layout.fields.index(target)
            lbx[row, n - 1], ubx[row, n - 1] = end_bounds[target]
        x0 = ca.fmin(ca.fmax(x0, lbx), ubx)
        end_low, end_high = ca.DM.zeros(2 * n_end), ca.SX(ca.DM.inf(2 * n_end))
        for i, target in enumerate(layout.ends):
            low, high = end_bounds[target]
            end_high[2 * i + 1] = ca.fmax(high - low, 0)
        end0 = ca.fmin(ca.fmax(end, end_low), end_high)
        flat = lambda m, tail: ca.vertcat(ca.reshape(m, -1, 1), tail)  # noqa: E731 - column-major: stage after stage
        prepare = ca.Function(
            "emato_prepare", [flat(x, end), flat(lam_x, lam_end), lam_g, shift, p],
            [flat(x0, end0), significant(flat(lam_x0, lam_end)), significant(lam_g0), flat(lbx, end_low), flat(ubx, end_high)],
        )
        size = layout.n_variables
        xs, gs, lo, hi = (ca.SX.sym(name, length) for name, length in (("x", size), ("g", ng), ("lbx", size), ("ubx", size)))
        violation = ca.Function("emato_violation", [xs, gs, lo, hi], [relative_violation(xs, gs, lo, hi, self.lbg, self.ubg)])
        return prepare, violation


_PROBLEMS: dict[tuple, NlpProblem] = {}


def nlp_problem(vehicle: VehicleModel, variant: Variant, n: int, dt_s: float, settings: SolverSettings,
                accel_bounds_mps2: tuple[float, float] | None = None, jerk_max_mps3: float | None = None,
                elastic_end: bool = True) -> NlpProblem:
    """The problem of this key, built on first use and shared by every later caller in the
    process (``accel_bounds_mps2`` and ``jerk_max_mps3`` default to the vehicle's)."""
    limits = vehicle.limits
    bounds = tuple(float(b) for b in (accel_bounds_mps2 or limits.a_mps2))
    key = (vehicle, Variant(variant), int(n), float(dt_s), settings, bounds, float(limits.jerk_max_mps3 if jerk_max_mps3 is None else jerk_max_mps3),
           bool(elastic_end))
    if key not in _PROBLEMS:
        _PROBLEMS[key] = NlpProblem(*key)
    return _PROBLEMS[key]


def problems_built() -> int:
    """How many problems this process has built (one per key)."""
    return len(_PROBLEMS)


class _SolverCall:
    """A solver behind the warm-start preparation ``prepare`` (:meth:`NlpProblem._helpers`,
    bound to one solver state's buffers) and the check; subclasses evaluate them."""

    def __init__(self, prepare: BoundFunction):
        self._prepare = prepare
        self._use_duals = True

    def set_start(self, x: np.ndarray, lam_x: np.ndarray | float, lam_g: np.ndarray | float, shift: bool, use_duals: bool) -> None:
        """The start point: primal and dual values, shifted one stage or not, duals used or not."""
        for array, value in zip(self._prepare.inputs[:4], (x, lam_x, lam_g, float(shift)), strict=True):
            array[:] = value
        self._use_duals = use_duals

    def prepare(self) -> None:
        """Prepare the start point (:attr:`start`) and bounds for the next evaluation."""
        self._prepare()


class _IpoptCall(_SolverCall):
    """IPOPT behind the warm-start preparation and the check, on one solver state's buffers."""

    def __init__(self, problem: NlpProblem, solver: ca.Function, parameters: np.ndarray):
        super().__init__(BoundFunction(problem.prepare, {4: parameters}))
        x0, lam_x0, lam_g0, lbx, ubx = self._prepare.outputs
        lbg, ubg = (np.asarray(bound, dtype=float).ravel() for bound in (problem.lbg, problem.ubg))
        # Inputs x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0.
        self._solver = BoundFunction(solver, dict(enumerate((x0, parameters, lbx, ubx, lbg, ubg, lam_x0, lam_g0))))
        x, f, g, lam_x, lam_g, _ = self._solver.outputs
        self._violation = BoundFunction(problem.violation, dict(enumerate((x, g, lbx, ubx))))
        self.results = (x, lam_x, lam_g, lbx, ubx, f, self._violation.outputs[0])
        self.start = x0  # the prepared start point of the last evaluation

    def evaluate(self) -> tuple[np.ndarray, ...]:
        """Solve from the prepared start, check: ``(x, lam_x, lam_g, lbx, ubx, f, violation)``,
        buffers overwritten by the next call."""
        if not self._use_duals:
            self._solver.inputs[6][:] = self._solver.inputs[7][:] = 0.0
        self._solver()
        self._violation()
        return self.results

    def solver_stats(self) -> dict:
        """IPOPT's statistics of the last evaluation."""
        return self._solver.stats()


class _SqpCall(_SolverCall):
    """:class:`NewtonSqp` behind the same preparation and check as :class:`_IpoptCall`."""

    def __init__(self, problem: NlpProblem, parameters: np.ndarray):
        settings = problem.settings
        self.newton = NewtonSqp(problem.sqp, parameters, settings.sqp_max_iter)
        newton = self.newton
        # The preparation writes the start point and bounds straight into the SQP's buffers.
        starts = (newton.x, newton.lam_x, newton.lam_g, newton.lbx, newton.ubx)
        super().__init__(BoundFunction(problem.prepare, {4: parameters}, dict(enumerate(starts))))
        self._objective, self._violation = np.zeros(1), np.zeros(1)
        self._stats: dict = {}
        self.start = np.zeros(newton.x.size)  # the prepared start point of the last evaluation

    def prepare(self) -> None:
        """Prepare the start point (kept in :attr:`start`) and bounds in the SQP's buffers."""
        self._prepare()
        self.start[:] = self.newton.x

    def evaluate(self) -> tuple[np.ndarray, ...]:
        """Iterate from the prepared start, check; the outputs are buffers, overwritten by the next call."""
        newton = self.newton
        if not self._use_duals:
            newton.lam_x[:] = newton.lam_g[:] = 0.0
        result = newton.solve()
        self._objective[0], self._violation[0] = result.objective, result.violation
        self._stats = {"success": result.converged, "return_status": result.status, "iter_count": result.iterations,
                       "updates": result.updates, "qp_solves": result.qp_solves}
        return newton.x, newton.lam_x, newton.lam_g, newton.lbx, newton.ubx, self._objective, self._violation

    def solver_stats(self) -> dict:
        """Verdict, status, iterations, active-set changes (``updates``) and qrqp solves of the last evaluation."""
        return self._stats


class NlpSolver:
    """One ego's solver state on a shared :class:`NlpProblem`: buffers, warm start,
    multipliers, the SQP's statistics.

    Call :meth:`solve` (or :meth:`timed_solve`) every step with a new :class:`NlpInstance`.
    Warm starts (the previous solution shifted by one step, primal and dual) stay in the
    compiled functions: only the parameter vector is written from Python.

    ``check_reach`` false skips the reach check (:meth:`out_of_reach`): every failed
    solve then goes to IPOPT, which returns an iterate (the reference ran IPOPT on every
    instance; ``reference.unchecked_solves`` executes that iterate).
    """

    def __init__(self, problem: NlpProblem, check_reach: bool = True):
        self.problem = problem
        self.check_reach = check_reach
        self._p = np.zeros(problem.n_parameters)
        self._calls: dict[str, _IpoptCall | _SqpCall] = {}
        self._reach_call = BoundFunction(problem.reach, {0: self._p})
        self._warm: dict | None = None
        self._restart = False
        self.last_outcome: SolveOutcome | None = None

    @property
    def n(self) -> int:
        """Samples per plan."""
        return self.problem.n

    @property
    def variant(self) -> Variant:
        """The problem's variant."""
        return self.problem.variant

    @property
    def warm_start(self) -> dict | None:
        """What the next solve starts from (``None`` before the first solve)."""
        return self._warm

    def reset(self) -> None:
        """Forget the warm start (the next solve is a cold one)."""
        self._warm = None

    def restart(self) -> None:
        """The next instance restarts the same problem from a new start (the next segment of
        a PnG run), not the next step of a receding horizon: it starts from the last solution
        moved to the new start position (primal and dual), not shifted by a stage."""
        self._restart = self._warm is not None

    def _call_function(self, name: str) -> _IpoptCall | _SqpCall:
        """Preparation, solve and check of solver ``name`` (``sqp``, ``ipopt``, ``ipopt_tight``
        or ``ipopt_defaults``) on this state's buffers, set up on first use."""
        if name not in self._calls:
            problem = self.problem
            if name == "sqp":
                self._calls[name] = _SqpCall(problem, self._p)
            else:
                solver = {"ipopt": problem.ipopt, "ipopt_tight": problem.ipopt_tight, "ipopt_defaults": problem.ipopt_defaults}[name]
                self._calls[name] = _IpoptCall(problem, solver, self._p)
        return self._calls[name]

    def _parameters(self, inst: NlpInstance) -> None:
        """Write the parameter vector of ``inst`` into the buffer every solver call reads."""
        problem, n, p = self.problem, self.problem.n, self._p
        p[0:n] = inst.slope_rad
        p[n : 2 * n] = 0.0 if inst.v_ref_mps is None else inst.v_ref_mps
        if problem.layout.has_gap:
            if inst.leader_s_m is None:
                raise ValueError(f"{problem.variant.value} needs the predicted leader positions")
            p[2 * n : 3 * n] = inst.leader_s_m
        tail = problem.scalars_offset
        p[tail : tail + N_SCALARS] = (*inst.weights.as_tuple(), problem.settings.gap_penalty, inst.gap_min_m, min(inst.gap_max_m, 1e9))
        p[tail + N_SCALARS :] = self._start_end_bounds(inst)

    def _start_end_bounds(self, inst: NlpInstance) -> list[float]:
        """``[s0, v0, a0, s_low, s_high, v_low, v_high, a_low, a_high]`` of the last sample."""
        inf = np.inf
        variant = self.problem.variant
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
        problem, layout = self.problem, self.problem.layout
        x = np.zeros(layout.n_variables)
        tau = sample_times(problem.n, problem.dt_s)
        v0 = np.full(problem.n, max(inst.start.v_mps, 0.0))
        x[layout.variable("s")] = inst.start.s_m + v0 * tau
        x[layout.variable("v")] = v0
        a_r = problem.vehicle.resistance(v0, np.asarray(inst.slope_rad, dtype=float))
        x[layout.variable("b")] = np.maximum(-a_r, 0.0)
        x[layout.variable("f")] = np.cumsum(problem.vehicle.fuel_rate(v0, np.maximum(a_r, 0.0)))
        return x

    def _prepared(self, name: str, inst: NlpInstance, warm: dict | None, use_duals: bool) -> _IpoptCall | _SqpCall:
        """Solver ``name``'s call with its start point prepared for ``inst`` (parameters written
        by the caller) from ``warm`` (a cold guess when ``None``)."""
        call = self._call_function(name)
        if warm is None:
            call.set_start(self.initial_guess(inst), 0.0, 0.0, shift=False, use_duals=False)
        else:
            call.set_start(warm["x"], warm["lam_x"], warm["lam_g"], shift=not self._restart, use_duals=use_duals)
        call.prepare()
        return call

    def _call(self, name: str, inst: NlpInstance, warm: dict | None, use_duals: bool) -> SolveOutcome:
        """Solver ``name`` on ``inst`` (parameters written by the caller) from ``warm``."""
        return self._outcome(self._prepared(name, inst, warm, use_duals), name)

    def _outcome(self, call: _IpoptCall | _SqpCall, name: str) -> SolveOutcome:
        """Evaluate the prepared ``call`` of solver ``name`` and check its result (decision 10)."""
        try:
            x, lam_x, lam_g, lbx, ubx, f, violation = call.evaluate()
        except RuntimeError as exc:  # an evaluation error inside the solver (an interrupt is a KeyboardInterrupt)
            log.warning("%s %s raised: %s", self.problem.variant.value, name, exc)
            return SolveOutcome(False, f"error: {exc}", 0, np.full(self.problem.layout.n_variables, np.nan), np.nan, np.inf)
        stats = call.solver_stats()
        violation = float(violation[0])
        success = bool(stats.get("success", False)) and bool(np.isfinite(x).all()) and violation <= self.problem.settings.feasibility_tolerance
        warm_next = {"x": x.copy(), "lam_x": lam_x.copy(), "lam_g": lam_g.copy(), "lbx": lbx.copy(), "ubx": ubx.copy()}
        return SolveOutcome(success, str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0)), warm_next["x"], float(f[0]), violation, warm_next)

    def out_of_reach(self, inst: NlpInstance) -> bool:
        """Whether ``inst`` is infeasible because an end value lies out of reach
        (:meth:`NlpProblem._reach`; writes its parameters). EMATO-V has no end values: no check."""
        self._parameters(inst)
        return self._end_out_of_reach()

    def _end_out_of_reach(self) -> bool:
        """:meth:`out_of_reach` for the instance whose parameters are written."""
        return bool(self.problem.variant.end_values) and self._reach_call()[0][0] > 0

    def solve(self, inst: NlpInstance) -> tuple[SolveOutcome, str]:
        """Solve one instance; returns the outcome and the solver that produced it.

        With a warm start the configured solver runs from it (shifted, primal and dual);
        without one the cold solver runs (IPOPT by default). A failed fast solve is redone
        by IPOPT from the shifted primal guess. Before any solver runs, the end values are
        checked against the reachable end state (:meth:`out_of_reach`, about 5 us): an
        instance whose end lies out of reach is infeasible and goes to no solver (IPOPT would
        take 100-150 ms to say so, the SQP 20-200 ms; status :data:`END_OUT_OF_REACH`). A successful result becomes the next warm start; when every
        solver fails (or none ran), the start point the first is given (the last solution
        shifted, without its multipliers) does, so the next solve is a warm one too (a cold
        IPOPT solve costs 100-300 ms).
        """
        settings = self.problem.settings
        warm = self._warm
        first = (settings.cold_method, False) if warm is None else (settings.method, True)
        attempts = [first] + ([("ipopt", False)] if first[0] != "ipopt" else [])
        try:
            self._parameters(inst)
            if self.check_reach and self._end_out_of_reach():
                outcome = SolveOutcome(False, END_OUT_OF_REACH, 0, np.full(self.problem.layout.n_variables, np.nan), np.nan, np.inf)
                log.info("%s: end values out of reach, no solver run", self.problem.variant.value)
                if warm is not None:
                    self._prepared(first[0], inst, warm, first[1])  # the start the first solver would have had
            else:
                for name, use_duals in attempts:
                    outcome = self._call(name, inst, warm, use_duals)
                    self.last_outcome = outcome
                    if outcome.success:
                        self._warm = outcome.warm
                        return outcome, name
                    log.info("%s: %s failed (%s, violation %.2g)", self.problem.variant.value, name, outcome.status, outcome.violation)
            self.last_outcome = outcome
            if warm is not None:
                start = self._call_function(first[0]).start
                self._warm = {"x": start.copy(), "lam_x": np.zeros(start.size), "lam_g": np.zeros(self.problem.layout.n_rows)}
            return outcome, attempts[-1][0]
        finally:
            self._restart = False

    def objective_of(self, inst: NlpInstance, plan: Plan) -> float:
        """The objective of ``inst`` at ``plan`` (``n`` samples), in the NLP's own terms
        (:meth:`point_of`). Compares any plan (a quintic, a cruise) with a solution."""
        x = self.point_of(inst, plan)
        return float(self.problem.objective_function(x, self._p))

    def point_of(self, inst: NlpInstance, plan: Plan) -> np.ndarray:
        """``plan`` (``n`` samples) as a point of ``inst``'s NLP (writes its parameters): its
        S, V, A, J, U, B, the fuel-rate sum of its V and U and, with a gap, the least slack
        that makes it feasible, and for an elastic end (EMATO-B, EMATO-R) the end slack and
        offset of its end values."""
        problem = self.problem
        if plan.n != problem.n:
            raise ValueError(f"the plan has {plan.n} samples, the problem {problem.n}")
        self._parameters(inst)
        columns = {"s": plan.s_m, "v": plan.v_mps, "a": plan.a_mps2, "j": plan.jerk_mps3, "u": plan.a_traction_mps2,
                   "b": plan.a_brake_mps2, "f": np.cumsum(problem.vehicle.fuel_rate(plan.v_mps, plan.a_traction_mps2))}
        if problem.variant.has_gap:
            gap = inst.leader_s_m - plan.s_m
            columns["slack"] = np.maximum.reduce([np.zeros(problem.n), inst.gap_min_m - gap, gap - min(inst.gap_max_m, 1e9)])
        layout = problem.layout
        ends = []
        windows = problem.end_bounds(ca.DM(self._p))
        for target in layout.ends:  # the end slack and the offset in the (clipped) window that make the end row hold
            low, high = (float(bound) for bound in windows[target])
            end = columns[target][-1]
            ends += [max(0.0, low - end), min(max(end - low, 0.0), high - low)]
        return np.concatenate((np.column_stack([columns[f] for f in layout.fields]).ravel(), ends))

    def warm_from(self, inst: NlpInstance, plan: Plan) -> None:
        """The next solve starts from ``plan`` (:meth:`point_of` ``inst``, shifted by a step as
        a solution would be), without multipliers: after a fallback, the motion the ego
        executes instead of the last solution shifted once more."""
        x = self.point_of(inst, plan)
        self._warm = {"x": x, "lam_x": np.zeros(x.size), "lam_g": np.zeros(self.problem.layout.n_rows)}

    def solve_from(self, inst: NlpInstance, guess: Plan) -> SolveOutcome:
        """The reference's solve (``reference.ipopt_solves``): IPOPT with its options
        (:attr:`NlpProblem.ipopt_defaults`) from ``guess`` (:meth:`point_of`, not shifted,
        no multipliers), no warm start kept, no reach check; the outcome is recorded as
        :attr:`last_outcome`."""
        call = self._call_function("ipopt_defaults")
        call.set_start(self.point_of(inst, guess), 0.0, 0.0, shift=False, use_duals=False)
        call.prepare()
        self.last_outcome = self._outcome(call, "ipopt_defaults")
        return self.last_outcome

    def solve_reference(self, inst: NlpInstance, warm: dict | None) -> SolveOutcome:
        """IPOPT at a tight tolerance from the shifted ``warm`` result (checks the fast solver)."""
        self._parameters(inst)
        return self._call("ipopt_tight", inst, warm, False)

    def to_plan(self, outcome: SolveOutcome, solve_ms: float, solver: str) -> Plan:
        """The plan held by a solver outcome (its own arrays: ``outcome.x`` is not shared)."""
        layout = self.problem.layout
        column = dict(zip(layout.fields, outcome.x[: layout.n_stage_variables].reshape(self.n, layout.nx).T, strict=True))
        return Plan(
            dt_s=self.problem.dt_s,
            s_m=column["s"],
            v_mps=column["v"],
            a_mps2=column["a"],
            jerk_mps3=column["j"],
            a_traction_mps2=column["u"],
            a_brake_mps2=column["b"],
            status=f"{solver}: {outcome.status}{self._end_miss(outcome.x)}",
            fallback=False,
            solve_ms=solve_ms,
            iterations=outcome.iterations,
            objective=outcome.objective,
            gap_slack_m=column.get("slack"),
        )

    def _end_miss(self, x: np.ndarray) -> str:
        """`` (end out of reach: s missed by 2.3)`` when the solution needs end slack, else empty."""
        layout = self.problem.layout
        missed = {t: x[layout.end_slack(t)] for t in layout.ends if x[layout.end_slack(t)] > END_SLACK_REPORTED}
        if not missed:
            return ""
        units = {"s": "m", "v": "m/s", "a": "m/s^2"}
        return " (end out of reach: " + ", ".join(f"{t} missed by {value:.3g} {units[t]}" for t, value in missed.items()) + ")"

    def failed_iterate(self, outcome: SolveOutcome, solve_ms: float) -> Plan | None:
        """A failed outcome's last iterate as a plan (the reference executed IPOPT's failed
        iterate, decision 10), ``None`` when it has non-finite values (a solver error, or with
        ``check_reach`` an instance whose end is out of reach, which IPOPT did not run on). A
        finite failed iterate is always IPOPT's: :meth:`solve` ends every failed attempt list with IPOPT."""
        if outcome.success or not np.isfinite(outcome.x).all():
            return None
        return self.to_plan(outcome, solve_ms, "ipopt failed iterate")

    def timed_solve(self, inst: NlpInstance, guess: Plan | None = None) -> tuple[Plan | None, SolveOutcome, float]:
        """Solve (from ``guess``: :meth:`solve_from`) and time it [ms]; the plan is ``None``
        when every solver failed."""
        start = time.perf_counter()
        outcome, solver = self.solve(inst) if guess is None else (self.solve_from(inst, guess), "ipopt_defaults")
        elapsed_ms = 1e3 * (time.perf_counter() - start)
        return (self.to_plan(outcome, elapsed_ms, solver) if outcome.success else None), outcome, elapsed_ms


def _make_ipopt(name: str, nlp: dict, tolerance: float, max_iter: int, bound_relax_factor: float = 0.0) -> ca.Function:
    """IPOPT on ``nlp`` at ``tolerance`` with an iteration cap."""
    # No bound relaxation by default: with the L1 gap penalty, IPOPT's default relaxation (1e-8
    # of a bound) would let every slack go slightly negative and bias the objective.
    options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": tolerance,
               "ipopt.bound_relax_factor": bound_relax_factor, "ipopt.max_iter": max_iter,
               "calc_lam_p": False}  # the multipliers of the parameters are never used
    return ca.nlpsol(name, "ipopt", nlp, options)
