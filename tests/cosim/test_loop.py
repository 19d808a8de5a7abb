"""The co-simulation loop on a real SUMO run: what it records each step, the stop rule."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.cosim.controllers import CycleLeader, StepInfo
from emato_sumo.cosim.loop import RECORD_FIELDS, Simulation, co_simulate
from emato_sumo.cosim.session import Insertion
from emato_sumo.kinds.base import vehicle_type
from emato_sumo.world import cycles, network, vehicles

pytestmark = pytest.mark.sumo

DT = 0.1


class Follower:
    """Holds a constant speed behind the leader; reports a made-up solve time."""

    role, algorithm, takes_control, initial_accel_mps2 = "ego", "test", True, 0.0

    def __init__(self, vehicle_id: str, leader_id: str, speed_mps: float):
        self.vehicle_id, self.leader_id, self.speed = vehicle_id, leader_id, speed_mps

    def act(self, world, k: int) -> StepInfo:
        world.session.command_speed(self.vehicle_id, self.speed)
        return StepInfo(solve_ms=float(k), planned_s_m=world.position[self.vehicle_id] + self.speed * DT, solver_status="steady")


def leader_profile() -> cycles.LeaderProfile:
    t = np.arange(0, 31.0)
    return cycles.DriveCycle("ramp", t, np.interp(t, [0, 10, 30], [8.0, 12.0, 12.0])).resample(DT)


def test_the_loop_records_every_controlled_vehicle_before_each_step_and_stops_on_request() -> None:
    truck = vehicles.load("truck")
    profile = leader_profile()
    leader, ego = CycleLeader("leader", profile), Follower("ego", "leader", 8.0)
    insertions = (Insertion("leader", "leader", 100.0, float(profile.v_mps[0])), Insertion("ego", "ego", 60.0, 8.0))
    net = network.network_path("single_lane", "flat")
    simulation = Simulation(net, network.road_edges(net, "road_0"),
                            (vehicle_type(truck, "leader"), vehicle_type(truck, "ego")), insertions, (leader, ego),
                            steps=200, dt_s=DT, seed=42, stop=lambda world, k: world.position["ego"] >= 70.0)
    calls = []
    result = co_simulate(simulation, progress=calls.append)
    records = {vid: [dict(zip(RECORD_FIELDS, r, strict=True)) for r in rows] for vid, rows in result.observations.records.items()}
    steps = len(records["ego"]) - 1  # and the state after the last step
    assert steps == 13 and calls == list(range(steps))  # 60 m + 8 m/s * 1.3 s >= 70 m
    first, final = records["ego"][0], records["ego"][-1]
    assert first["time_s"] == 0.0 and first["s_m"] == pytest.approx(60.0) and first["gap_m"] == pytest.approx(40.0)
    for k, record in enumerate(records["ego"][:-1]):
        assert record["v_next_mps"] == pytest.approx(8.0) and record["solve_ms"] == k and record["plan_error_m"] < 1e-6
    assert final["time_s"] == pytest.approx(1.3) and final["s_m"] == pytest.approx(70.4) and np.isnan(final["v_next_mps"])
    lead = records["leader"][:-1]
    np.testing.assert_allclose([r["v_next_mps"] for r in lead], profile.v_mps[1:steps + 1], atol=1e-9)
    assert lead[0]["leader_id"] == "" and np.isnan(lead[0]["gap_m"])
    assert result.collisions == {} and result.sumo_version
