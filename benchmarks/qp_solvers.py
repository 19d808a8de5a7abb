"""The fast SQP's QP subproblems, solved by CasADi's QP plugins: time per QP and agreement.

Measures, does not integrate. For each instance family (``--case``, default EMATO-R with the
``acc_2024`` and ``efficiency`` weights and the Frenet BVP with ``frenet_2024``) the closed loop
of ``benchmarks/solver.py`` runs with the fast solver for ``--steps`` steps, and every QP an
SQP iteration solves is recorded as the solver saw it: ``H`` (the exact Hessian of the
Lagrangian), ``q``, ``A``, the step bounds ``lba, uba, lbd, ubd`` and the multipliers the step
is warm-started from. (The hook wraps :class:`~emato_sumo.planning.solver.newton_sqp.NewtonSqp`'s
active-set step for the duration of the loop; the SQP itself runs unchanged.) Each recorded QP
is then solved by each of these (one pass over the family's QPs per solver, in the loop's order):

``current``    what the SQP does now: the active-set steps from the marked set (the ``L D L'``
               step in C, :mod:`~emato_sumo.planning.solver.kkt_step`: up to ``ACTIVE_SET_UPDATES``
               primal-dual updates, then up to ``HOMOTOPY_STEPS`` homotopy steps), ``qrqp``
               when those do not find the solution;
``as_step``    one such step alone (one ``L D L'`` factorisation; ``accepted`` share shown);
``qr_step``    one step of its CasADi twin instead, compiled (one sparse QR; what the SQP used
               before, and still uses without a C compiler);
``qrqp``       CasADi's active-set solver, warm-started from the multipliers (the fallback);
``qrqp_call``  the same through a plain CasADi call, as the plugins below are called: the
               difference to ``qrqp`` is that call's overhead (about 0.1 ms);
``hpipm``      HPIPM (Riccati-based interior point) on the same QP rewritten in its OCP form:
               per stage the states ``(S, V, A, F_prev)`` (stage 0 without ``F_prev``) and the
               controls ``(J, U, B, F[, sigma])`` (the end slack and offset are controls of the
               last stage; a terminal stage without states or controls closes the horizon), the
               transition rows as its dynamics (negated, so the next state's coefficient is
               -1), ``F_prev(k+1) = F(k)`` as an added dynamics row, the other rows as stage
               constraints, the structure given as the options ``N, nx, nu, ng``. The fuel
               row's ``F(k-1)`` becomes ``F_prev(k)``: the same QP with one more variable and
               row per stage; the step is mapped back before it is compared. The rewrite is
               made before the clock starts (integrated, the QP would be built in this form);
``hpipm_aug``  the same with ``rho/2 |C y - b|^2`` added over the stage equality rows (force
               balance, fuel sum, end rows; it stays inside the stage blocks and is zero on the
               feasible set, so the solution is the same): the exact Hessian is indefinite (the
               fuel-per-distance term couples ``F`` and ``S``), and plain HPIPM does not converge;
``fatrop``     the OCP form with the same options (only with ``--plugin fatrop``: see ``PLUGINS``);
``daqp``       DAQP (dual active set, dense) on the QP as is;
``qpoases``    qpOASES dense, and ``qpoases_sparse`` / ``qpoases_schur`` with its ``sparse`` /
               ``schur`` options; one solver object per family, so it hot-starts from the
               previous QP; x0 and the multipliers are passed to every plugin (HPIPM's
               interface ignores them: an interior point method starts afresh).

The SQP's own machinery is called through the numpy-buffer binding the SQP uses
(:class:`~emato_sumo.planning.solver.buffered.BoundFunction`), the plugins through a plain call (see
:func:`conic_contender`); both timed with ``perf_counter`` around the call. Columns: ``max
err`` the largest ``|d - d_qrqp|``, relative to ``max(1, |d_qrqp|_inf)``, over the QPs where
qrqp's step is a valid reference (qrqp reported success and its step keeps every bound to
``ERROR_TOLERANCE``: qrqp can report success on a step that does not); ``fail`` the QPs the
solver reported as failed (or whose step was not finite) plus those off qrqp's step by more
than ``ERROR_TOLERANCE``; ``obj gap`` the smallest and largest ``(f(d) - f(d_qrqp)) / max(1,
|f(d_qrqp)|)`` of the QP objective (negative: better than qrqp); ``viol`` the largest bound or
row violation of the step; ``ratio`` the solver's median over ``current``'s, in this run
(below 1: faster). A plugin that fails its first ``GIVE_UP_AFTER`` QPs is not called on the
rest; one that cannot be built is listed with CasADi's message.

    python benchmarks/qp_solvers.py                 # table (about 2 minutes)
    python benchmarks/qp_solvers.py --quick --json  # fewer steps (under 30 s), one JSON object
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from solver import Record, acc_loop, frenet_loop  # noqa: E402 - the sibling benchmark's closed loops

from emato_sumo.planning.solver import newton_sqp  # noqa: E402
from emato_sumo.planning.solver.buffered import BoundFunction  # noqa: E402
from emato_sumo.planning.solver.compiled import compiled_functions  # noqa: E402
from emato_sumo.planning.solver.kkt_step import KktStep, kkt_library  # noqa: E402
from emato_sumo.planning.solver.nlp import NlpProblem, NlpSolver, StageLayout  # noqa: E402
from emato_sumo.world import vehicles  # noqa: E402

CASES = ("EMATO-R/acc_2024", "EMATO-R/efficiency", "FRENET/frenet_2024")
ERROR_TOLERANCE = 1e-6  # relative step difference counted as a wrong solution
HPIPM_AUGMENTATION = 100.0  # rho of hpipm_aug's augmented-Lagrangian term on the stage equality rows
# "robust" mode and infinite bounds as 1e5 (HPIPM takes every bound as a constraint; the steps
# are far smaller): with the defaults (speed mode, 1e8) it stopped at 100 iterations on these QPs.
HPIPM_OPTIONS = {"inf": 1e5, "hpipm": {"mode": "robust", "iter_max": 100}}


@dataclass
class RecordedQp:
    """One QP as the SQP saw it: the non-zeros of ``h, q, a, lba, uba, lbd, ubd`` and the
    warm-start multipliers ``lam_x``, ``lam_a``."""

    data: tuple[np.ndarray, ...]
    lam_x: np.ndarray
    lam_a: np.ndarray


@dataclass
class Family:
    """The recorded QPs of one case and the problem they come from."""

    problem: NlpProblem
    qps: list[RecordedQp] = field(default_factory=list)


@contextmanager
def recording(qps: list[RecordedQp], problems: list[NlpProblem]) -> Iterator[None]:
    """While active, every QP a :class:`NewtonSqp` solves is appended to ``qps`` and every
    problem an :class:`NlpSolver` is made for to ``problems``."""
    original_step, original_init = newton_sqp.NewtonSqp._active_set_step, NlpSolver.__init__

    def step(self):  # the QP's matrices sit in the step's input buffers at this point
        qps.append(RecordedQp(tuple(b.copy() for b in self._step.inputs[:7]), self.lam_x.copy(), self.lam_g.copy()))
        return original_step(self)

    def init(self, problem):
        problems.append(problem)
        original_init(self, problem)

    newton_sqp.NewtonSqp._active_set_step, NlpSolver.__init__ = step, init
    try:
        yield
    finally:
        newton_sqp.NewtonSqp._active_set_step, NlpSolver.__init__ = original_step, original_init


def record_family(case: str, vehicle, steps: int) -> Family:
    """Run the closed loop of ``case`` (``VARIANT/PRESET``) with the fast solver and keep its QPs."""
    variant, weights = case.split("/")
    qps: list[RecordedQp] = []
    problems: list[NlpProblem] = []
    with recording(qps, problems):
        if variant == "FRENET":
            frenet_loop(vehicle, weights, "sqp", steps, Record(0))
        else:
            acc_loop(vehicle, variant, weights, "sqp", steps, Record(0))
    return Family(problems[0], qps)


def dense(sparsity: ca.Sparsity, nonzeros: np.ndarray) -> np.ndarray:
    """The dense matrix of ``nonzeros`` in ``sparsity``."""
    rows, cols = sparsity.get_triplet()
    matrix = np.zeros(sparsity.shape)
    matrix[rows, cols] = nonzeros
    return matrix


def nonzeros_of(sparsity: ca.Sparsity, matrix: np.ndarray) -> np.ndarray:
    """The entries of the dense ``matrix`` at the non-zeros of ``sparsity``, in its order."""
    rows, cols = sparsity.get_triplet()
    return np.ascontiguousarray(matrix[rows, cols])


class OcpForm:
    """The SQP's QP rewritten in the stage-wise form of HPIPM and FATROP (module docstring):
    variables ``[x0 u0 x1 u1 ... x_N]``, rows ``[dynamics0 constraints0 dynamics1 ...]``."""

    def __init__(self, layout: StageLayout, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity, augmentation: float = 0.0):
        self.augmentation = augmentation
        n, nx = layout.n, layout.nx
        index = lambda k, name: k * nx + layout.fields.index(name)  # noqa: E731 - original variable
        controls = ("j", "u", "b", "f") + (("slack",) if layout.has_gap else ())
        source: list[int] = []  # original variable of each new one, -1: F_prev
        self.fp_column: dict[int, int] = {}  # stage -> column of F_prev(k)
        self.n_x, self.n_u = [], []
        for k in range(n):
            states = [index(k, name) for name in ("s", "v", "a")]
            self.n_x.append(len(states) + (k > 0))
            source += states
            if k > 0:
                self.fp_column[k] = len(source)
                source.append(-1)
            stage_controls = [index(k, name) for name in controls]
            if k == n - 1:
                stage_controls += list(range(layout.n_stage_variables, layout.n_variables))
            self.n_u.append(len(stage_controls))
            source += stage_controls
        self.source = np.array(source)
        self.column = np.empty(layout.n_variables, dtype=int)  # new column of each original variable
        mapped = self.source >= 0
        self.column[self.source[mapped]] = np.flatnonzero(mapped)
        row_sources: list[tuple[int, float]] = []  # (original row, sign) or (-1 - k, 0): F(k) - F_prev(k+1) = 0
        self.n_g = []
        for k in range(n):
            if k < n - 1:
                names = layout.row_names(k + 1)
                first = layout.rows(k + 1).start
                row_sources += [(first + names.index(name), -1.0) for name in ("s", "v", "a")]
                row_sources.append((-1 - k, 0.0))
            rows = [r for r, name in zip(layout.rows(k), layout.row_names(k), strict=True) if name not in ("v", "s", "a") or k == 0]
            if k == n - 1:
                rows += list(range(layout.n_stage_rows, layout.n_rows))
            self.n_g.append(len(rows))
            row_sources += [(r, 1.0) for r in rows]
        self.fuel_rows = {k: layout.rows(k).start + layout.row_names(k).index("fuel") for k in range(1, n)}
        self.f_column = {k: index(k, "f") for k in range(n)}
        self.row_sources = row_sources
        self.stage_rows = np.array([sign > 0 for _, sign in row_sources])  # rows that are not dynamics
        self.h_sparsity_in, self.a_sparsity_in = h_sparsity, a_sparsity
        ones_h, ones_a = np.ones(h_sparsity.nnz()), np.ones(a_sparsity.nnz())
        h_pattern, a_pattern, _, _ = self._dense(ones_h, ones_a, np.zeros(a_sparsity.size1()), np.zeros(a_sparsity.size1()))
        if augmentation:  # the stage rows' C' C stays inside the stage blocks
            stage = a_pattern[self.stage_rows]
            h_pattern = h_pattern + stage.T @ stage
        self.h_sparsity = ca.Sparsity.triplet(*h_pattern.shape, *map(list, np.nonzero(h_pattern)))
        self.a_sparsity = ca.Sparsity.triplet(*a_pattern.shape, *map(list, np.nonzero(a_pattern)))

    @property
    def options(self) -> dict:
        """The plugins' structure options."""
        return {"N": len(self.n_u), "nx": self.n_x + [0], "nu": self.n_u + [0], "ng": self.n_g + [0]}

    def _dense(self, h: np.ndarray, a: np.ndarray, lba: np.ndarray, uba: np.ndarray) -> tuple[np.ndarray, ...]:
        h0, a0 = dense(self.h_sparsity_in, h), dense(self.a_sparsity_in, a)
        keep = self.source >= 0
        h_new = np.zeros((self.source.size, self.source.size))
        h_new[np.ix_(keep, keep)] = h0[np.ix_(self.source[keep], self.source[keep])]
        a_new = np.zeros((len(self.row_sources), self.source.size))
        lba_new, uba_new = np.zeros(len(self.row_sources)), np.zeros(len(self.row_sources))
        for r, (row, sign) in enumerate(self.row_sources):
            if row < 0:  # F(k) - F_prev(k+1) = 0
                k = -1 - row
                a_new[r, self.column[self.f_column[k]]], a_new[r, self.fp_column[k + 1]] = 1.0, -1.0
                continue
            a_new[r, keep] = sign * a0[row, self.source[keep]]
            lba_new[r], uba_new[r] = (lba[row], uba[row]) if sign > 0 else (-uba[row], -lba[row])
            fuel_stage = next((k for k, fr in self.fuel_rows.items() if fr == row), None)
            if fuel_stage is not None:  # F(k-1) -> F_prev(k)
                previous = self.column[self.f_column[fuel_stage - 1]]
                a_new[r, self.fp_column[fuel_stage]], a_new[r, previous] = a_new[r, previous], 0.0
        return h_new, a_new, lba_new, uba_new

    def qp(self, qp: RecordedQp) -> tuple[np.ndarray, ...]:
        """Non-zeros of ``h, q, a, lba, uba, lbd, ubd`` and warm start ``x0, lam_x0, lam_a0`` in this form."""
        h, q, a, lba, uba, lbd, ubd = qp.data
        h_new, a_new, lba_new, uba_new = self._dense(h, a, lba, uba)
        keep = self.source >= 0
        expand = lambda v, fill: np.where(keep, v[np.maximum(self.source, 0)], fill)  # noqa: E731
        q_new = expand(q, 0.0)
        if self.augmentation:  # + rho/2 |C y - b|^2 over the stage equality rows: zero on the feasible set
            equal = self.stage_rows & (lba_new == uba_new)
            c, b = a_new[equal], lba_new[equal]
            h_new = h_new + self.augmentation * c.T @ c
            q_new = q_new - self.augmentation * c.T @ b
        lam_a = np.array([sign * qp.lam_a[row] if row >= 0 else 0.0 for row, sign in self.row_sources])
        return (nonzeros_of(self.h_sparsity, h_new), q_new, nonzeros_of(self.a_sparsity, a_new), lba_new, uba_new,
                expand(lbd, -np.inf), expand(ubd, np.inf), np.zeros(self.source.size), expand(qp.lam_x, 0.0), lam_a)

    def step(self, y: np.ndarray) -> np.ndarray:
        """The original step of the solution ``y`` in this form."""
        return y[self.column]


