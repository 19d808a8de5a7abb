"""Settings of the planners: the one place where each planner default lives.

The scenario schema is derived from these dataclasses (a scenario's ``acc:``, ``png:`` and
``frenet:`` blocks extend them with what the case study adds), so a default written here is
the default a scenario file gets, and the constraints in the annotations are the ranges a
scenario file is checked against. Every number must be finite.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, ConfigDict, Field, with_config

from emato_sumo.planning.types import EgoState, Prediction, SlopeLookup
from emato_sumo.world.geometry import ChordRoad, RoadGeometry
from emato_sumo.world.vehicles import KMH_PER_MPS, VehicleModel, transition

SETTINGS_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False)


def _increasing_factors(value: tuple[float, float]) -> tuple[float, float]:
    if not 0 < value[0] < value[1] <= 10:
        raise ValueError(f"need 0 < first < second <= 10, got {list(value)}")
    return value


def _braking_and_accelerating(value: tuple[float, float]) -> tuple[float, float]:
    if not -20 <= value[0] < 0 < value[1] <= 20:
        raise ValueError(f"need -20 <= low < 0 < high <= 20 m/s^2, got {list(value)}")
    return value


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class AccSettings:
    """Car following behind a predicted leader (docs/method.md decision 9).

    ACC target gap ``time_headway_s v_l + d_min_m``; the gap band ``[d_min_m, d_min_m +
    d_max_m]`` (soft in the NLP); EMATO-R's end position may miss the target by
    ``end_relax_m``; EMATO-V tracks the leader's speed with ``speed_tracking_weight``. A gap
    below ``d_min_m`` is opened gently (:meth:`gap_floor`): the ego decelerates relative to
    the leader at ``opening_decel_mps2``, reached at ``opening_jerk_mps3``. With
    ``elastic_end`` the EMATO-B/-R end targets may be missed below by a priced slack.
    The gentle opening and the elastic end are this project's; ``opening_decel_mps2=None``
    and ``elastic_end=False`` give the reference's method (the paper's scenario files).
    """

    d_min_m: Annotated[float, Field(gt=0, le=1000, description="minimum gap [m], also the ACC spacing offset")] = 30.0
    d_max_m: Annotated[float, Field(gt=0, le=10_000, description="the gap stays below d_min_m + d_max_m [m]")] = 200.0
    time_headway_s: Annotated[float, Field(ge=0, le=10, description="ACC time headway [s]")] = 1.5
    end_relax_m: Annotated[float, Field(ge=0, le=1000, description="EMATO-R end-position tolerance [m]")] = 30.0
    speed_tracking_weight: Annotated[float | None, Field(ge=0, le=1e6, description="EMATO-V's w_v; null = 0.01 w_j as the reference")] = None
    opening_decel_mps2: Annotated[float | None, Field(gt=0, le=10, description="relative deceleration that opens a gap below d_min_m "
                                                      "[m/s^2]; null = the plain d_min_m floor (the reference: an emergency stop)")] = 0.5
    opening_jerk_mps3: Annotated[float, Field(gt=0, le=100, description="jerk that reaches it [m/s^3] (at most the vehicle's "
                                              "bound; 2.5 = ISO 15622's bound on an ACC's automatic jerk)")] = 2.5
    elastic_end: Annotated[bool, Field(description="EMATO-B/-R end targets elastic on the low side (an L1-priced slack); false: "
                                       "hard end bounds, the reference (a target out of reach makes the step fall back)")] = True

    def spacing_m(self, leader_v_mps: float | np.ndarray) -> float | np.ndarray:
        """The ACC spacing behind a leader at ``leader_v_mps`` [m]: ``T_h v_l + d_min``."""
        return self.time_headway_s * leader_v_mps + self.d_min_m

    def target(self, leader: Prediction, k: int) -> tuple[float, float, float]:
        """ACC end state ``(s, v, a)`` at leader sample ``k``: ``s_l`` less the spacing (:meth:`spacing_m`), ``v_l``, ``a_l``."""
        return (
            float(leader.s_m[k] - self.spacing_m(leader.v_mps[k])),
            float(leader.v_mps[k]),
            float(leader.a_mps2[k]),
        )

    def gap_floor(self, ego: EgoState, leader: Prediction, n: int, dt_s: float, jerk_max_mps3: float) -> float | np.ndarray:
        """The lower gap bound [m] of a plan: ``d_min``, or, when the gap is below it, the gap
        a gentle opening keeps at the plan's ``n`` samples, capped at ``d_min`` and never
        below the gap now. The opening: the gap's acceleration ``a_l - a_e`` moves from its
        present value to ``opening_decel_mps2`` at ``min(opening_jerk_mps3, jerk_max_mps3)``,
        the ego's motion integrated by the plans' own transition (speed kept >= 0), so a
        plan can follow it exactly and the soft-gap penalty acts only beyond it (when the ego
        closes in, the floor holds the present gap and the penalty brakes as hard as it
        takes). Without it the exact penalty (1e4 per metre and sample; it must stay large,
        the gap rows' multipliers reach ~250 in ordinary following) turns the HWFET start
        (14.25 m) into an emergency stop: -3 m/s^2 from 11.5 to 2.8 m/s."""
        gap = float(leader.s_m[0] - ego.s_m)
        if gap >= self.d_min_m or self.opening_decel_mps2 is None:
            return self.d_min_m
        step = min(self.opening_jerk_mps3, jerk_max_mps3) * dt_s * np.arange(n)
        start = float(leader.a_mps2[0] - ego.a_mps2)
        target = self.opening_decel_mps2
        opening = np.minimum(start + step, target) if start < target else np.maximum(start - step, target)
        accel = leader.a_mps2[:n] - opening
        s, v = np.empty(n), ego.v_mps
        s[0] = ego.s_m
        for k in range(n - 1):
            s[k + 1], v, _ = transition(s[k], v, max(accel[k], -v / dt_s), 0.0, dt_s)
        return np.minimum(self.d_min_m, np.maximum(gap, leader.s_m[:n] - s))


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class PngSettings:
    """Cruise control and pulse-and-glide over a fixed distance (decision 12).

    The distance is driven in segments of ``segment_m``, each planned once from the state
    reached at its start: CC at ``v_desired_mps``; Quintic-E with end times ``T`` spanning
    ``duration_factors`` times the segment's cruise time in steps of ``duration_step_s``
    (plus the cruise time itself with ``include_cruise_duration``, this project's addition);
    EMATO with its own jerk and acceleration bounds.
    """

    v_desired_mps: Annotated[float, Field(gt=0, le=40, description="cruise speed [m/s]")] = 20.0
    segment_m: Annotated[float, Field(gt=0, le=10_000, description="replanning interval [m]")] = 150.0
    duration_factors: Annotated[tuple[float, float], AfterValidator(_increasing_factors),
                                Field(description="Quintic-E end times span these multiples of segment_m / v_desired_mps (0 < first < second <= 10)")] = (0.9, 1.5)
    duration_step_s: Annotated[float, Field(gt=0, le=10, description="step of the Quintic-E end times [s]")] = 0.1
    emato_jerk_max_mps3: Annotated[float, Field(gt=0, le=100, description="EMATO's jerk bound [m/s^3]")] = 2.0
    emato_accel_bounds_mps2: Annotated[tuple[float, float], AfterValidator(_braking_and_accelerating),
                                       Field(description="EMATO's acceleration bounds [m/s^2] (-20 <= low < 0 < high <= 20)")] = (-5.0, 5.0)
    include_cruise_duration: Annotated[bool, Field(description="Quintic-E's end times also hold the cruise time segment_m / "
                                                   "v_desired_mps (the constant-speed candidate); false: the reference's grid only")] = True

    @property
    def cruise_duration_s(self) -> float:
        """Time to drive a segment at the desired speed [s]."""
        return self.segment_m / self.v_desired_mps


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class FrenetSettings:
    """The highway's Frenet candidate planner (docs/method.md sections 6.4 and 7.5, decisions 13-15).

    Speed-keeping candidates end at ``d`` in ``lateral_offsets_m`` and ``s`` in
    ``longitudinal_first_m, + longitudinal_step_m, ... < v_desired_mps T + longitudinal_extra_m``
    ahead; ACC candidates behind a leader within the lateral window follow the spacing
    ``acc_time_headway_s v_L + acc_d_min_m``, with ``acc_min_gap_m`` down to that bumper gap.
    A candidate must keep ``safety_radius_m`` (centre to centre, equal times) and
    ``min_gap_m`` (bumper gap where bodies overlap laterally) to every vehicle seen between
    ``look_behind_m`` behind and ``look_ahead_m`` ahead, and stay below the curvature and
    jerk limits. Unless ``reference.unchecked_retiming`` (the reference had no check) EMATO-F's
    re-timed motion must pass the same traffic checks, else the quintic is driven.
    """

    v_desired_mps: Annotated[float, Field(gt=0, le=40, description="desired speed [m/s] (70 km/h)")] = 70.0 / KMH_PER_MPS
    lateral_offsets_m: Annotated[tuple[Annotated[float, Field(ge=-6, le=6)], ...], Field(min_length=1, description="end lateral offsets [m] (road centre 0, positive left)")] = (
        -5.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    longitudinal_first_m: Annotated[float, Field(gt=0, le=1000, description="nearest end position ahead [m]")] = 20.0
    longitudinal_step_m: Annotated[float, Field(gt=0, le=1000, description="step of the end positions [m]")] = 5.0
    longitudinal_extra_m: Annotated[float, Field(ge=0, le=1000, description="end positions reach v_desired T plus this [m]")] = 50.0
    acc_d_min_m: Annotated[float, Field(gt=0, le=1000, description="ACC candidates' minimum gap [m]")] = 50.0
    acc_time_headway_s: Annotated[float, Field(ge=0, le=10, description="ACC candidates' time headway [s]")] = 1.5
    acc_min_gap_m: Annotated[float | None, Field(gt=0, le=1000, description="ACC candidates down to this bumper gap [m]; null: the reference's set only")] = 5.0
    safety_radius_m: Annotated[float, Field(gt=0, le=100, description="centre-to-centre distance kept at equal times [m]")] = 5.0
    min_gap_m: Annotated[float, Field(ge=0, le=100, description="footprint test threshold: the bumper gap a candidate keeps where the bodies overlap laterally [m]")] = 1.0
    max_curvature_per_m: Annotated[float, Field(gt=0, le=10, description="largest path curvature [1/m]")] = 0.1
    jerk_sum_limit: Annotated[float | None, Field(gt=0, description="the reference's hidden rule on the summed squared jerks [m^2/s^6]; null: off")] = 1000.0
    look_ahead_m: Annotated[float, Field(gt=0, le=1000, description="vehicles this far ahead are considered [m]")] = 100.0
    look_behind_m: Annotated[float, Field(gt=0, le=1000, description="vehicles this far behind are considered [m]")] = 50.0


REFERENCE_LATERAL_OFFSETS_M = (-5.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0)  # the reference's arange(-W/2 + 1, W/2 - 1)


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class FrenetReference:
    """Switches back to the reference implementation's highway behaviour, each undoing one of
    docs/method.md's decisions; all off by default (docs/reproduce.md, "Table III decomposed",
    measures them one at a time)."""

    fuel_o4_v2: Annotated[bool, Field(description="decision 1 undone: o4 v^2 in place of o4 v^4 in the candidates' fuel and the "
                                      "fuel accounting (the NLP keeps v^4, as the reference's did); sedan +0.0604 mL/s at 19.44 m/s")] = False
    fuel_accounting: Annotated[bool, Field(description="decision 2 undone on the highway: no idle clamp in the candidates' fuel and "
                                           "the accounting (floored at 0), the candidates' fuel per metre summed over all horizon "
                                           "samples, the last included")] = False
    candidate_grid: Annotated[bool, Field(description="decisions 14, 24 undone: end offsets -5 ... +4 m (replacing "
                                          "frenet.lateral_offsets_m) and no close-following ACC candidates (frenet.acc_min_gap_m null)")] = False
    circle_only: Annotated[bool, Field(description="decision 23 undone: the safety circle is the only traffic test (no footprint "
                                       "test, no rule for a vehicle already inside the radius) and no speed or acceleration bounds "
                                       "on candidates (s' >= 0 stays)")] = False
    unchecked_retiming: Annotated[bool, Field(description="decision 15's check undone: EMATO-F's re-timed waypoints are executed "
                                              "without a check against the traffic")] = False
    replay_last_quintic: Annotated[bool, Field(description="decision 25 undone: with no feasible candidate the ego replays the last "
                                               "feasible quintic candidate (not EMATO's re-timed plan), unchecked, one sample further "
                                               "each step, until it runs out (then decision 25's fallback; the reference stopped with an error)")] = False
    chord_coordinate: Annotated[bool, Field(description="decision 5 undone on the highway: the planners' s is the reference line's "
                                            "chord-length spline parameter t (speeds, distances, the traffic's and the egos' start and "
                                            "stop.distance_m in units of t), the traffic driven and predicted at constant dt/dtime "
                                            "(traffic.model constant); the motion, its fuel and mpg stay physical, mpg_chord is on t")] = False
    plane_point_kinematics: Annotated[bool, Field(description="decision 26 undone (needs chord_coordinate): the candidates' path "
                                                  "speed, acceleration, length and curvature, hence their fuel rate and costs, by "
                                                  "forward differences of the reference's plane points (its table every 0.1 of t, "
                                                  "extended in metres); EMATO-F's NLP starts and ends at those; each step records the "
                                                  "reference's charge, the executed plan's first-sample rate (reference_fuel_rate_mlps, "
                                                  "summed in reference_fuel_ml, reference_mpg_chord); the motion executed and its "
                                                  "fuel stay physical")] = False
    interpolated_retiming: Annotated[bool, Field(description="decision 28 undone: EMATO-F's re-timed s and d are the candidate's "
                                                 "samples interpolated linearly in its path length, their rates and accelerations "
                                                 "central differences of those (the next state's); the commanded path speed stays "
                                                 "the NLP's")] = False
    point_vehicles: Annotated[bool, Field(description="the reference's point vehicles (needs circle_only): every vehicle is its "
                                          "front bumper, the ego's and the traffic's (the points the reference's s placed), in the "
                                          "traffic forecast, the cared-vehicle window, the leader test, the ACC candidates' targets "
                                          "and the safety circle, in place of the bodies' centres (truck: 1.5 m further forward "
                                          "than a car's centre-to-centre test); the fixed traffic's front bumpers keep its rate")] = False
    ipopt_solves: Annotated[bool, Field(description="decision 17 undone on EMATO-F: every re-timing is solved by IPOPT with the "
                                        "reference's options (tol 1e-8, IPOPT's defaults otherwise: at most 3000 iterations, "
                                        "bounds relaxed by 1e-8) from the reference's guess, the chosen candidate's own motion "
                                        "(no warm start, no reach check); with unchecked_solves its failed iterate is executed")] = False
    unchecked_solves: Annotated[bool, Field(description="decision 10 undone on EMATO-F: when its NLP fails, the last solver's "
                                            "iterate (IPOPT's: every failed solve goes to IPOPT, no reach check) is re-timed and executed in "
                                            "place of the quintic and charged its first-sample rate (reference_fuel_rate_mlps), as the "
                                            "reference executed IPOPT's failed iterate; an iterate with non-finite values keeps the "
                                            "quintic fallback")] = False

    def ego_length_m(self, vehicle: VehicleModel) -> float:
        """The ego's length [m] in the planners' traffic tests: its body's, or 0 with
        ``point_vehicles`` (its front bumper is the point tested)."""
        return 0.0 if self.point_vehicles else vehicle.sumo.length_m

    def candidate_settings(self, settings: FrenetSettings) -> FrenetSettings:
        """``settings`` with the reference's candidate grid when ``candidate_grid`` is on."""
        if not self.candidate_grid:
            return settings
        return replace(settings, lateral_offsets_m=REFERENCE_LATERAL_OFFSETS_M, acc_min_gap_m=None)

    def coordinate(self, road: RoadGeometry, slope: SlopeLookup) -> tuple[RoadGeometry, SlopeLookup]:
        """The road and slope look-up of the planners: ``road`` itself, or with ``chord_coordinate``
        the same road in the chord-length parameter (:class:`ChordRoad`) and the slope at its
        road distance."""
        if not self.chord_coordinate:
            return road, slope
        chord = ChordRoad.of(road)
        return chord, lambda t: slope(chord.road_m(t))

    def fuel_vehicle(self, vehicle: VehicleModel) -> VehicleModel:
        """The vehicle whose fuel model the candidates and the accounting use (the NLP uses ``vehicle``)."""
        return vehicle.with_reference_highway_fuel(self.fuel_o4_v2, idle_clamp=not self.fuel_accounting)
