"""The fast SQP agrees with IPOPT at a tight tolerance on closed-loop instances of every
variant and weight preset: the same optimum (relative objective gap <= 1e-6) and the same
active bounds."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import bounded_rollout, execute_first_step, plan_from_motion, sample_polynomial
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import NlpInstance, NlpSolver, Variant
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import preset
from emato_sumo.world import road

DT = 0.1
STEPS = 25
COMPARE_EVERY = 5
SLOPE = road.named("rolling").slope_rad


def unpriced_split(weights_name: str, nlp: NlpSolver) -> set[int]:
    """Bound indices (as in :meth:`SolveOutcome.active_bounds`) of traction and brake when the
    weights price neither: their split is then left to the 1e-6 Tikhonov term, too flat for
    which of them sits within 1e-5 of zero to be the same at both solvers' tolerances."""
    if weights_name != "jerk":
        return set()
    layout = nlp.problem.layout
    indices = [i for f in ("u", "b") for i in range(layout.variable(f).start, layout.n_stage_variables, layout.nx)]
    return set(indices) | {-i - 1 for i in indices}


def check(nlp: NlpSolver, inst: NlpInstance, warm: dict | None, step: int, weights_name: str, record: list) -> None:
    if warm is None or step % COMPARE_EVERY:
        return
    fast = nlp.last_outcome
    reference = nlp.solve_reference(inst, warm)
    assert fast.success and reference.success
    ignored = unpriced_split(weights_name, nlp)
    record.append((abs(fast.objective - reference.objective) / max(1.0, abs(reference.objective)),
                   fast.active_bounds(1e-5) - ignored == reference.active_bounds(1e-5) - ignored))


@pytest.mark.parametrize("variant, weights", [(v, w) for v in ("EMATO-R", "EMATO-V") for w in ("holistic", "acc_2024", "jerk", "general", "efficiency")]
                         + [("EMATO-B", w) for w in ("holistic", "acc_2024", "jerk", "general")])
def test_acc_variants_agree_with_ipopt(truck, variant: str, weights: str) -> None:
    planner = EmatoAcc(truck, Variant(variant), AccSettings(), preset(weights, "truck"), Horizon(50, DT))
    nlp, compared = planner.emato.nlp, []
    ego, applied = EgoState(47.0, 15.0, 0.0), 0.0
    for step in range(STEPS):
        t = step * DT
        leader = constant_acceleration_prediction(100.0 + 15.0 * t + 7.5 * np.sin(t / 3), 15.0 + 2.5 * np.cos(t / 3), -2.5 / 3 * np.sin(t / 3), 51, DT)
        inst = planner.instance(ego, leader, SLOPE)
        warm = nlp.warm_start
        plan = planner.plan(ego, leader, SLOPE)
        assert not plan.fallback
        if step:
            assert plan.status.startswith("sqp"), "warm solves are the fast solver's"
        check(nlp, inst, warm, step, weights, compared)
        ego, applied = execute_first_step(ego, plan, applied, truck.limits.jerk_max_mps3, DT)
    gaps, same = zip(*compared)
    assert len(compared) >= 4 and max(gaps) <= 1e-6 and all(same)


@pytest.mark.parametrize("weights", ["holistic", "frenet_2024"])
def test_the_frenet_bvp_agrees_with_ipopt(truck, weights: str) -> None:
    n = 51
    planner = EmatoPlanner(truck, Variant.FRENET, n, DT)
    compared, ego, applied = [], EgoState(100.0, 17.0, 0.0), 0.0
    for step in range(STEPS):
        end = (ego.s_m + 95.0, 70 / 3.6, 0.0)
        s, v, a, j = sample_polynomial(quintic(ego.s_m, ego.v_mps, ego.a_mps2, *end, (n - 1) * DT), n, DT)
        reference = plan_from_motion(truck, DT, s, v, a, j, SLOPE(s))
        inst = NlpInstance(start=ego, slope_rad=SLOPE(s), weights=preset(weights, "truck"), end_s_m=end[0], end_v_mps=end[1], end_a_mps2=end[2])
        warm = planner.nlp.warm_start
        plan = planner.plan(inst, lambda ego=ego, ref=reference: bounded_rollout(truck, ego, ref.a_mps2, inst.slope_rad, DT))
        assert not plan.fallback
        check(planner.nlp, inst, warm, step, weights, compared)
        ego, applied = execute_first_step(ego, plan, applied, truck.limits.jerk_max_mps3, DT)
    gaps, same = zip(*compared)
    assert len(compared) >= 4 and max(gaps) <= 1e-6 and all(same)
