"""Cruise control and pulse-and-glide planners (decision 12), without SUMO."""

import numpy as np
import pytest

from emato_sumo.planning.longitudinal import (
    execute_first_step,
    fuel_ml,
    limit_violation,
    planned_fuel_ml,
)
from emato_sumo.planning.png import EmatoPng, cruise_plan, energy_quintic, quintic_candidates
from emato_sumo.planning.settings import PngSettings
from emato_sumo.planning.solver.nlp import NlpInstance
from emato_sumo.planning.types import EgoState
from emato_sumo.planning.weights import PRESETS

DT = 0.1
SEGMENT = PngSettings(v_desired_mps=20.0, segment_m=150.0)
FLAT = lambda s: np.zeros_like(np.asarray(s, dtype=float))  # noqa: E731
START = EgoState(0.0, 20.0, 0.0)


def with_jerk_bound(vehicle, jerk_max_mps3: float):
    """``vehicle`` with another jerk bound."""
    return vehicle.model_copy(update={"limits": vehicle.limits.model_copy(update={"jerk_max_mps3": jerk_max_mps3})})


def test_cruise_plan_is_constant_speed(truck) -> None:
    plan = cruise_plan(truck, SEGMENT, DT, START, FLAT)
    assert plan.n == 76  # 7.5 s of 0.1 s steps, both ends
    np.testing.assert_allclose(plan.v_mps, 20.0, atol=1e-9)
    assert plan.s_m[-1] == pytest.approx(150.0)
    # Flat cruise at 20 m/s: f_r(20, k1 20^2 + k2) * 7.5 s.
    rate = truck.fuel_rate_clamped(20.0, truck.resistance(20.0, 0.0))
    assert fuel_ml(truck, plan, np.zeros(plan.n)) == pytest.approx(rate * 7.5)


def test_energy_quintic_is_the_least_fuel_jerk_feasible_candidate(truck) -> None:
    durations = np.unique(np.round(np.append(np.arange(6.75, 11.25 - 1e-9, 0.1), 7.5), 9))
    candidates = quintic_candidates(truck, SEGMENT, DT, START, FLAT, durations)
    assert len(candidates) == 46  # 6.75 ... 11.15 s and 7.5 s (the CC duration)
    # The end times far from 7.5 s need more jerk; with a 0.5 m/s^3 limit some are over-jerky.
    limit = 0.5
    feasible = [p for p in candidates if np.max(np.abs(p.jerk_mps3)) <= limit]
    assert 0 < len(feasible) < len(candidates)
    best = energy_quintic(with_jerk_bound(truck, limit), SEGMENT, DT, START, FLAT)
    fuels = [fuel_ml(truck, p, np.zeros(p.n)) for p in feasible]
    assert fuel_ml(truck, best, np.zeros(best.n)) == pytest.approx(min(fuels))
    assert np.max(np.abs(best.jerk_mps3)) <= limit


def test_without_the_cruise_duration_quintic_e_uses_more_fuel_than_cc(truck) -> None:
    """``include_cruise_duration=False`` (the reference's grid 6.75 ... 11.15 s, no 7.5 s): the
    constant-speed candidate is gone, so the "Energy" quintic is another end time and burns more
    than CC on the flat road (the paper's Energy candidate above CC); with it, Quintic-E is CC."""
    cc = fuel_ml(truck, cruise_plan(truck, SEGMENT, DT, START, FLAT), np.zeros(76))
    with_cc = energy_quintic(truck, SEGMENT, DT, START, FLAT)
    assert fuel_ml(truck, with_cc, np.zeros(with_cc.n)) == pytest.approx(cc)
    reference = energy_quintic(truck, PngSettings(v_desired_mps=20.0, segment_m=150.0, include_cruise_duration=False), DT, START, FLAT)
    assert reference.n != 76
    assert fuel_ml(truck, reference, np.zeros(reference.n)) > cc


def test_no_feasible_candidate_is_a_clear_error(truck) -> None:
    with pytest.raises(ValueError, match="no jerk-feasible"):
        energy_quintic(with_jerk_bound(truck, 0.01), SEGMENT, DT, EgoState(0.0, 5.0, 0.0), FLAT)


def test_emato_png_beats_cruise_control_on_the_same_segment(truck) -> None:
    planner = EmatoPng(truck, SEGMENT, PRESETS["png"], DT)
    plan = planner.plan_segment(START, FLAT)
    assert not plan.fallback
    assert plan.s_m[-1] == pytest.approx(150.0, abs=1e-6) and plan.v_mps[-1] == pytest.approx(20.0, abs=1e-6)
    assert limit_violation(plan, truck.limits, accel_bounds_mps2=(-5.0, 5.0), jerk_max_mps3=2.0) <= 1e-6
    cruise = cruise_plan(truck, SEGMENT, DT, START, FLAT)
    emato_fuel, cruise_fuel = (fuel_ml(truck, p, np.zeros(p.n)) for p in (plan, cruise))
    assert emato_fuel < cruise_fuel  # same time, same distance, less fuel
    assert np.ptp(plan.v_mps) > 0.05  # it does not simply cruise


@pytest.mark.parametrize("v_desired", [10.0, 15.0, 20.0, 25.0])
@pytest.mark.parametrize("length", [100.0, 150.0])
def test_emato_objective_is_never_above_cruise_control_in_the_nlp_terms(truck, v_desired: float, length: float) -> None:
    """From a cruise start the constant-speed plan is a feasible point of EMATO's problem
    (same start, end s and v), so the optimum is at most its objective."""
    settings, start = PngSettings(v_desired_mps=v_desired, segment_m=length), EgoState(0.0, v_desired, 0.0)
    planner = EmatoPng(truck, settings, PRESETS["png"], DT)
    plan, cruise = planner.plan_segment(start, FLAT), cruise_plan(truck, settings, DT, start, FLAT)
    assert not plan.fallback and cruise.n == plan.n
    inst = NlpInstance(start=start, slope_rad=np.zeros(plan.n), weights=PRESETS["png"], end_s_m=length, end_v_mps=v_desired)
    nlp = planner.emato.nlp
    assert nlp.objective_of(inst, plan) == pytest.approx(plan.objective, rel=1e-8)  # to the solver tolerance
    assert nlp.objective_of(inst, plan) <= nlp.objective_of(inst, cruise) + 1e-9


def test_executed_fuel_of_a_plan_equals_its_planned_fuel(truck) -> None:
    """Executing an EMATO PnG plan step by step (decision 3) costs what the plan's own model
    says: the truck's idle clamp never binds and traction and brake never overlap."""
    plan = EmatoPng(truck, SEGMENT, PRESETS["png"], DT).plan_segment(START, FLAT)
    state, applied, rates = START, START.a_mps2, []
    for k in range(plan.n - 1):
        rest = plan.tail(k)
        rates.append(truck.executed_fuel_rate(state.v_mps, float(rest.a_mps2[0]), 0.0))
        state, applied = execute_first_step(state, rest, applied, truck.limits.jerk_max_mps3, DT)
    assert state.s_m == pytest.approx(plan.s_m[-1], abs=1e-9) and state.v_mps == pytest.approx(plan.v_mps[-1], abs=1e-9)
    executed = float(np.sum(rates)) * DT
    assert executed == pytest.approx(planned_fuel_ml(truck, plan), rel=1e-4)
    assert executed == pytest.approx(fuel_ml(truck, plan, np.zeros(plan.n)), rel=1e-12)
