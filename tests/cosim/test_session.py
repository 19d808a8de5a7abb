"""The SUMO session: insertion, exact external control, readings, collisions, clean-up (real SUMO)."""

from __future__ import annotations

from pathlib import Path

import pytest

from emato_sumo.cosim.session import Insertion, SumoSession, VehicleType
from emato_sumo.kinds.base import DEFAULT_SEED
from emato_sumo.world import network

pytestmark = pytest.mark.sumo

NET = network.network_path("single_lane", "flat")
CAR = VehicleType("car", 4.5, 1.8, "HBEFA4/PC_petrol_Euro-4", 60.0)


def session(*insertions: Insertion) -> SumoSession:
    return SumoSession(NET, network.road_edges(NET, "road_0"), [CAR], list(insertions), 0.1, seed=DEFAULT_SEED)


@pytest.mark.parametrize("start_m", [50.0, 2980.0])  # on the first edge; on the third, crossing to the fourth at 3 km
def test_a_controlled_vehicle_drives_the_commanded_speed_with_the_ballistic_update(start_m: float) -> None:
    with session(Insertion("a", "car", start_m, 10.0)) as sim:
        sim.take_control("a")
        sim.track("a")
        position, speed = start_m, 10.0
        for k in range(30):
            target = 10.0 + 0.2 * k  # 2 m/s^2, above nothing SUMO would allow by itself here
            sim.command_speed("a", target)
            sim.step()
            position += 0.5 * (speed + target) * 0.1
            speed = target
            reading = sim.reading("a")
            assert reading.speed_mps == pytest.approx(target, abs=1e-9)
            assert reading.position_m == pytest.approx(position, abs=1e-6)
        assert reading.lane_index == 0 and reading.fuel_mgps > 0 and reading.heading_rad == pytest.approx(0.0, abs=1e-9)  # along +x
        x, y, z = reading.xyz_m
        assert (x, y) == pytest.approx((position, 0.0), abs=1e-3) and z == pytest.approx(100.0, abs=1e-3)


@pytest.mark.parametrize("front_m", [60.0, 1001.0])  # on one edge; the front car's back on the edge before
def test_overlapping_vehicles_count_as_collisions_without_teleports(front_m: float) -> None:
    with session(Insertion("front", "car", front_m, 5.0), Insertion("back", "car", front_m - 2.0, 5.0)) as sim:
        for vid in ("front", "back"):
            sim.take_control(vid)
            sim.command_speed(vid, 5.0)
        for _ in range(5):
            sim.step()
        assert sim.collisions == {"front": 1, "back": 1}  # one report per collision, not per step of overlap


def test_the_temporary_route_folder_is_removed_on_close() -> None:
    with session(Insertion("a", "car", 50.0, 10.0)) as sim:
        workdir = Path(sim._workdir.name)
        assert (workdir / "run.rou.xml").is_file()
        assert sim.sumo_version()
    assert not workdir.exists()


def test_a_vehicle_placed_beyond_the_road_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="placed far at .* instead of 30000.000 m"):
        session(Insertion("far", "car", 30_000.0, 10.0))  # beyond the 25 km road: SUMO would put it at the end
