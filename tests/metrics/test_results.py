"""Summary metrics and the timeseries rows built from raw observations (no SUMO)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from emato_sumo.cosim.controllers import RECORDED, StepInfo
from emato_sumo.cosim.loop import RECORD_FIELDS, Observations, State, step_record
from emato_sumo.metrics.records import SUMMARY_COLUMNS, TIMESERIES_COLUMNS, ego_summary, mpg, timeseries_frame
from emato_sumo.world import vehicles

DT = 0.1


def test_mpg_is_the_paper_conversion() -> None:
    assert mpg(1609.344, 3785.41178) == pytest.approx(1.0)
    assert mpg(16377.83, 2000.0) == pytest.approx(16377.83 / 2000.0 * 3785.41178 / 1609.344)
    assert np.isnan(mpg(100.0, 0.0))


def test_a_steps_reported_fields_are_the_timeseries_columns_of_their_names() -> None:
    assert set(RECORDED) <= set(TIMESERIES_COLUMNS) and set(RECORDED) <= set(StepInfo._fields)
    info = StepInfo(solve_ms=2.5, solver_iterations=3, solver_status="sqp: ok", plan_ms=1.5)
    assert dict(zip(RECORDED, info.record(), strict=True)) == dict(
        closest_m=info.closest_m, overlap=False, plan_ms=1.5, solve_ms=2.5, solver_iterations=3, solver_status="sqp: ok", fallback=False,
        xi_m=info.xi_m, gap_slack_m=info.gap_slack_m, reference_fuel_rate_mlps=info.reference_fuel_rate_mlps)
    assert set(RECORD_FIELDS) - {"v_next_mps"} <= set(TIMESERIES_COLUMNS) and len(RECORD_FIELDS) == len(set(RECORD_FIELDS)) == 23
    state = State(1.5, 10.0, 0.5, 12.0, 9.0, 1.0, 100.0, 2)
    record = dict(zip(RECORD_FIELDS, step_record(state, info, 12.5, 300.0, 20.0, "leader", 0.25), strict=True))
    assert record == state._asdict() | dict(zip(RECORDED, info.record(), strict=True)) | dict(
        v_next_mps=12.5, sumo_fuel_mgps=300.0, gap_m=20.0, leader_id="leader", plan_error_m=0.25)


def observations(v: np.ndarray, s0: float = 10.0) -> Observations:
    """One ego's records at speeds ``v`` (the last value is the speed after the last step, the
    final record, as the loop makes it)."""
    observed = Observations(DT)
    s = s0
    for k in range(len(v) - 1):
        info = StepInfo(solve_ms=1.0 + k, solver_iterations=1, solver_status="sqp: ok", fallback=k in (2, 5), overlap=k == 3)
        observed.add("ego", step_record(State(k * DT, s, 0.0, v[k], s, 0.0, 100.0, 0), info, v[k + 1], 500.0, 40.0 - k, "leader", 0.0))
        s += 0.5 * (v[k] + v[k + 1]) * DT
    final = State((len(v) - 1) * DT, s, 0.0, v[-1], s, 0.0, 100.0, 0)
    observed.add("ego", step_record(final, StepInfo(), np.nan, np.nan, 40.0 - (len(v) - 1), "leader", np.nan))
    return observed


def test_timeseries_rows_follow_the_contract_and_integrate_fuel(tmp_path) -> None:
    truck = vehicles.load("truck")
    v = np.array([10.0, 10.5, 11.5, 12.0, 12.0, 11.0, 10.0, 10.0])
    ego = SimpleNamespace(vehicle_id="ego", role="ego", algorithm="EMATO-R", takes_control=True, initial_accel_mps2=4.0)
    frame = timeseries_frame(observations(v), [ego], truck, lambda s: np.full(np.shape(s), 0.02), "HWFET")
    assert tuple(frame.columns) == TIMESERIES_COLUMNS and len(frame) == 8  # 7 steps and the final state
    steps = frame.iloc[:-1]
    np.testing.assert_allclose(steps["a_mps2"], np.diff(v) / DT)
    # The first jerk is against the start acceleration (4 m/s^2 before a first step of 5 m/s^2).
    np.testing.assert_allclose(steps["jerk_mps3"], np.concatenate(([10.0], np.diff(np.diff(v) / DT) / DT)))
    np.testing.assert_allclose(np.diff(frame["fuel_ml"]), steps["fuel_rate_mlps"].to_numpy() * DT, rtol=1e-12)
    rate = truck.executed_fuel_rate(v[:-1], np.diff(v) / DT, 0.02)
    np.testing.assert_allclose(steps["fuel_rate_mlps"], rate, rtol=1e-12)
    final = frame.iloc[-1]
    assert final["v_mps"] == v[-1] and np.isnan(final["a_mps2"]) and np.isnan(final["fuel_rate_mlps"])
    assert (frame["cycle"] == "HWFET").all()


def test_traffic_rows_carry_kinematics_but_nothing_of_the_ego_model() -> None:
    truck = vehicles.load("truck")
    v = np.array([10.0, 10.5, 11.5, 12.0])
    car = SimpleNamespace(vehicle_id="lane0.0", role="traffic", algorithm="traffic", takes_control=False, initial_accel_mps2=0.0)
    ego = SimpleNamespace(vehicle_id="ego", role="ego", algorithm="EMATO-FM", takes_control=True, initial_accel_mps2=0.0)
    observed = observations(v)
    observed.records["lane0.0"] = observed.records["ego"]
    frame = timeseries_frame(observed, [ego, car], truck, lambda s: np.full(np.shape(s), 0.02), "none")
    traffic, own = frame[frame["role"] == "traffic"], frame[frame["role"] == "ego"]
    np.testing.assert_allclose(traffic["a_mps2"].iloc[:-1], np.diff(v) / DT)
    for column in ("a_traction_mps2", "a_brake_mps2", "a_resist_mps2", "fuel_rate_mlps", "fuel_ml"):
        assert traffic[column].isna().all(), column
        assert own[column].iloc[:-1].notna().all(), column
    assert (traffic["slope_rad"] == 0.02).all()


def test_the_summary_pools_cycles_and_counts_what_happened() -> None:
    truck = vehicles.load("truck")
    ego = SimpleNamespace(vehicle_id="ego", role="ego", algorithm="EMATO-R", takes_control=True, initial_accel_mps2=0.0)
    slope = lambda s: np.zeros(np.shape(s))  # noqa: E731
    first = timeseries_frame(observations(np.full(11, 10.0)), [ego], truck, slope, "A")
    second = timeseries_frame(observations(np.full(21, 20.0), s0=500.0), [ego], truck, slope, "B")
    summary = ego_summary(pd.concat([first, second], ignore_index=True), truck, DT)
    # First to last sample per cycle: every step, the final state recorded.
    assert summary["distance_m"] == pytest.approx(10 * 10.0 * DT + 20 * 20.0 * DT)
    assert summary["duration_s"] == pytest.approx((10 + 20) * DT)
    fuel = (10 * truck.executed_fuel_rate(10.0, 0.0, 0.0) + 20 * truck.executed_fuel_rate(20.0, 0.0, 0.0)) * DT
    assert summary["fuel_ml"] == pytest.approx(fuel)
    assert summary["mpg"] == pytest.approx(mpg(summary["distance_m"], fuel))
    assert summary["fuel_ke_ml"] == pytest.approx(fuel) and summary["mpg_ke"] == pytest.approx(summary["mpg"])  # constant speeds
    assert summary["mean_sq_jerk"] == 0.0 and summary["n_fallbacks"] == 4 and summary["overlap_steps"] == 2
    assert summary["min_gap_m"] == 40.0 - 20 and summary["n_solves"] == 30
    # SUMO's 500 mg/s over every step, in mL of diesel at 835 g/L (the truck's).
    assert truck.sumo.fuel_density_gpl == 835.0
    assert summary["sumo_fuel_g"] == pytest.approx(500.0 * (10 + 20) * DT / 1000.0)
    assert summary["sumo_fuel_ml"] == pytest.approx(summary["sumo_fuel_g"] / 835.0 * 1000.0)
    assert set(summary) <= set(SUMMARY_COLUMNS)
