"""Settings of the EMATO NLP solvers, in one place (the scenario's ``solver`` section).

Kept apart from :mod:`emato_sumo.planning.nlp` so that reading a scenario does not import
CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import Field
from typing_extensions import Annotated

SolverMethod = Literal["sqp", "ipopt"]


@dataclass(frozen=True)
class SolverSettings:
    """How the EMATO NLPs are solved.

    ``method``: ``sqp`` (the fast full-step SQP, warm-started every step) or ``ipopt``; the
    first (cold) solve of an ego and any failed fast solve are made by IPOPT.
    """

    method: Annotated[SolverMethod, Field(description="sqp (fast, warm-started) or ipopt")] = "sqp"
    sqp_max_iter: Annotated[int, Field(ge=1, le=1000, description="SQP iterations per solve before IPOPT takes over")] = 10
    sqp_tolerance: Annotated[float, Field(gt=0, lt=1, description="SQP stopping test: relative infeasibility and stationarity")] = 1e-6
    qp_max_iter: Annotated[int, Field(ge=1, le=10000, description="iterations of one QP (qrqp) before it counts as failed")] = 100
    ipopt_tolerance: Annotated[float, Field(gt=0, lt=1, description="IPOPT's tol (the reference's 1e-8)")] = 1e-8
    ipopt_max_iter: Annotated[int, Field(ge=1, le=100000, description="IPOPT iterations per solve")] = 500
    gap_penalty: Annotated[float, Field(gt=0, allow_inf_nan=False, description="exact L1 penalty per metre of gap violation and sample")] = 1e4
    feasibility_tolerance: Annotated[float, Field(gt=0, lt=1, description="largest relative bound violation of an accepted solution")] = 1e-6