@dataclass
class Contender:
    """One way of solving a family's QPs: ``solve(i) -> (step, ok)``, with set-up error ``error``."""

    name: str
    solve: Callable[[int], tuple[np.ndarray, bool]] | None
    error: str = ""
    times_us: list[float] = field(default_factory=list)
    steps: list[np.ndarray] = field(default_factory=list)
    failed: list[bool] = field(default_factory=list)
    internal_us: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    accepted: int = 0


def conic_contender(name: str, plugin: str, options: dict, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity,
                    inputs: list[tuple[np.ndarray, ...]], to_step: Callable[[np.ndarray], np.ndarray] = lambda y: y) -> Contender:
    """A CasADi conic ``plugin`` fed the QPs ``inputs`` (h, g, a, lba, uba, lbx, ubx, x0, lam_x0, lam_a0 each).

    Called with CasADi matrices made before the clock starts, not through numpy buffers: bound
    to buffers (:class:`BoundFunction`, which reuses one work vector), HPIPM returns the first
    QP's solution right and then zeros or the previous solution (its interface expects a zeroed
    work vector, which a plain call allocates afresh). ``internal_us``: the plugin's own timers.
    """
    try:
        solver = ca.conic(f"bench_{name}", plugin, {"h": h_sparsity, "a": a_sparsity}, {"error_on_fail": False, **options})
    except RuntimeError as exc:
        return Contender(name, None, error=last_line(exc))
    labels = ("h", "g", "a", "lba", "uba", "lbx", "ubx", "x0", "lam_x0", "lam_a0")
    shapes = (h_sparsity, None, a_sparsity) + (None,) * 7
    arguments = [{label: ca.DM(shape, values) if shape is not None else ca.DM(values) for label, shape, values in zip(labels, shapes, qp, strict=True)}
                 for qp in inputs]

    def solve(i: int) -> tuple[np.ndarray, bool]:
        start = time.perf_counter()
        try:
            out = solver.call(arguments[i])
        except RuntimeError as exc:
            contender.times_us.append(1e6 * (time.perf_counter() - start))
            contender.error = contender.error or last_line(exc)
            return np.full(h_sparsity.size1(), np.nan), False
        contender.times_us.append(1e6 * (time.perf_counter() - start))
        stats = solver.stats()
        contender.internal_us.append(1e6 * sum(stats.get(f"t_wall_{part}", 0.0) for part in ("preprocessing", "solver", "postprocessing")))
        contender.iterations.append(int(stats.get("iter_count", -1)))
        return to_step(np.array(out["x"]).ravel()), bool(stats.get("success", True))

    contender = Contender(name, solve)
    return contender


