"""Ctrl-C inside a CasADi solve stops the run as a KeyboardInterrupt, never as a solver failure.

A real SIGINT is sent to the test process by a separate ``kill`` after a delay, while the
solver works (CasADi does not release the GIL, so a thread could not send it mid-solve).
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.buffered import BoundFunction
from emato_sumo.planning.solver.newton_sqp import qp_options
from emato_sumo.planning.solver.nlp import Variant
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS
from emato_sumo.world import road, vehicles

DT = 0.1


def interrupt_during(work: Callable[[], None], delay_s: float, patience_s: float = 5.0) -> KeyboardInterrupt | None:
    """Run ``work`` repeatedly while a SIGINT arrives after ``delay_s``; the interrupt raised,
    or ``None`` when ``work`` went on for ``patience_s`` after it (the interrupt was swallowed)."""
    killer = subprocess.Popen(["sh", "-c", f"sleep {delay_s}; kill -INT {os.getpid()}"])
    try:
        deadline = time.monotonic() + delay_s + patience_s
        while time.monotonic() < deadline:
            work()
    except KeyboardInterrupt as exc:
        return exc
    finally:
        killer.wait()
    return None


def test_an_interrupt_inside_qrqp_is_a_keyboard_interrupt() -> None:
    """qrqp turns a SIGINT into a RuntimeError ending in 'KeyboardInterrupt'."""
    m = 400
    rng = np.random.default_rng(0)
    factor = rng.normal(size=(m, m))
    qp = ca.conic("interrupt_qp", "qrqp", {"h": ca.Sparsity.dense(m, m), "a": ca.Sparsity.dense(m, m)}, qp_options(100000))
    inputs = [(factor @ factor.T).ravel(), rng.normal(size=m), rng.normal(size=m * m), -np.ones(m), np.ones(m),
              np.full(m, -1e-3), np.full(m, 1e-3), np.zeros(m), np.zeros(m), np.zeros(m)]
    call = BoundFunction(qp, dict(enumerate(inputs)))
    interrupt = interrupt_during(call, 0.3)
    assert interrupt is not None and str(interrupt) == "interrupted in interrupt_qp" and innermost_file(interrupt) == "buffered.py"
    assert isinstance(interrupt.__cause__, RuntimeError), "qrqp's own error, converted"


def acc_loop(settings: SolverSettings) -> Callable[[], None]:
    """One EMATO-R closed-loop step per call."""
    truck = vehicles.load("truck")
    planner = EmatoAcc(truck, Variant.R, AccSettings(), PRESETS["jerk"], Horizon(50, DT), settings)
    slope = road.named("rolling").slope_rad
    state = {"ego": EgoState(48.0, 15.0, 0.0), "applied": 0.0, "step": 0}

    def step() -> None:
        t = state["step"] * DT
        leader = constant_acceleration_prediction(100.0 + 15.0 * t + 20 * np.sin(t / 3), 15.0 + 6.7 * np.cos(t / 3), -2.2 * np.sin(t / 3), 51, DT)
        plan = planner.plan(state["ego"], leader, slope)
        state["ego"], state["applied"] = execute_first_step(state["ego"], plan, state["applied"], truck.limits.jerk_max_mps3, DT)
        state["step"] += 1

    step()  # the first (cold) solve and the setup happen before the interrupt
    return step


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ipopt", "sqp"])
def test_an_interrupt_stops_a_closed_loop_of_solves(method: str) -> None:
    """Landing in IPOPT (a SystemError caused by the interrupt) or anywhere in the SQP (qrqp,
    the compiled or virtual-machine functions, the LDL' step in C), the interrupt ends the loop
    at once."""
    settings = SolverSettings(method=method, cold_method=method)
    landed_in_compiled = 0
    for _ in range(5):
        interrupt = interrupt_during(acc_loop(settings), 0.4)
        assert interrupt is not None, "the interrupt was swallowed: the loop went on"
        landed_in_compiled += innermost_file(interrupt) in ("buffered.py", "kkt_step.py")
    assert landed_in_compiled >= 1, "at least one interrupt landed inside a compiled evaluation (CasADi's or the LDL' step)"


def innermost_file(exc: BaseException) -> str:
    """File name of the frame that raised ``exc``."""
    tb = exc.__traceback__
    while tb.tb_next is not None:
        tb = tb.tb_next
    return os.path.basename(tb.tb_frame.f_code.co_filename)
