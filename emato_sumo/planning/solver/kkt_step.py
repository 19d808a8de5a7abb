"""The QP step on a given active set by a sparse ``L D L'`` in C: the fast twin of
:func:`~emato_sumo.planning.solver.active_set_step.active_set_step`.

Same inputs, outputs and verdicts (the module docstring of
:mod:`~emato_sumo.planning.solver.active_set_step` states the method); what differs is the linear
algebra. The active set's KKT system is solved in its symmetric form (``kkt_step.c``): the
held variables and released rows become identity rows and columns, the rest, ``[H A'; A 0]``
on the free variables and held rows, is regularised by ``+REGULARIZATION`` on the free
variables' and ``-REGULARIZATION`` on the held rows' diagonal, factorised without pivoting in
an approximate-minimum-degree order found once per problem (:class:`KktPattern`), and refined
against the unregularised matrix (at most ``REFINEMENTS`` times) until its residual is far
below the acceptance test's. A factorisation that loses accuracy (a pivot near zero: the
matrix is indefinite) fails the residual test and the step is not accepted, as a wrong active
set is not; an exactly zero pivot (a held row eliminated before the variables it couples,
the ``1 / REGULARIZATION`` terms cancelling) leaves the step NaN, and the SQP takes CasADi's
QR step on that set instead (:mod:`~emato_sumo.planning.solver.newton_sqp`). Measured by
``benchmarks/qp_solvers.py`` (the closed-loop QPs of EMATO-R with the ``acc_2024`` weights, truck, N = 50: 402 variables, 348 rows, 249 QPs; medians of one
run): 44 us per step against 128 us for CasADi's QR step compiled (2.9-3.0 times as fast on
all three families of QPs), the steps within 5e-12 (relative) of qrqp's; ``L`` holds 1 877
non-zeros against 1 893 in the upper triangle of the KKT matrix, so the factorisation is cheap
and most of the time goes to the assembly, one or two refinement steps and the checks.

:meth:`KktStep.solve` solves a whole QP from the marked set (``kkt_solve`` in the C file):
the step on it and a few primal-dual updates of it, as the CasADi path takes them, then, when
those do not find the solution, a primal-dual homotopy from the current point (a zero step,
the current multipliers): each step solves on the current set and moves along the segment to
that solution until a free value reaches a bound it kept (the bound joins the set) or a held
multiplier of the right sign reaches zero (it leaves), one change per step, as an active-set
method does; where nothing blocks and the end point is still not the solution (bounds
violated, or multipliers of the wrong sign, already at the start of the segment), the
primal-dual update follows. The updates find the solution in one or two changes where the
active set moves by a few bounds at once (the ``jerk`` and ``general`` weights); on nearly
linear QPs (the fuel-only weights) they overshoot, and the homotopy solves those in a few
changes. The homotopy gives up (``qrqp`` follows, as at its cap) when it solves on the same
active set for the ``max_visits``-th time: it cycles, typically between two degenerate sets
(a bound that joins at a zero share of the segment and leaves again). Measured by
``benchmarks/homotopy.py`` on the QPs of EMATO-B's closed loops (truck, flat, the first 400 s
of each of the seven cycles: 45 733 QPs): 431 homotopies ran to the 200-step cap, none of
them solved, and took 57 % of all steps on sets; with ``max_visits = 3`` 466 homotopies were
given up (7 still reach the cap), the steps on sets fell from 169 975 to 98 155 and the CPU
time of the QPs' steps to 0.48 of before, every QP's verdict and every solved QP's outputs
unchanged to the bit.

The C file is compiled once per machine by :data:`~emato_sumo.planning.solver.compiled.C_COMPILER`
into the cache of :mod:`~emato_sumo.core.native`; without a C compiler :func:`kkt_library` is ``None``
and the SQP uses the CasADi step.
"""

from __future__ import annotations

import ctypes
import weakref
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np

from emato_sumo.core.native import compiled_source
from emato_sumo.planning.solver.active_set_step import (
    DUAL_TOLERANCE,
    PRIMAL_TOLERANCE,
    RESIDUAL_TOLERANCE,
)
from emato_sumo.planning.solver.compiled import C_COMPILER

SOURCE = Path(__file__).with_name("kkt_step.c")
KKT_SYMBOLS = ("kkt_new", "kkt_step", "kkt_solve", "kkt_free")  # the functions of the compiled step
REGULARIZATION = 1e-10  # of the diagonal before factorising, removed again by refinement
REFINEMENTS = 5  # iterative refinement steps at most