def last_line(exc: Exception) -> str:
    """The informative line of a CasADi error message."""
    lines = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    informative = [line for line in lines if "Assertion" in line or "rror" in line and "Function::call" not in line]
    return (informative or lines)[-1]


def sqp_contenders(family: Family) -> list[Contender]:
    """``current``, ``as_step``, ``qr_step`` and ``qrqp``: the SQP's own QP machinery on the
    recorded QPs."""
    functions = family.problem.sqp
    nx, na = family.qps[0].lam_x.size, family.qps[0].lam_a.size
    marks = (np.zeros(nx), np.zeros(na))
    data = [np.zeros(functions.step.nnz_in(i)) for i in range(7)]
    library = kkt_library()
    if library is None:
        raise SystemExit("qp_solvers.py needs a C compiler (the SQP's LDL' step)")
    step = KktStep(library, functions.kkt, (*data, *marks))
    (qr_function,) = compiled_functions([functions.step], "the QR step of the SQP")
    qr_step = BoundFunction(qr_function, dict(enumerate((*data, *marks))))
    lam_x0, lam_a0 = np.zeros(nx), np.zeros(na)
    qrqp = BoundFunction(functions.qp, dict(enumerate((*data, np.zeros(nx), lam_x0, lam_a0))))

    def load(i: int) -> None:
        qp = family.qps[i]
        for buffer, values in zip(data, qp.data, strict=True):
            buffer[:] = values
        marks[0][:], marks[1][:] = qp.lam_x, qp.lam_a
        lam_x0[:], lam_a0[:] = qp.lam_x, qp.lam_a

    def current(i: int) -> tuple[np.ndarray, bool]:
        load(i)
        start = time.perf_counter()
        (accepted, d, *_), _ = step.solve(newton_sqp.ACTIVE_SET_UPDATES, newton_sqp.HOMOTOPY_STEPS, newton_sqp.HOMOTOPY_VISITS)
        ok = bool(accepted[0])
        if not ok:
            d = qrqp()[0]
            ok = bool(qrqp.stats()["success"])
        contenders[0].times_us.append(1e6 * (time.perf_counter() - start))
        return d.copy(), ok

    def one_step(contender: Contender, implementation: Callable[[], list[np.ndarray]]) -> Callable[[int], tuple[np.ndarray, bool]]:
        def solve(i: int) -> tuple[np.ndarray, bool]:
            load(i)
            start = time.perf_counter()
            accepted, d = implementation()[:2]
            contender.times_us.append(1e6 * (time.perf_counter() - start))
            contender.accepted += bool(accepted[0])
            return d.copy(), bool(accepted[0])
        contender.solve = solve
        return contender

    def qrqp_solve(i: int) -> tuple[np.ndarray, bool]:
        load(i)
        start = time.perf_counter()
        d = qrqp()[0]
        contenders[-1].times_us.append(1e6 * (time.perf_counter() - start))
        return d.copy(), bool(qrqp.stats()["success"])

    contenders = [Contender("current", current), one_step(Contender("as_step", None), step),
                  one_step(Contender("qr_step", None), qr_step), Contender("qrqp", qrqp_solve)]
    return contenders


