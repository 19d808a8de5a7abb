"""The ``L D L'`` step in C: its symbolic pattern, and the same SQP iterates as CasADi's QR step
on closed-loop EMATO instances (the small QPs with known solutions are in
test_active_set_step.py, for both implementations)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver import newton_sqp
from emato_sumo.planning.solver.kkt_step import KktPattern, kkt_library
from emato_sumo.planning.solver.nlp import Variant
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import preset
from emato_sumo.world import road

pytestmark = pytest.mark.skipif(kkt_library() is None, reason="the LDL' step needs a C compiler")

DT = 0.1
SLOPE = road.named("rolling").slope_rad


def test_the_pattern_holds_each_entry_of_the_kkt_upper_triangle_once() -> None:
    rng = np.random.default_rng(4)
    h = np.diag(rng.uniform(1, 2, 6))
    h[0, 3] = h[3, 0] = 0.5
    h[5, 5] = 0.0  # a variable without curvature: its diagonal has no H entry
    a = np.zeros((3, 6))
    a[0, :2], a[1, 2:5], a[2, [0, 5]] = 1.0, (2.0, -1.0, 0.5), (3.0, 1.0)
    hs, as_ = ca.DM(ca.sparsify(ca.DM(h))), ca.DM(ca.sparsify(ca.DM(a)))
    pattern = KktPattern.of(hs.sparsity(), as_.sparsity())
    n = 9
    assert sorted(pattern.perm) == list(range(n))
    values = np.concatenate([np.array(hs.nonzeros()), np.array(as_.nonzeros())])
    rebuilt = np.zeros((n, n))
    for column in range(n):
        for p in range(pattern.k_col[column], pattern.k_col[column + 1]):
            row = pattern.k_row[p]
            assert row <= column, "upper triangle"
            assert (pattern.perm[row], pattern.perm[column]) == (pattern.k_orow[p], pattern.k_ocol[p])
            value = values[pattern.k_src[p]] if pattern.k_src[p] >= 0 else 0.0
            rebuilt[pattern.k_orow[p], pattern.k_ocol[p]] = rebuilt[pattern.k_ocol[p], pattern.k_orow[p]] = value
    positions = list(zip(pattern.k_row, np.repeat(np.arange(n), np.diff(pattern.k_col)), strict=True))
    assert len(set(positions)) == len(positions), "each position once"
    assert all((k, k) in set(positions) for k in range(n)), "every diagonal entry"
    np.testing.assert_array_equal(rebuilt, np.block([[h, a.T], [a, np.zeros((3, 3))]]))


def closed_loop(truck, weights: str, steps: int) -> list:
    """(plan, iterations) of an EMATO-R closed loop behind a leader with a speed wave."""
    planner = EmatoAcc(truck, Variant.R, AccSettings(), preset(weights, "truck"), Horizon(50, DT))
    ego, applied, plans = EgoState(47.0, 15.0, 0.0), 0.0, []
    for step in range(steps):
        t = step * DT
        leader = constant_acceleration_prediction(100.0 + 15.0 * t + 7.5 * np.sin(t / 3), 15.0 + 2.5 * np.cos(t / 3), -2.5 / 3 * np.sin(t / 3), 51, DT)
        plan = planner.plan(ego, leader, SLOPE)
        plans.append(plan)
        ego, applied = execute_first_step(ego, plan, applied, truck.limits.jerk_max_mps3, DT)
    return plans


@pytest.mark.parametrize("weights", ["acc_2024", "efficiency"])
def test_the_ldl_step_takes_the_same_iterates_as_the_qr_step(truck, monkeypatch, weights: str) -> None:
    """Same plans to 1e-7 and the same iteration counts, step by step (``efficiency``: nearly
    linear QPs, active-set updates and qrqp solves every step)."""
    ldl = closed_loop(truck, weights, 20)
    monkeypatch.setattr(newton_sqp, "kkt_library", lambda: None)
    qr = closed_loop(truck, weights, 20)
    for fast, reference in zip(ldl, qr, strict=True):
        assert fast.status == reference.status and fast.iterations == reference.iterations
        for field in ("s_m", "v_mps", "a_mps2", "jerk_mps3", "a_traction_mps2", "a_brake_mps2"):
            np.testing.assert_allclose(getattr(fast, field), getattr(reference, field), atol=1e-7, rtol=0)
