"""The pulse-and-glide study in SUMO: the whole distance, fuel as planned, EMATO below CC."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from emato_sumo.kinds.png import START_M
from emato_sumo.planning.longitudinal import planned_fuel_ml
from emato_sumo.planning.png import EmatoPng
from emato_sumo.planning.settings import PngSettings
from emato_sumo.planning.types import EgoState
from emato_sumo.planning.weights import PRESETS
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world import vehicles

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def png_runs(tmp_path_factory) -> tuple[pd.DataFrame, pd.DataFrame]:
    root = tmp_path_factory.mktemp("png")
    path = root / "png.yaml"
    path.write_text("kind: png\nvehicle: truck\nslope: flat\nweights: png\nstop: {distance_m: 900}\nsweep: {algorithm: [CC, EMATO]}\n")
    summary = run_sweep(scenario.load(path), root / "out", jobs=1).raise_failures().summary
    timeseries = pd.read_csv(root / "out" / "png" / "algorithm-EMATO" / "timeseries.csv")
    return summary.set_index("algorithm"), timeseries


def test_a_900_m_run_is_900_m_in_45_s_and_emato_uses_less_fuel_than_cc(png_runs) -> None:
    summary, _ = png_runs
    for algorithm in ("CC", "EMATO"):
        assert summary.loc[algorithm, "distance_m"] == pytest.approx(900.0, abs=1e-6)
        assert summary.loc[algorithm, "duration_s"] == pytest.approx(45.0)
    assert summary.loc["EMATO", "fuel_ml"] < summary.loc["CC", "fuel_ml"]


def test_the_executed_fuel_of_emato_equals_its_planned_fuel(png_runs) -> None:
    """SUMO executes each segment's plan exactly; the accounting of the executed motion
    (decision 2) gives the plans' own fuel to 0.01 %."""
    summary, timeseries = png_runs
    truck = vehicles.load("truck")
    planner = EmatoPng(truck, PngSettings(v_desired_mps=20.0, segment_m=150.0), PRESETS["png"], 0.1)
    flat = lambda s: np.zeros_like(np.asarray(s, dtype=float))  # noqa: E731
    state, planned = EgoState(START_M, 20.0, 0.0), 0.0
    for _ in range(6):
        plan = planner.plan_segment(state, flat)
        planned += planned_fuel_ml(truck, plan)
        state = EgoState(float(plan.s_m[-1]), float(plan.v_mps[-1]), float(plan.a_mps2[-1]))
    assert summary.loc["EMATO", "fuel_ml"] == pytest.approx(planned, rel=1e-4)
    assert timeseries["s_m"].iloc[-1] == pytest.approx(state.s_m, abs=1e-6)