def _csc(sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """Column pointers and row indices of ``sparsity`` as C ints."""
    return np.asarray(sparsity.colind(), dtype=np.intc), np.asarray(sparsity.row(), dtype=np.intc)


@dataclass(frozen=True, eq=False)
class KktPattern:
    """The symbolic part of the step for QPs with these sparsities of ``H`` (full, symmetric)
    and ``A``: both in CSC, and the upper triangle of the KKT matrix ``[H A'; A 0]`` (every
    diagonal entry included) in the fill-reducing order ``perm`` (``perm[new] = old``), each
    entry with its source value (an index into the values of ``H`` then ``A``, -1: none) and
    its unpermuted row and column."""

    nx: int
    na: int
    h_col: np.ndarray
    h_row: np.ndarray
    a_col: np.ndarray
    a_row: np.ndarray
    k_col: np.ndarray
    k_row: np.ndarray
    k_src: np.ndarray
    k_orow: np.ndarray
    k_ocol: np.ndarray
    perm: np.ndarray

    @classmethod
    def of(cls, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity) -> KktPattern:
        """The pattern of QPs with these sparsities."""
        nx, na = h_sparsity.size1(), a_sparsity.size1()
        n = nx + na
        h_col, h_row = _csc(h_sparsity)
        a_col, a_row = _csc(a_sparsity)
        h_cols = np.repeat(np.arange(nx), np.diff(h_col))
        a_cols = np.repeat(np.arange(nx), np.diff(a_col))
        # Entries of the symmetric KKT matrix (row, column, source), both triangles.
        rows = np.concatenate([h_row, nx + a_row, a_cols, np.arange(n)])
        cols = np.concatenate([h_cols, a_cols, nx + a_row, np.arange(n)])
        src = np.concatenate([np.arange(h_row.size), h_row.size + np.arange(a_row.size), h_row.size + np.arange(a_row.size), np.full(n, -1)])
        kkt = ca.Sparsity.triplet(n, n, rows.tolist(), cols.tolist())
        perm = np.asarray(kkt.amd(), dtype=np.intc)
        position = np.empty(n, dtype=np.intc)
        position[perm] = np.arange(n, dtype=np.intc)
        new_row, new_col = position[rows], position[cols]
        upper = new_row <= new_col
        # One entry per position: a value source before the bare diagonal (-1 sorts last).
        order = np.lexsort((-src[upper], new_row[upper], new_col[upper]))
        k_row, k_col, k_src = new_row[upper][order], new_col[upper][order], src[upper][order]
        first = np.ones(k_row.size, dtype=bool)
        first[1:] = (k_row[1:] != k_row[:-1]) | (k_col[1:] != k_col[:-1])
        k_row, k_col, k_src = k_row[first], k_col[first], k_src[first]
        pointers = np.searchsorted(k_col, np.arange(n + 1)).astype(np.intc)
        return cls(nx, na, h_col, h_row, a_col, a_row, pointers, k_row.astype(np.intc), k_src.astype(np.intc),
                   perm[k_row].astype(np.intc), perm[k_col].astype(np.intc), perm)


@cache
def kkt_library() -> ctypes.CDLL | None:
    """The compiled step (loaded once per process), ``None`` without a working C compiler or a
    library that loads (see :func:`~emato_sumo.core.native.cached_library`)."""
    path = compiled_source(SOURCE, "the LDL' step of the SQP", C_COMPILER, KKT_SYMBOLS)
    if path is None:
        return None
    library = ctypes.CDLL(str(path))
    library.kkt_new.restype = ctypes.c_void_p
    library.kkt_new.argtypes = ([ctypes.c_int] * 4 + [ctypes.c_void_p] * 10 + [ctypes.c_double] * 4 + [ctypes.c_int]
                                + [ctypes.c_void_p] * 15)
    library.kkt_step.restype = None
    library.kkt_step.argtypes = [ctypes.c_void_p]
    library.kkt_solve.restype = ctypes.c_int
    library.kkt_solve.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]
    library.kkt_free.restype = None
    library.kkt_free.argtypes = [ctypes.c_void_p]
    return library


class KktStep:
    """The step on numpy buffers, like a :class:`~emato_sumo.planning.solver.buffered.BoundFunction` of
    :func:`~emato_sumo.planning.solver.active_set_step.active_set_step`: reads ``inputs`` (``h, q, a,
    lba, uba, lbd, ubd, lam_x, lam_a``: the given arrays, read in place) and writes
    :attr:`outputs` (``accepted, d, lam_a_step, lam_x_step, next_lam_x, next_lam_a``)."""

    def __init__(self, library: ctypes.CDLL, pattern: KktPattern, inputs: tuple[np.ndarray, ...]):
        nx, na = pattern.nx, pattern.na
        sizes = (pattern.h_row.size, nx, pattern.a_row.size, na, na, nx, nx, nx, na)
        for array, size in zip(inputs, sizes, strict=True):
            if array.dtype != np.float64 or not array.flags.c_contiguous or array.size != size:
                raise ValueError(f"the LDL' step needs contiguous float64 buffers of sizes {sizes}")
        self.inputs = list(inputs)
        self.outputs = [np.zeros(1), np.zeros(nx), np.zeros(na), np.zeros(nx), np.zeros(nx), np.zeros(na)]
        self._pattern = pattern  # the context points into its arrays, and into the buffers
        ints = (pattern.h_col, pattern.h_row, pattern.a_col, pattern.a_row, pattern.k_col, pattern.k_row,
                pattern.k_src, pattern.k_orow, pattern.k_ocol, pattern.perm)
        context = library.kkt_new(nx, na, pattern.h_row.size, pattern.k_row.size,
                                  *(a.ctypes.data for a in ints), REGULARIZATION, PRIMAL_TOLERANCE, DUAL_TOLERANCE,
                                  RESIDUAL_TOLERANCE, REFINEMENTS, *(a.ctypes.data for a in (*inputs, *self.outputs)))
        if not context:
            raise MemoryError("the LDL' step could not allocate its workspace")
        self._step, self._solve = library.kkt_step, library.kkt_solve
        self._context = context
        weakref.finalize(self, library.kkt_free, context)

    def __call__(self) -> list[np.ndarray]:
        """Take the step on the marked active set; the outputs are the buffers."""
        self._step(self._context)
        return self.outputs

    def solve(self, max_updates: int, max_steps: int, max_visits: int) -> tuple[list[np.ndarray], int]:
        """The QP's solution from the marks, read as the current multipliers: the step on the
        marked set, at most ``max_updates`` primal-dual updates of it, then at most
        ``max_steps`` steps of the homotopy, which gives up when it solves on one set for the
        ``max_visits``-th time (0: never; see the module docstring). Returns the outputs
        (``accepted`` = 1 when the solution was found) and the steps on sets taken."""
        steps = self._solve(self._context, max_updates, max_steps, max_visits)
        return self.outputs, steps