PLUGINS = ("qrqp_call", "hpipm", "hpipm_aug", "fatrop", "daqp", "qpoases", "qpoases_sparse", "qpoases_schur")
# FATROP fails every EMATO-R QP (CasADi 3.8.2: 'Assertion "*objective_scale==1" failed' in
# fatrop_conic_interface.cpp) and crashes the process on the Frenet QPs: only on request.
DEFAULT_PLUGINS = tuple(name for name in PLUGINS if name != "fatrop")
GIVE_UP_AFTER = 10  # a plugin that fails the first this many QPs is not called on the others


def plugin_contenders(family: Family, names: tuple[str, ...] = DEFAULT_PLUGINS) -> list[Contender]:
    """The CasADi QP plugins ``names`` on the family's QPs (the OCP form for HPIPM and FATROP)."""
    functions = family.problem.sqp
    h_sp, a_sp = functions.step.sparsity_in(0), functions.step.sparsity_in(2)
    plain = [(*qp.data, np.zeros(qp.lam_x.size), qp.lam_x, qp.lam_a) for qp in family.qps]
    ocp = OcpForm(family.problem.layout, h_sp, a_sp)
    augmented = OcpForm(family.problem.layout, h_sp, a_sp, HPIPM_AUGMENTATION)
    ocp_inputs = [ocp.qp(qp) for qp in family.qps] if {"hpipm", "fatrop"} & set(names) else []
    augmented_inputs = [augmented.qp(qp) for qp in family.qps] if "hpipm_aug" in names else []
    quiet_qpoases = {"printLevel": "none"}
    makers = {
        "qrqp_call": lambda: conic_contender("qrqp_call", "qrqp", newton_sqp.qp_options(family.problem.settings.qp_max_iter), h_sp, a_sp, plain),
        "hpipm": lambda: conic_contender("hpipm", "hpipm", {**ocp.options, **HPIPM_OPTIONS}, ocp.h_sparsity, ocp.a_sparsity, ocp_inputs, ocp.step),
        "hpipm_aug": lambda: conic_contender("hpipm_aug", "hpipm", {**augmented.options, **HPIPM_OPTIONS}, augmented.h_sparsity,
                                             augmented.a_sparsity, augmented_inputs, augmented.step),
        "fatrop": lambda: conic_contender("fatrop", "fatrop", {**ocp.options, "structure_detection": "manual"},
                                          ocp.h_sparsity, ocp.a_sparsity, ocp_inputs, ocp.step),
        "daqp": lambda: conic_contender("daqp", "daqp", {}, h_sp, a_sp, plain),
        "qpoases": lambda: conic_contender("qpoases", "qpoases", quiet_qpoases, h_sp, a_sp, plain),
        "qpoases_sparse": lambda: conic_contender("qpoases_sparse", "qpoases", {**quiet_qpoases, "sparse": True}, h_sp, a_sp, plain),
        "qpoases_schur": lambda: conic_contender("qpoases_schur", "qpoases", {**quiet_qpoases, "schur": True}, h_sp, a_sp, plain),
    }
    return [makers[name]() for name in names]


@contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence what the plugins' C code prints (qpOASES' banner, FATROP's iterations)."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def objective_and_violation(qp: RecordedQp, sparsities: tuple[ca.Sparsity, ca.Sparsity], d: np.ndarray) -> tuple[float, float]:
    """``d' H d / 2 + q' d`` and the largest bound or row violation of step ``d`` in ``qp``."""
    h, q, a, lba, uba, lbd, ubd = qp.data
    ad = dense(sparsities[1], a) @ d
    violation = max(np.max(lba - ad), np.max(ad - uba), np.max(lbd - d), np.max(d - ubd), 0.0)
    return float(0.5 * d @ dense(sparsities[0], h) @ d + q @ d), float(violation)


def measure(family: Family, plugins: tuple[str, ...] = DEFAULT_PLUGINS) -> dict:
    """Every contender on every QP of ``family`` (QP by QP), and the summary per contender."""
    with quiet_stdout():
        contenders = sqp_contenders(family) + plugin_contenders(family, plugins)
        for contender in (c for c in contenders if c.solve is not None):
            for i in range(len(family.qps)):
                d, ok = contender.solve(i)
                contender.steps.append(d)
                contender.failed.append(not (ok and np.isfinite(d).all()))
                if len(contender.failed) == GIVE_UP_AFTER and all(contender.failed):
                    break
    functions = family.problem.sqp
    sparsities = (functions.step.sparsity_in(0), functions.step.sparsity_in(2))
    reference = next(c for c in contenders if c.name == "qrqp")
    reference_checks = [objective_and_violation(qp, sparsities, d) for qp, d in zip(family.qps, reference.steps, strict=True)]
    reference_objectives = [objective for objective, _ in reference_checks]
    # qrqp can report success on a step that breaks a bound: such a QP is no reference.
    reference_bad = [bad or violation > ERROR_TOLERANCE for bad, (_, violation) in zip(reference.failed, reference_checks, strict=True)]
    base = float(np.median(contenders[0].times_us))
    rows = {}
    for c in contenders:
        if c.solve is None:
            rows[c.name] = {"error": c.error}
            continue
        errors, gaps, violations = [], [], []
        for qp, d, r, r_objective, bad, ref_bad in zip(family.qps, c.steps, reference.steps, reference_objectives, c.failed, reference_bad,
                                                       strict=False):  # a plugin given up on has fewer
            if bad or ref_bad:
                continue
            errors.append(float(np.max(np.abs(d - r)) / max(1.0, float(np.max(np.abs(r))))))
            objective, violation = objective_and_violation(qp, sparsities, d)
            gaps.append((objective - r_objective) / max(1.0, abs(r_objective)))
            violations.append(violation)
        wrong = sum(e > ERROR_TOLERANCE for e in errors)
        median = float(np.median(c.times_us))
        row = {"median_us": round(median, 1), "p95_us": round(float(np.percentile(c.times_us, 95)), 1),
               "ratio_to_current": round(median / base, 3), "max_rel_error": max(errors) if errors else None,
               "attempted": len(c.failed), "failed": sum(c.failed) + wrong, "reported_failures": sum(c.failed), "off_qrqp": wrong,
               "obj_gap_min": min(gaps) if gaps else None, "obj_gap_max": max(gaps) if gaps else None,
               "max_violation": max(violations) if violations else None}
        if any(c.internal_us):
            row["internal_median_us"] = round(float(np.median(c.internal_us)), 1)
        if c.iterations and np.median(c.iterations) > 0:  # qpOASES reports none
            row["iterations_median"] = float(np.median(c.iterations))
        if c.error:
            row["first_error"] = c.error
        if c.name in ("as_step", "qr_step"):
            row["accepted_share"] = round(c.accepted / len(family.qps), 3)
            row["failed"] = None  # a rejected active set is not a failure: the updates follow
        rows[c.name] = row
    return {"qps": len(family.qps), "qrqp_failed": sum(reference.failed),
            "qrqp_infeasible": sum(reference_bad) - sum(reference.failed), "n_variables": family.qps[0].lam_x.size,
            "n_rows": family.qps[0].lam_a.size, "solvers": rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="40 closed-loop steps per case (under 30 s)")
    parser.add_argument("--steps", type=int, default=None, help="closed-loop steps per case (default 150, quick 40)")
    parser.add_argument("--vehicle", default="truck")
    parser.add_argument("--case", action="append", default=None, metavar="VARIANT/PRESET",
                        help=f"instance family (repeatable; default {', '.join(CASES)})")
    parser.add_argument("--plugin", action="append", default=None, choices=PLUGINS,
                        help="time these plugins (repeatable; default all but fatrop; current, as_step, qr_step and qrqp always run)")
    args = parser.parse_args()
    steps = args.steps or (40 if args.quick else 150)
    vehicle = vehicles.load(args.vehicle)
    load_before = os.getloadavg()
    started = time.perf_counter()
    results = {}
    for case in args.case or CASES:
        family = record_family(case, vehicle, steps)
        results[case] = measure(family, tuple(args.plugin or DEFAULT_PLUGINS))
    report = {"vehicle": args.vehicle, "steps": steps, "casadi": ca.__version__, "cpu_count": os.cpu_count(),
              "load_average_before": [round(x, 2) for x in load_before],
              "load_average_after": [round(x, 2) for x in os.getloadavg()],
              "wall_s": round(time.perf_counter() - started, 1), "results": results}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
    return 0


