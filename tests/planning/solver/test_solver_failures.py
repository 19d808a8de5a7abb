"""Regressions of the solver failures of issue 15 item 4: ACC end targets out of reach.

With the ablation's ``jerk`` weights (only the jerk priced) and the reference's plain gap floor
(``opening_decel_mps2: null``) the HWFET start (the ego 14.25 m behind the leader, below d_min)
is opened by braking at full force, which leaves the ego, about 5 s later, too slow to reach
EMATO-R's end window: those instances were infeasible and fell back (42 per HWFET run; the
default gentle opening avoids them). EMATO-B's exact end state is out of reach whenever the leader is
faster than the ego can follow (EUDC above 27 m/s). The end targets are elastic on the low
side now: the plan then gets as close as it can.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.longitudinal import execute_first_step, limit_violation
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import Variant
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS
from emato_sumo.study import scenario
from emato_sumo.world import vehicles

DT = 0.1


def hwfet_like_start(steps: int):
    """The leader of HWFET's first seconds: 11.5 m/s, accelerating at 0.8 then 0.3 m/s^2."""
    a = np.where(np.arange(steps + 1) * DT < 2.0, 0.8, 0.3)
    v = 11.534 + np.concatenate([[0.0], np.cumsum(a[:-1]) * DT])
    s = 200.0 + np.concatenate([[0.0], np.cumsum(v[:-1]) * DT])
    return s, v, a


@pytest.mark.parametrize("opening_decel_mps2", [None, 0.5])
def test_the_jerk_weights_open_the_hwfet_start_gap_without_a_fallback(opening_decel_mps2: float | None) -> None:
    truck = vehicles.load("truck")
    settings = AccSettings(opening_decel_mps2=opening_decel_mps2)
    planner = EmatoAcc(truck, Variant.R, settings, PRESETS["jerk"], Horizon(50, DT))
    steps = 100
    s, v, a = hwfet_like_start(steps)
    ego, applied, out_of_reach = EgoState(s[0] - 14.25, v[0], a[0]), float(a[0]), 0
    for k in range(steps):
        plan = planner.plan(ego, constant_acceleration_prediction(s[k], v[k], a[k], 51, DT), lambda x: np.zeros_like(x))
        assert not plan.fallback, f"step {k}: {plan.status}"
        assert limit_violation(plan, truck.limits) <= 1e-6
        out_of_reach += "end out of reach" in plan.status
        ego, applied = execute_first_step(ego, plan, applied, truck.limits.jerk_max_mps3, DT)
    if opening_decel_mps2 is None:
        assert out_of_reach > 10, "the instances that used to be infeasible are met"
    else:
        assert out_of_reach == 0, "a gentle opening keeps the end window in reach"


@pytest.mark.sumo
def test_a_short_jerk_preset_hwfet_like_run_has_no_fallbacks(tmp_path: Path) -> None:
    t = np.arange(0, 16)
    speeds = np.interp(t, [0, 2, 15], [11.534, 13.134, 17.0])
    cycle = tmp_path / "hwfet_start.csv"
    pd.DataFrame({"time_s": t, "speed_mps": speeds}).to_csv(cycle, index=False)
    path = tmp_path / "jerk.yaml"
    path.write_text(f"kind: acc\nvehicle: truck\nslope: flat\ncycle: {cycle}\nwindow: full\nalgorithm: EMATO-R\n"
                    "weights: jerk\nacc: {initial_gap_m: 14.25}\n")
    from emato_sumo.study.sweep import run_sweep

    summary = run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures().summary
    assert summary["n_solves"].iloc[0] == 149 and summary["n_fallbacks"].iloc[0] == 0
    assert summary["collisions"].iloc[0] == 0
