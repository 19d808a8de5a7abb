"""Adaptive cruise control behind a predicted leader (paper Table I, docs/method.md, decision 9).

``Quintic`` is the reference's single quintic BVP to the ACC target; ``EMATO-B``, ``-R`` and
``-V`` are the NLP variants with the gap band ``[d_min, d_min + d_max]`` kept softly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from emato_sumo.planning.emato import EmatoPlanner, SlopeLookup, predicted_positions
from emato_sumo.planning.longitudinal import (
    SafeFollowing,
    bounded_rollout,
    plan_from_motion,
    sample_polynomial,
)
from emato_sumo.planning.nlp import NlpInstance, Variant
from emato_sumo.planning.polynomials import quintic
from emato_sumo.planning.types import EgoState, Plan, Prediction
from emato_sumo.planning.weights import ObjectiveWeights
from emato_sumo.vehicles import VehicleModel

ACC_VARIANTS = {"EMATO-B": Variant.B, "EMATO-R": Variant.R, "EMATO-V": Variant.V}


@dataclass(frozen=True)
class AccSpacing:
    """ACC spacing policy: target gap ``time_headway_s v_l + d_min_m``; the gap stays in
    ``[d_min_m, d_min_m + d_max_m]``; EMATO-R's end position may miss the target by
    ``end_relax_m``."""

    d_min_m: float = 30.0
    d_max_m: float = 200.0
    time_headway_s: float = 1.5
    end_relax_m: float = 30.0

    def target(self, leader: Prediction, k: int) -> tuple[float, float, float]:
        """ACC end state ``(s, v, a)`` at leader sample ``k``: ``s_l - (T_h v_l + d_min)``."""
        return (
            float(leader.s_m[k] - (self.time_headway_s * leader.v_mps[k] + self.d_min_m)),
            float(leader.v_mps[k]),
            float(leader.a_mps2[k]),
        )


def quintic_to_target(vehicle: VehicleModel, ego: EgoState, leader: Prediction, spacing: AccSpacing, n: int, dt_s: float, slope: SlopeLookup) -> Plan:
    """The single quintic from the ego state to the ACC target ``n dt`` ahead, sampled on ``n`` points.

    ``leader`` needs ``n + 1`` samples (the target is at sample ``n``, i.e. ``T = n dt``).
    The quintic's jerk is not bounded (as in the reference); speed is clipped at zero.
    """
    end = spacing.target(leader, n)
    poly = quintic(ego.s_m, ego.v_mps, ego.a_mps2, *end, n * dt_s)
    s, v, a, j = sample_polynomial(poly, n, dt_s)
    return plan_from_motion(vehicle, dt_s, s, v, a, j, slope(s), status="quintic")


class QuinticAcc:
    """Paper "Quintic": replan the quintic to the ACC target every step."""

    def __init__(self, vehicle: VehicleModel, spacing: AccSpacing, n: int = 50, dt_s: float = 0.1):
        self.vehicle, self.spacing, self.n, self.dt_s = vehicle, spacing, n, dt_s

    def plan(self, ego: EgoState, leader: Prediction, slope: SlopeLookup) -> Plan:
        """The quintic plan for this step (``solve_ms`` = its computation time)."""
        start = time.perf_counter()
        plan = quintic_to_target(self.vehicle, ego, leader, self.spacing, self.n, self.dt_s, slope)
        return plan.with_status(solve_ms=1e3 * (time.perf_counter() - start))


class EmatoAcc:
    """EMATO-B / -R / -V car following (decision 9).

    B: end state = ACC target; R: end position within ``end_relax_m`` of it; V: no end
    constraint, start acceleration free, speed tracking of the predicted leader with weight
    ``speed_tracking_weight`` (default ``0.01 w_j``, as the reference). The slope at the
    predicted positions comes from ``slope`` (the network's lane profile), evaluated at the
    previous plan's positions and fixed during the solve (paper Remark 1).
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        algorithm: str,
        spacing: AccSpacing,
        weights: ObjectiveWeights,
        n: int = 50,
        dt_s: float = 0.1,
        solver: str = "sqp",
        speed_tracking_weight: float | None = None,
    ):
        if algorithm not in ACC_VARIANTS:
            raise ValueError(f"unknown EMATO ACC algorithm {algorithm!r}: allowed {', '.join(ACC_VARIANTS)}")
        self.vehicle, self.spacing, self.dt_s = vehicle, spacing, dt_s
        self.variant = ACC_VARIANTS[algorithm]
        if self.variant is Variant.V:
            w_v = 0.01 * weights.w_j if speed_tracking_weight is None else speed_tracking_weight
            weights = ObjectiveWeights(w_v, weights.w_a, weights.w_b, weights.w_j, weights.w_f)
        self.weights = weights
        self.planner = EmatoPlanner(vehicle, self.variant, n, dt_s, solver)

    @property
    def n(self) -> int:
        """Samples per plan."""
        return self.planner.n

    def instance(self, ego: EgoState, leader: Prediction, slope: SlopeLookup) -> NlpInstance:
        """The NLP instance of this step (``leader`` with ``n + 1`` samples)."""
        n = self.n
        theta = slope(predicted_positions(self.planner.previous, ego, n, self.dt_s))
        end_s, end_v, end_a = self.spacing.target(leader, n - 1)
        return NlpInstance(
            start=ego,
            slope_rad=theta,
            weights=self.weights,
            end_s_m=end_s,
            end_s_tolerance_m=self.spacing.end_relax_m if self.variant is Variant.R else 0.0,
            end_v_mps=end_v,
            end_a_mps2=end_a,
            leader_s_m=leader.s_m[:n],
            gap_min_m=self.spacing.d_min_m,
            gap_max_m=self.spacing.d_min_m + self.spacing.d_max_m,
            v_ref_mps=leader.v_mps[:n] if self.variant is Variant.V else None,
        )

    def plan(self, ego: EgoState, leader: Prediction, slope: SlopeLookup, inst: NlpInstance | None = None) -> Plan:
        """The EMATO plan for this step (``leader`` with ``n + 1`` samples); ``inst`` defaults
        to :meth:`instance`. With no usable solution: the shifted previous plan, else the
        ACC quintic rolled out within the vehicle bounds. Both fallbacks keep to the safe
        speed behind the predicted leader (:class:`SafeFollowing`, standstill ``d_min``): a
        shifted plan that exceeds it is replaced by the roll-out, which brakes for it."""
        inst = self.instance(ego, leader, slope) if inst is None else inst

        def following() -> SafeFollowing:  # built only when a fallback needs it
            return SafeFollowing.for_vehicle(self.vehicle, leader, self.spacing.d_min_m, self.dt_s)

        def reference() -> Plan:
            guide = quintic_to_target(self.vehicle, ego, leader, self.spacing, self.n, self.dt_s, slope)
            return bounded_rollout(self.vehicle, ego, guide.a_mps2, inst.slope_rad, self.dt_s, following=following())

        return self.planner.plan(inst, reference, lambda plan: following().admits(plan))

