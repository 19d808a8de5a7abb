"""What the co-simulation loop drives: one controller per vehicle it records.

Every step each controller reads the :class:`~emato_sumo.cosim.world.World` and acts on its
vehicle for the next step: drive-cycle leaders replay their cycle, planned egos run their
planner and execute the plan's first step (decision 3), SUMO-driven egos leave the step to
SUMO's car following, highway egos (:mod:`emato_sumo.cosim.highway`) plan among their
neighbours and are placed on the plan's next point.
"""

from __future__ import annotations

from operator import itemgetter
from typing import NamedTuple, Protocol

from emato_sumo.cosim.prediction import predict_ahead
from emato_sumo.cosim.world import World
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.types import EgoState, Horizon, LongitudinalPlanner, SlopeLookup
from emato_sumo.world.cycles import LeaderProfile
from emato_sumo.world.vehicles import VehicleModel


class StepInfo(NamedTuple):
    """What a planned ego's controller reports for one step (NaN / empty where it does not apply).

    The fields of :data:`RECORDED` are the timeseries columns of the same name
    (:meth:`record`); the planned position gives the column ``plan_error_m``, and a gap and a
    leader reported here replace those the loop measures.
    """

    solve_ms: float = float("nan")  # wall time of the plan's solve [ms] (see Plan.solve_ms)
    solver_iterations: int = 0
    solver_status: str = ""  # the solver that produced the plan, or the fallback used
    fallback: bool = False
    planned_s_m: float = float("nan")  # where the plan puts the vehicle after the step
    planned_d_m: float = 0.0
    closest_m: float = float("nan")  # centre distance to the nearest other vehicle now
    gap_m: float | None = None  # bumper gap to the vehicle ahead, when the controller knows it
    leader_id: str | None = None
    overlap: bool = False  # the body overlaps another vehicle's now (true geometry)
    plan_ms: float = float("nan")  # time spent generating and checking candidates [ms]
    xi_m: float = float("nan")  # EMATO-F: largest shift of the re-timed waypoints [m] (a diagnostic)
    gap_slack_m: float = float("nan")  # largest gap slack of the plan [m]: how far it goes below its gap floor
    reference_fuel_rate_mlps: float = float("nan")  # highway, reference.plane_point_kinematics: the reference's charge [mL/s]

    def record(self) -> tuple:
        """The values of the timeseries columns this step fills as reported, in the order of :data:`RECORDED`."""
        return _recorded_values(self)


RECORDED = ("closest_m", "overlap", "plan_ms", "solve_ms", "solver_iterations", "solver_status", "fallback", "xi_m", "gap_slack_m",
            "reference_fuel_rate_mlps")
"""The :class:`StepInfo` fields recorded as they are, each the timeseries column of its name."""
_recorded_values = itemgetter(*(StepInfo._fields.index(name) for name in RECORDED))


class Controller(Protocol):
    """One vehicle the loop drives and records.

    ``role`` is the timeseries' role (``ego``, ``leader``, ``traffic``); ``leader_id`` the vehicle
    whose gap is recorded (``None``: none, or the controller reports it in its :class:`StepInfo`);
    ``initial_accel_mps2`` the acceleration [m/s^2] at the start; ``takes_control``: SUMO hands the
    vehicle over (speed mode 0, no lane changes of its own) before the first step.
    """

    vehicle_id: str
    role: str
    algorithm: str
    leader_id: str | None
    initial_accel_mps2: float
    takes_control: bool

    def act(self, world: World, k: int) -> StepInfo | None:
        """Decide the vehicle's motion over step ``k`` (commands go to ``world.session``)."""
        ...


class CycleLeader:
    """Replays a drive cycle: commands the cycle's speed of the next sample every step."""

    role = "leader"
    takes_control = True
    leader_id = None

    def __init__(self, vehicle_id: str, profile: LeaderProfile):
        self.vehicle_id, self.profile = vehicle_id, profile
        self.algorithm = f"cycle:{profile.name}"
        self.initial_accel_mps2 = float(profile.a_mps2[0])

    def act(self, world: World, k: int) -> None:
        world.session.command_speed(self.vehicle_id, float(self.profile.v_mps[k + 1]))


class PlannedEgo:
    """An ego driven by a longitudinal planner behind the vehicle ``leader_id`` (or none),
    which is predicted over the horizon plus one sample (the ACC target's time). It publishes
    its plan every step (an ego behind it predicts it from that plan)."""

    role = "ego"
    takes_control = True

    def __init__(self, vehicle_id: str, algorithm: str, vehicle: VehicleModel, planner: LongitudinalPlanner, horizon: Horizon,
                 slope: SlopeLookup, leader_id: str | None, initial_accel_mps2: float = 0.0):
        self.vehicle_id, self.algorithm, self.vehicle, self.planner = vehicle_id, algorithm, vehicle, planner
        self.horizon, self.slope, self.leader_id = horizon, slope, leader_id
        self.initial_accel_mps2 = initial_accel_mps2
        self._accel = initial_accel_mps2  # the plan-integrated acceleration state (decision 3)
        self._applied = initial_accel_mps2  # the first step is clipped against the start acceleration too

    def act(self, world: World, k: int) -> StepInfo:
        ego = EgoState(world.position[self.vehicle_id], world.speed[self.vehicle_id], self._accel)
        leader = predict_ahead(world, self.leader_id, self.horizon.n + 1) if self.leader_id else None
        plan = self.planner.plan(ego, leader, self.slope)
        state, self._applied = execute_first_step(ego, plan, self._applied, self.vehicle.limits.jerk_max_mps3, world.dt_s)
        self._accel = state.a_mps2
        world.session.command_speed(self.vehicle_id, state.v_mps)
        world.publish(self.vehicle_id, plan)
        slack = float("nan") if plan.gap_slack_m is None else float(plan.gap_slack_m.max())
        return StepInfo(solve_ms=plan.solve_ms, solver_iterations=plan.iterations, solver_status=plan.status, fallback=plan.fallback,
                        planned_s_m=state.s_m, gap_slack_m=slack)


class ObservedVehicle:
    """A vehicle SUMO drives that is only recorded: an ego of SUMO's own car-following model
    (role ``ego``, scored the same way as the planned ones) or a traffic vehicle (role
    ``traffic``, driven by SUMO or the speed commanded at the start)."""

    takes_control = False
    initial_accel_mps2 = 0.0

    def __init__(self, vehicle_id: str, role: str, algorithm: str, leader_id: str | None = None):
        self.vehicle_id, self.role, self.algorithm, self.leader_id = vehicle_id, role, algorithm, leader_id

    def act(self, world: World, k: int) -> None:
        return None
