"""Settings of the EMATO NLP solvers, in one place (the scenario's ``solver`` section).

Kept apart from :mod:`emato_sumo.planning.solver.nlp` so that reading a scenario does not import
CasADi.

Compilation: with ``compiled`` true the NLP's functions are compiled to C once per machine and
loaded from a cached library (:mod:`emato_sumo.planning.solver.compiled`; several times faster, same
results). Its default is the machine-wide ``EMATO_COMPILE`` environment variable (``0``: off,
anything else or unset: on), read by :func:`compile_by_default` and nowhere else; the test
suite sets ``EMATO_COMPILE=0``. The SQP's active-set step is C of the package's own
(:mod:`emato_sumo.planning.solver.kkt_step`), compiled once per machine wherever a C compiler is at
hand, whatever ``compiled`` says (it takes gcc about a second); without a compiler the SQP
takes CasADi's QR step instead (same verdicts, about three times slower).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Annotated, Literal, get_args

from pydantic import Field

SolverMethod = Literal["sqp", "ipopt"]
SOLVER_METHODS: tuple[str, ...] = get_args(SolverMethod)
COMPILE_ENV = "EMATO_COMPILE"


def compile_by_default() -> bool:
    """Whether NLP functions are compiled unless a scenario says otherwise: false when the
    environment variable ``EMATO_COMPILE`` is ``0``."""
    return os.environ.get(COMPILE_ENV, "1") != "0"


@dataclass(frozen=True)
class SolverSettings:
    """How the EMATO NLPs are solved.

    ``method``: ``sqp`` (the fast full-step SQP, warm-started every step) or ``ipopt``;
    ``cold_method`` makes a solve without a warm start (an ego's first; after a failure the
    shifted primal is kept as the warm start, so the next solve is made by ``method``); a
    failed fast solve is redone by IPOPT.
    """

    method: Annotated[SolverMethod, Field(description="sqp (fast, warm-started) or ipopt")] = "sqp"
    cold_method: Annotated[SolverMethod, Field(description="solver of a solve without a warm start (an ego's first)")] = "ipopt"
    # Warm-started solves take 1-3 SQP iterations; a solve that needs more than the cap is
    # handed to IPOPT.
    sqp_max_iter: Annotated[int, Field(ge=1, le=1000, description="SQP iterations per solve before IPOPT takes over")] = 10
    # At 1e-6 the objective is within 5.4e-8 (relative) of IPOPT's at tol 1e-11 on the ACC
    # variants, with the same active set (benchmarks/solver.py).
    sqp_tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False, description="SQP stopping test: relative infeasibility and stationarity")] = 1e-6
    qp_max_iter: Annotated[int, Field(ge=1, le=10000, description="iterations of one QP (qrqp) before it counts as failed")] = 100
    ipopt_tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False, description="IPOPT's tol (the reference's 1e-8)")] = 1e-8
    # A rescue that needs more than 500 iterations is of no use 0.1 s later (infeasible instances).
    ipopt_max_iter: Annotated[int, Field(ge=1, le=100000, description="IPOPT iterations per solve")] = 500
    gap_penalty: Annotated[float, Field(gt=0, allow_inf_nan=False, description="exact L1 penalty per metre of gap violation and sample")] = 1e4
    feasibility_tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False, description="largest relative bound violation of an accepted solution")] = 1e-6
    compiled: Annotated[bool, Field(description="compile the NLP functions to C (default: on unless EMATO_COMPILE=0)")] = field(default_factory=compile_by_default)

    def __post_init__(self) -> None:
        # A scenario's values are checked against the annotations when it is read; settings
        # made in Python are not, and an unknown method would otherwise run IPOPT silently.
        for method in (self.method, self.cold_method):
            if method not in SOLVER_METHODS:
                raise ValueError(f"unknown NLP solver {method!r}: allowed {', '.join(SOLVER_METHODS)}")
