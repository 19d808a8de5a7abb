"""Adaptive cruise control behind a predicted leader (paper Table I, docs/method.md decision 9).

``Quintic`` is the reference's single quintic BVP to the ACC target; ``EMATO-B``, ``-R`` and
``-V`` are the NLP variants with the gap band ``[d_min, d_min + d_max]`` kept softly. Both
planners follow the longitudinal planner protocol: ``plan(ego, leader, slope) -> Plan`` with
the leader predicted over ``horizon.n + 1`` samples.

A gap below ``d_min`` (the HWFET start: 14.25 m) is opened the way an ACC opens it, not at
once: the plan's gap floor is then the gap a gentle opening from the present state keeps
(:meth:`~emato_sumo.planning.settings.AccSettings.gap_floor`). On the ablation's HWFET
runs the truck then slows to 10.4 m/s at -0.2 m/s^2 and the gap reaches d_min after 6-8 s,
instead of braking at -3 m/s^2 to 2.8 m/s.
"""

from __future__ import annotations

import time
from dataclasses import replace

from emato_sumo.planning.emato import EmatoPlanner, predicted_positions
from emato_sumo.planning.longitudinal import (
    SafeFollowing,
    bounded_rollout,
    plan_from_motion,
    sample_polynomial,
)
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import NlpInstance, Variant
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, Plan, Prediction, SlopeLookup
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.world.vehicles import VehicleModel

ACC_VARIANTS = (Variant.B, Variant.R, Variant.V)


def quintic_to_target(vehicle: VehicleModel, ego: EgoState, leader: Prediction, settings: AccSettings, horizon: Horizon,
                      slope: SlopeLookup) -> Plan:
    """The single quintic from the ego state to the ACC target at leader sample ``n``
    (``T = n dt``, one step beyond the plan's last sample, as the reference's ``Quintic_1d``
    with its 5 s to the NLP's 4.9 s), sampled on the horizon's ``n`` points.

    The quintic's jerk is not bounded (as in the reference); speed is clipped at zero.
    """
    n, dt = horizon.n, horizon.dt_s
    poly = quintic(ego.s_m, ego.v_mps, ego.a_mps2, *settings.target(leader, n), n * dt)
    s, v, a, j = sample_polynomial(poly, n, dt)
    return plan_from_motion(vehicle, dt, s, v, a, j, slope(s), status="quintic")


class QuinticAcc:
    """Paper "Quintic": replan the quintic to the ACC target every step."""

    def __init__(self, vehicle: VehicleModel, settings: AccSettings, horizon: Horizon):
        self.vehicle, self.settings, self.horizon = vehicle, settings, horizon

    def plan(self, ego: EgoState, leader: Prediction, slope: SlopeLookup) -> Plan:
        """The quintic plan for this step (``solve_ms`` = its computation time)."""
        start = time.perf_counter()
        plan = quintic_to_target(self.vehicle, ego, leader, self.settings, self.horizon, slope)
        return plan.with_status(solve_ms=1e3 * (time.perf_counter() - start))


class EmatoAcc:
    """EMATO-B / -R / -V car following (decision 9).

    B: end state = ACC target; R: end position within ``end_relax_m`` of it; V: no end
    constraint, start acceleration free, speed tracking of the predicted leader with weight
    ``speed_tracking_weight`` (default ``0.01 w_j``, as the reference). The slope at the
    predicted positions comes from ``slope`` (the network's lane profile), evaluated at the
    previous plan's positions and fixed during the solve (paper Remark 1).
    """

    def __init__(self, vehicle: VehicleModel, variant: Variant, settings: AccSettings, weights: ObjectiveWeights,
                 horizon: Horizon, solver: SolverSettings = SolverSettings()):
        if variant not in ACC_VARIANTS:
            raise ValueError(f"{variant} is not an ACC variant: allowed {', '.join(v.value for v in ACC_VARIANTS)}")
        self.vehicle, self.variant, self.settings, self.horizon = vehicle, variant, settings, horizon
        if variant is Variant.V:
            w_v = 0.01 * weights.w_j if settings.speed_tracking_weight is None else settings.speed_tracking_weight
            weights = replace(weights, w_v=w_v)
        self.weights = weights
        self.emato = EmatoPlanner(vehicle, variant, horizon.n, horizon.dt_s, solver, elastic_end=settings.elastic_end)

    def instance(self, ego: EgoState, leader: Prediction, slope: SlopeLookup) -> NlpInstance:
        """The NLP instance of this step (``leader`` with ``n + 1`` samples)."""
        n, dt = self.horizon.n, self.horizon.dt_s
        settings = self.settings
        theta = slope(predicted_positions(self.emato.previous, ego, n, dt))
        end_s, end_v, end_a = settings.target(leader, n - 1)
        # A floor below d_min enters the NLP as leader positions moved ahead by d_min - floor:
        # its gap band's lower edge d_min then sits at the floor. The upper edge moves by the
        # same (at most d_min, while the gap is below d_min: far from d_min + d_max).
        lift = settings.d_min_m - settings.gap_floor(ego, leader, n, dt, self.vehicle.limits.jerk_max_mps3)
        return NlpInstance(
            start=ego,
            slope_rad=theta,
            weights=self.weights,
            end_s_m=end_s,
            end_s_tolerance_m=settings.end_relax_m if self.variant is Variant.R else 0.0,
            end_v_mps=end_v,
            end_a_mps2=end_a,
            leader_s_m=leader.s_m[:n] + lift,
            gap_min_m=settings.d_min_m,
            gap_max_m=settings.d_min_m + settings.d_max_m,
            v_ref_mps=leader.v_mps[:n] if self.variant is Variant.V else None,
        )

    def plan(self, ego: EgoState, leader: Prediction, slope: SlopeLookup) -> Plan:
        """The EMATO plan for this step (``leader`` with ``n + 1`` samples). With no usable
        solution: the shifted previous plan, else the ACC quintic rolled out within the
        vehicle bounds. Both fallbacks keep to the safe speed behind the predicted leader
        (:class:`SafeFollowing`, standstill ``d_min``): a shifted plan that exceeds it is
        replaced by the roll-out, which brakes for it."""
        inst = self.instance(ego, leader, slope)
        dt = self.horizon.dt_s

        def following() -> SafeFollowing:  # built only when a fallback needs it
            return SafeFollowing.for_vehicle(self.vehicle, leader, self.settings.d_min_m, dt)

        def reference() -> Plan:
            guide = quintic_to_target(self.vehicle, ego, leader, self.settings, self.horizon, slope)
            return bounded_rollout(self.vehicle, ego, guide.a_mps2, inst.slope_rad, dt, following=following())

        return self.emato.plan(inst, reference, lambda plan: following().admits(plan))
