"""A standing ego stays where its plan stops it (decision 34): a real SUMO run behind NYCC's stops."""

from __future__ import annotations

import pandas as pd
import pytest

import emato_sumo
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import END_OUT_OF_REACH

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def test_a_standing_ego_does_not_creep_past_its_end_target(tmp_path) -> None:
    """NYCC 350-420 s, sedan, steep road, EMATO-B with the reference's hard end targets: while
    the leader stands, the ego stays behind its end target, and every fallback is an end out of
    reach recognised before the solvers. Before decision 34 the ego crept up to 2.2e-7 m past
    the target (70 steps beyond 1e-9 m), where no plan reaches it (a plan's position never
    decreases: V >= 0 and V+ = V + A dt >= 0 give S+ - S = (V + V+) dt / 2 >= 0) and the
    check's margin (1e-2 m) does not see it: 41 steps fell back after a failed SQP and IPOPT's
    500 iterations (0.3-0.6 s each)."""
    summary, path = emato_sumo.run_scenario("acc_combined", overrides={
        "cycle": "NYCC", "window": [350, 420], "acc.elastic_end": False, "output.dir": str(tmp_path),
        "sweep": {"vehicle": ["sedan"], "slope": ["steep"], "algorithm": ["EMATO-B"]}})
    timeseries = pd.read_csv(next(path.glob("*/timeseries.csv")))
    ego, leader = (timeseries[timeseries["vehicle_id"] == role].reset_index(drop=True) for role in ("ego", "leader"))
    steps = min(len(ego), len(leader))
    past = ego["s_m"][:steps] - (leader["s_m"][:steps] - AccSettings().d_min_m)  # behind a standing leader: its end target
    standing = leader["v_mps"][:steps] == 0.0
    assert standing.sum() > 300 and past[standing].max() < 1e-9
    fallbacks = ego["solver_status"][ego["fallback"].astype(bool)]
    assert summary["n_fallbacks"].iloc[0] == len(fallbacks) > 0
    assert fallbacks.str.contains(END_OUT_OF_REACH).all()