def print_table(report: dict) -> None:
    print(f"vehicle {report['vehicle']}, {report['steps']} steps per case, casadi {report['casadi']}, load "
          f"{report['load_average_before']} -> {report['load_average_after']}, {report['wall_s']} s; ratios from this one run")
    for case, result in report["results"].items():
        print(f"\n{case}: {result['qps']} QPs ({result['n_variables']} variables, {result['n_rows']} rows), qrqp failed {result['qrqp_failed']}, "
              f"qrqp's step off the bounds (> {ERROR_TOLERANCE:g}, not compared) {result['qrqp_infeasible']}")
        print(f"  {'solver':15} {'median us':>10} {'p95 us':>10} {'ratio':>7} {'max err':>9} {'fail':>5} {'obj gap min/max':>19} {'viol':>8}")
        for name, row in result["solvers"].items():
            if "error" in row:
                print(f"  {name:15} not built: {row['error']}")
                continue
            number = lambda value, spec: "-" if value is None else format(value, spec)  # noqa: E731
            gaps = f"{number(row['obj_gap_min'], '.1e')}/{number(row['obj_gap_max'], '.1e')}"
            extra = f"  accepted {row['accepted_share']:.0%}" if "accepted_share" in row else ""
            extra += f"  internal {row['internal_median_us']:.0f}" if "internal_median_us" in row else ""
            extra += f"  iters {row['iterations_median']:g}" if "iterations_median" in row else ""
            extra += f"  (gave up after {row['attempted']} QPs)" if row["attempted"] < result["qps"] else ""
            extra += f"  ({row['first_error']})" if "first_error" in row else ""
            print(f"  {name:15} {row['median_us']:10.1f} {row['p95_us']:10.1f} {row['ratio_to_current']:7.2f} "
                  f"{number(row['max_rel_error'], '.1e'):>9} {number(row['failed'], 'd'):>5} {gaps:>19} {number(row['max_violation'], '.0e'):>8}{extra}")

if __name__ == "__main__":
    sys.exit(main())
