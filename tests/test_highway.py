"""Short real SUMO runs of the three-lane highway with the paper's traffic (250 m each)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo import network, road, scenario
from emato_sumo.results import SUMMARY_COLUMNS, TIMESERIES_COLUMNS
from emato_sumo.run import execute_file

ALGORITHMS = ("QF-V", "QF-M", "QF-E", "EMATO-FV", "EMATO-FM", "EMATO-FE")


def run_highway(tmp_path: Path, text: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    path = tmp_path / "hw.yaml"
    path.write_text("kind: frenet\nvehicle: truck\nslope: rolling\nstop: {distance_m: 250}\n" + text)
    out = tmp_path / "results"
    execute_file(scenario.load(path), out)
    run_dir = next(p for p in (out / "hw").iterdir() if p.is_dir())
    return pd.read_csv(run_dir / "timeseries.csv"), pd.read_csv(run_dir / "summary.csv")


@pytest.fixture(scope="module")
def geometry():
    return network.road_geometry("three_lane", road.named("rolling"))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_short_highway_run_is_safe_exact_and_changes_lane(tmp_path: Path, geometry, algorithm: str) -> None:
    ts, summary = run_highway(tmp_path, f"algorithm: {algorithm}\n")
    row = summary.iloc[0]
    assert list(summary.columns)[: len(SUMMARY_COLUMNS)] == list(SUMMARY_COLUMNS)
    assert set(TIMESERIES_COLUMNS) <= set(ts.columns)
    # The ego starts 20 m behind a 56 km/h car in its lane with v_d = 70 km/h: the speed-tracking
    # costs leave the lane; the fuel-only cost (QF-E) may stay behind it.
    assert ts["lane_index"].iloc[0] == 1
    if algorithm[-1] in "VM":
        assert row["lane_changes"] >= 1 and (ts["lane_index"] != 1).any()
    assert row["collisions"] == 0 and row["overlap_steps"] == 0
    assert row["closest_approach_m"] >= 5.0 - 0.05
    # SUMO's ego position is the plan's; its lane follows the lateral offset.
    assert ts["plan_error_m"].max() < 0.01
    np.testing.assert_array_equal(ts["lane_index"], geometry.lane_index(ts["d_m"]))
    # The run ends once 250 m are travelled; fuel is the sum of rate * dt.
    assert 250.0 - 3.0 < row["distance_m"] < 250.0
    np.testing.assert_allclose(np.diff(ts["fuel_ml"]), ts["fuel_rate_mlps"].iloc[:-1] * 0.1, rtol=1e-12)
    assert ts["v_mps"].between(0.0, 27.0).all()
    if algorithm.startswith("EMATO"):
        assert row["n_solves"] == len(ts) and row["solve_ms_median"] > 0
    else:
        assert row["n_solves"] == 0
    assert row["plan_ms_median"] > 0


def test_sumo_driven_traffic_and_two_egos(tmp_path: Path) -> None:
    ts, summary = run_highway(tmp_path, "algorithm: QF-M\ntraffic: {model: sumo, seed: 7}\nfrenet: {egos: 2}\n")
    assert list(summary["vehicle_id"]) == ["ego0", "ego1"]
    assert (summary["overlap_steps"] == 0).all()
    # Each ego is traffic to the other: they start 60 m apart in one lane and both see it.
    first = ts[ts["time_s"] == 0.0].set_index("vehicle_id")
    assert first.loc["ego1", "s_m"] - first.loc["ego0", "s_m"] == pytest.approx(60.0, abs=1e-3)
    assert ts["closest_m"].notna().all()
