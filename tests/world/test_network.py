"""Tests for emato_sumo.world.network: building the SUMO networks and reading their slope back.

Includes a real SUMO run (libsumo) that checks the slope / elevation a driven vehicle sees.
Run with ``-s`` to see the measured slope errors per network.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from emato_sumo.world import network, road

NETWORKS = [(kind, name) for kind in network.ROAD_NAMES for name in road.PROFILE_NAMES]
SLOPE_TOL_RAD = 1e-3


def lane_shape(path: Path, lane_id: str) -> np.ndarray:
    """The 3-D shape of lane ``lane_id`` and of the lanes of the same index along its chain of
    edges, joined (each next lane starts where the one before ends: no junction between)."""
    import sumolib

    net = sumolib.net.readNet(str(path), withInternal=False)
    index = lane_id.rsplit("_", 1)[1]
    shapes = [np.asarray(net.getLane(f"{edge}_{index}").getShape3D(), dtype=float) for edge in network.road_edges(path, lane_id).edge_ids]
    for before, after in itertools.pairwise(shapes):
        np.testing.assert_array_equal(after[0], before[-1])
    return np.concatenate([shapes[0]] + [shape[1:] for shape in shapes[1:]])


def test_all_standard_networks_committed():
    for kind, name in NETWORKS:
        path = network.network_path(kind, name)
        assert path.is_file(), path
        assert path.name == f"{kind}_{name}.net.xml"
    assert len(NETWORKS) == 12


@pytest.mark.sumo
@pytest.mark.parametrize(("kind", "name"), [("single_lane", "rolling"), ("three_lane", "steep")])
def test_rebuild_is_byte_identical(tmp_path, kind, name):
    out = network.build_network(network.road_geometry(kind, road.named(name)), tmp_path / f"{kind}_{name}.net.xml")
    assert out == tmp_path / f"{kind}_{name}.net.xml"
    built = out.read_bytes()
    committed = network.network_path(kind, name).read_bytes()
    assert len(built) == len(committed)
    assert built == committed
    assert b"generated on" not in built  # the timestamp is normalised away
    assert not list(tmp_path.glob("*.partial"))


@pytest.mark.sumo
def test_build_rejects_coarse_spacing(tmp_path):
    with pytest.raises(ValueError, match="spacing"):
        network.build_network(network.road_geometry("single_lane", road.named("flat")), tmp_path / "x.net.xml", spacing_m=10.0)
    with pytest.raises(ValueError, match="edges must be at least one shape spacing"):
        network.build_network(network.road_geometry("single_lane", road.named("flat")), tmp_path / "x.net.xml", edge_length_m=1.0)
    assert not list(tmp_path.iterdir())


def test_reference_lane_ids():
    assert network.reference_lane_id("single_lane") == "road_0"
    assert network.reference_lane_id("three_lane") == "road_1"


@pytest.mark.parametrize(("kind", "name"), NETWORKS)
def test_network_slope_matches_profile(kind, name):
    path = network.network_path(kind, name)
    profile = road.named(name)
    geometry = network.road_geometry(kind, profile)
    lane_id = network.reference_lane_id(kind)
    assert lane_id == {"single_lane": "road_0", "three_lane": "road_1", "three_lane_long": "road_1"}[kind]

    read = network.lane_slope_profile(path, lane_id)
    s = np.linspace(0.0, read.length_m, int(read.length_m / 0.5) + 1)  # every 0.5 m
    dense_error = np.abs(read.slope_rad(s) - profile.slope_rad(s)).max()
    assert dense_error < SLOPE_TOL_RAD

    shape = lane_shape(path, lane_id)
    seg = np.diff(shape, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    position = np.concatenate(([0.0], np.cumsum(seg_len)))
    midpoints = 0.5 * (position[1:] + position[:-1])
    raw_error = np.abs(np.arcsin(seg[:, 2] / seg_len) - profile.slope_rad(midpoints)).max()
    assert raw_error < SLOPE_TOL_RAD
    # Measured ~2.6e-5 rad (4-decimal coordinates): 1e-4 also catches e.g. atan(dz/dl) for asin.
    assert max(dense_error, raw_error) < 1e-4
    # Shape points every 5 m or closer (the 1e-3 m allows for the 4-decimal coordinates).
    assert seg_len.max() <= network.SHAPE_SPACING_M + 1e-3
    assert read.length_m == pytest.approx(position[-1], abs=1e-9)
    # Elevations along the lane are the profile's (start at 100 m, no grade smoothing).
    assert shape[0, 2] == pytest.approx(100.0, abs=1e-4)
    s_shape, _ = geometry.global_to_frenet(shape[:, 0], shape[:, 1])
    assert np.abs(shape[:, 2] - profile.elevation_m(s_shape)).max() < 1e-3
    # SUMO's lane position (polyline length) equals s up to the chord-vs-arc shortening.
    assert np.abs(position - s_shape).max() < 0.05
    print(
        f"\n{kind}_{name} ({lane_id}): max slope error {dense_error:.2e} rad (dense, 0.5 m), "
        f"{raw_error:.2e} rad (segment midpoints), max |lane pos - s| {np.abs(position - s_shape).max():.4f} m"
    )
    if name == "flat":
        assert dense_error == 0.0 and raw_error == 0.0


@pytest.mark.parametrize("name", road.PROFILE_NAMES)
def test_single_lane_length(name):
    path = network.network_path("single_lane", name)
    chain = network.road_edges(path, "road_0")
    assert chain.length_m == pytest.approx(network.SINGLE_LANE_LENGTH_M, abs=0.01)
    shape = lane_shape(path, "road_0")
    assert np.linalg.norm(np.diff(shape, axis=0), axis=1).sum() == pytest.approx(network.SINGLE_LANE_LENGTH_M, abs=0.01)
    np.testing.assert_allclose(shape[:, 1], 0.0, atol=1e-4)  # straight along x


@pytest.mark.parametrize("name", road.PROFILE_NAMES)
def test_the_single_lane_road_is_a_chain_of_1km_edges_without_junction_lanes(name):
    import sumolib

    path = network.network_path("single_lane", name)
    net = sumolib.net.readNet(str(path), withInternal=True)
    chain = network.road_edges(path, "road_0")
    assert chain.edge_ids == ("road",) + tuple(f"road.{1000 * k}" for k in range(1, 25))
    assert {e.getID() for e in net.getEdges(withInternal=True)} == set(chain.edge_ids)  # no internal lanes
    lengths = np.array([net.getLane(f"{edge}_0").getLength() for edge in chain.edge_ids])
    np.testing.assert_allclose(lengths, 1000.0, atol=1e-3)
    np.testing.assert_array_equal(chain.starts_m, np.concatenate(([0.0], np.cumsum(lengths)[:-1])))
    assert chain.length_m == pytest.approx(lengths.sum(), abs=1e-9)
    for before, after in itertools.pairwise(chain.edge_ids):
        assert [e.getID() for e in net.getEdge(before).getOutgoing()] == [after]
    assert not net.getEdge(chain.edge_ids[-1]).getOutgoing()


def test_the_highway_is_one_edge():
    chain = network.road_edges(network.network_path("three_lane", "rolling"), "road_1")
    assert chain.edge_ids == ("road",) and chain.starts_m == (0.0,)


def test_a_chain_locates_road_distances_on_its_edges():
    chain = network.EdgeChain(("a", "b", "c"), (0.0, 999.5, 2000.0), 3000.0)
    assert chain.locate(0.0) == (0, 0.0)
    assert chain.locate(999.0) == (0, 999.0)
    assert chain.locate(999.5) == (1, 0.0)
    assert chain.locate(2500.0) == (2, 500.0)
    assert chain.locate(3100.0) == (2, 1100.0)  # beyond the end: past the last edge's end
    assert chain.locate(-1.0) == (0, -1.0)
    assert chain.start_m("b") == 999.5


@pytest.mark.sumo
def test_a_single_edge_build_has_the_chains_slope_profile(tmp_path):
    one = network.build_network(network.road_geometry("single_lane", road.named("rolling")), tmp_path / "one.net.xml", edge_length_m=math.inf)
    assert network.road_edges(one, "road_0").edge_ids == ("road",)
    single = network.lane_slope_profile(one, "road_0")
    chained = network.lane_slope_profile(network.network_path("single_lane", "rolling"), "road_0")
    np.testing.assert_allclose(chained.s_table_m, single.s_table_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(chained.theta_table_rad, single.theta_table_rad, rtol=0, atol=1e-15)
    assert chained.length_m == pytest.approx(single.length_m, abs=1e-9)


@pytest.mark.sumo
def test_edges_joined_by_internal_lanes_are_rejected(tmp_path):
    import subprocess

    (tmp_path / "r.nod.xml").write_text('<nodes><node id="a" x="0" y="0" z="0"/><node id="b" x="500" y="0" z="1"/>'
                                        '<node id="c" x="1000" y="0" z="2"/></nodes>')
    (tmp_path / "r.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="1"/><edge id="next" from="b" to="c" numLanes="1"/></edges>')
    subprocess.run([network.netconvert_binary(), "-n", "r.nod.xml", "-e", "r.edg.xml", "-o", "r.net.xml", "--no-turnarounds", "true"],
                   cwd=tmp_path, check=True, capture_output=True)
    with pytest.raises(ValueError, match="edges road and next meet through an internal lane.*--no-internal-links"):
        network.road_edges(tmp_path / "r.net.xml", "road_0")


@pytest.mark.parametrize("kind", network.ROAD_NAMES)
def test_road_length_is_the_geometrys_without_building_it(kind):
    for profile in (road.named("steep"), road.TabulatedProfile(name="short", length_m=9_000.0, s_table_m=np.array([0.0, 9_000.0]),
                                                               theta_table_rad=np.array([0.0, 0.05]))):
        expected = network.road_geometry(kind, profile).length_m
        assert network.road_length_m(kind, profile) == pytest.approx(expected, rel=1e-9)
    assert network.road_length_m("single_lane", road.named("flat")) == network.SINGLE_LANE_LENGTH_M


@pytest.mark.parametrize(("road_name", "name"), [("three_lane", "flat"), ("three_lane", "rolling"), ("three_lane", "steep"),
                                               ("three_lane_long", "rolling")])
def test_three_lanes_4m_apart(road_name, name):
    path = network.network_path(road_name, name)
    profile = road.named(name)
    geometry = network.road_geometry(road_name, profile)
    reference = lane_shape(path, "road_1")
    for index, offset in enumerate((-4.0, 0.0, 4.0)):
        shape = lane_shape(path, f"road_{index}")
        s, d = geometry.global_to_frenet(shape[:, 0], shape[:, 1])
        # Lane 0 is 4 m to the right (d = -4), lane 2 4 m to the left. SUMO offsets the
        # outer lanes' vertices along the bisector of neighbouring segments, which is
        # 4/cos(half the turn per 5 m segment) - 4 <= 2 mm too wide on the tightest bend.
        np.testing.assert_allclose(d, offset, atol=3e-3)
        assert s[-1] == pytest.approx(geometry.length_m, abs=0.01)
        np.testing.assert_allclose(shape[:, 2], reference[:, 2], atol=1e-4)  # flat across the road
        np.testing.assert_allclose(shape[:, 2], profile.elevation_m(np.clip(s, 0.0, None)), atol=1e-3)


def test_the_long_highway_is_the_paper_curve_twice():
    """three_lane_long: the paper's waypoints laid end to end twice, one natural spline: about
    twice as long, the end of the first copy on the road, curvature of the same order."""
    flat = road.named("flat")
    paper, long = network.road_geometry("three_lane", flat), network.road_geometry("three_lane_long", flat)
    assert long.length_m == pytest.approx(7574.01, abs=0.01) and 1.99 < long.length_m / paper.length_m < 2.01
    _, d = long.line.to_frenet(np.array([2900.0, 5800.0]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(d, 0.0, atol=1e-6)  # through the waypoints (2900, 0) and (5800, 0)
    h = np.linspace(0.0, long.line.length_m, 20_000)
    radius = 1.0 / np.abs(long.line.curvature_per_m(h)).max()
    assert 75.0 < radius < 81.2  # the paper curve's smallest radius is 81.1 m


# ---------------------------------------------------------------------------------------
# A real SUMO run: the slope and elevation a vehicle sees


@contextlib.contextmanager
def sumo(net_path: Path, route_path: Path):
    import libsumo
    import sumolib

    libsumo.start([
        sumolib.checkBinary("sumo"), "-n", str(net_path), "-r", str(route_path),
        "--step-length", "0.1", "--step-method.ballistic", "true", "--no-step-log", "true",
        "--collision.action", "warn", "--time-to-teleport", "-1", "--no-warnings", "true",
    ])
    try:
        yield libsumo
    finally:
        libsumo.close()


def write_route(path: Path, lane_index: int, length_m: float, edges: tuple[str, ...]) -> Path:
    path.write_text(
        "<routes>\n"
        f'    <vType id="car" length="{length_m}" maxSpeed="40" accel="3" decel="5" sigma="0"/>\n'
        f'    <route id="r" edges="{" ".join(edges)}"/>\n'
        f'    <vehicle id="ego" type="car" route="r" depart="0" departLane="{lane_index}" departPos="0" departSpeed="20"/>\n'
        "</routes>\n"
    )
    return path


def drive(tmp_path: Path, kind: str, name: str, lane_index: int, steps: int, length_m: float = 4.5) -> dict[str, float]:
    net_path = network.network_path(kind, name)
    profile = road.named(name)
    geometry = network.road_geometry(kind, profile)
    lane_id = f"{network.EDGE_ID}_{lane_index}"
    read = network.lane_slope_profile(net_path, lane_id)
    chain = network.road_edges(net_path, lane_id)
    errors = {"network_vs_profile_rad": 0.0, "getSlope_vs_profile_deg": 0.0, "z_m": 0.0, "xy_vs_frenet_m": 0.0}
    last_pos = None
    with sumo(net_path, write_route(tmp_path / "ego.rou.xml", lane_index, length_m, chain.edge_ids)) as traci:
        traci.simulationStep()
        assert traci.vehicle.getIDList() == ("ego",)
        traci.vehicle.setSpeedMode("ego", 0)
        traci.vehicle.setLaneChangeMode("ego", 0)
        for _ in range(steps):
            traci.vehicle.setSpeed("ego", 20.0)
            traci.simulationStep()
            edge = traci.vehicle.getRoadID("ego")
            assert traci.vehicle.getLaneID("ego") == f"{edge}_{lane_index}"
            pos = chain.start_m(edge) + traci.vehicle.getLanePosition("ego")  # front bumper, 3-D arc length
            assert traci.vehicle.getSpeed("ego") == pytest.approx(20.0, abs=1e-9)
            if last_pos is not None:
                assert pos - last_pos == pytest.approx(2.0, abs=1e-6)
            last_pos = pos
            # (a) slope read from the network vs the profile formula at the lane position
            error = abs(float(read.slope_rad(pos)) - float(profile.slope_rad(pos)))
            errors["network_vs_profile_rad"] = max(errors["network_vs_profile_rad"], error)
            # (b) SUMO's getSlope [deg] is the chord slope between front and back, i.e. about
            # the profile slope at the vehicle's middle; skip steps whose back is still off the lane.
            if pos >= length_m:
                expected = np.degrees(float(profile.slope_rad(pos - 0.5 * length_m)))
                error = abs(traci.vehicle.getSlope("ego") - expected)
                errors["getSlope_vs_profile_deg"] = max(errors["getSlope_vs_profile_deg"], error)
            # (c) SUMO's 3-D position: elevation and plane position of Frenet (pos, lane offset)
            x, y, z = traci.vehicle.getPosition3D("ego")
            errors["z_m"] = max(errors["z_m"], abs(z - float(profile.elevation_m(pos))))
            # SUMO moves on the 5 m polyline: on the tightest bend its chord lies up to
            # (5 m)^2 * 0.01233 / 8 = 0.04 m inside the arc, hence the 0.05 m tolerance below.
            fx, fy, _ = geometry.frenet_to_global(pos, geometry.lane_offsets_m[lane_index])
            errors["xy_vs_frenet_m"] = max(errors["xy_vs_frenet_m"], float(np.hypot(x - fx, y - fy)))
    assert last_pos == pytest.approx(2.0 * steps, abs=1e-6)
    print(f"\nSUMO run {kind}_{name} lane {lane_id}, {steps} steps: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    return errors


@pytest.mark.sumo
def test_sumo_single_lane_rolling(tmp_path):
    errors = drive(tmp_path, "single_lane", "rolling", 0, 1000)  # 2 km at 20 m/s
    assert errors["network_vs_profile_rad"] < 1e-3
    assert errors["getSlope_vs_profile_deg"] < 0.2
    assert errors["z_m"] < 0.05
    assert errors["xy_vs_frenet_m"] < 0.05


@pytest.mark.sumo
def test_sumo_three_lane_rolling_middle_lane(tmp_path):
    errors = drive(tmp_path, "three_lane", "rolling", 1, 350)  # 700 m, past the tightest bend (s ~ 625 m)
    assert errors["network_vs_profile_rad"] < 1e-3
    assert errors["getSlope_vs_profile_deg"] < 0.2
    assert errors["z_m"] < 0.05
    assert errors["xy_vs_frenet_m"] < 0.05
