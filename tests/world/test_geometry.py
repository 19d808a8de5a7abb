"""Tests for emato_sumo.world.geometry: the paper highway line, Frenet <-> global maps, lanes."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.world import geometry, network, road

WAYPOINTS = np.array([geometry.HIGHWAY_WAYPOINTS_X, geometry.HIGHWAY_WAYPOINTS_Y]).T


@pytest.fixture(scope="module")
def line() -> geometry.ReferenceLine:
    return geometry.paper_highway_line()


@pytest.fixture(scope="module")
def rolling_highway() -> geometry.RoadGeometry:
    return network.road_geometry("three_lane", road.named("rolling"))


def test_waypoints_are_the_papers():
    assert geometry.HIGHWAY_WAYPOINTS_X == (0.0, 350.0, 700.0, 1300.0, 1700.0, 2500.0, 2900.0)
    assert geometry.HIGHWAY_WAYPOINTS_Y == (0.0, 500.0, 150.0, 65.0, 0.0, -500.0, 0.0)


def test_highway_length(line):
    # docs/method.md section 3.4: 3787.58 m, from the reference's polyline at spline-parameter steps of 0.1
    # (which stops 0.05 short of the end and cuts corners); the true arc length is ~0.06 m more.
    assert line.length_m == pytest.approx(3787.6, abs=0.1)
    assert line.length_m == pytest.approx(3787.58, abs=0.1)
    # The chord parameter (docs/method.md section 3.4: 3700.25) is not the arc length.
    assert line.t_end == pytest.approx(3700.25, abs=0.01)
    # Independent check of the Gauss-Legendre arc length: a fine polyline of the same splines.
    t = np.linspace(0.0, line.t_end, 1_000_001)
    polyline = np.hypot(np.diff(line.spline_x(t)), np.diff(line.spline_y(t))).sum()
    assert line.length_m == pytest.approx(polyline, abs=1e-3)
    t = np.arange(0.0, line.t_end, 0.1)
    reference_polyline = np.hypot(np.diff(line.spline_x(t)), np.diff(line.spline_y(t))).sum()
    assert reference_polyline == pytest.approx(3787.58, abs=0.005)


def test_highway_passes_through_waypoints(line):
    h, d = line.to_frenet(WAYPOINTS[:, 0], WAYPOINTS[:, 1])
    np.testing.assert_allclose(d, 0.0, atol=1e-3)
    assert h[0] == pytest.approx(0.0, abs=1e-6) and h[-1] == pytest.approx(line.length_m, abs=1e-3)
    assert np.all(np.diff(h) > 400.0)
    x, y = line.point(h)
    assert np.hypot(x - WAYPOINTS[:, 0], y - WAYPOINTS[:, 1]).max() < 1e-3
    # Start and end points exactly.
    assert np.allclose(line.point(0.0), (0.0, 0.0), atol=1e-9)
    assert np.allclose(line.point(line.length_m), (2900.0, 0.0), atol=1e-6)


def test_highway_parametrised_by_arc_length(line):
    h = np.linspace(0.0, line.length_m, 7577)  # ~0.5 m steps
    x, y = line.point(h)
    step = np.hypot(np.diff(x), np.diff(y))
    np.testing.assert_allclose(step, np.diff(h), rtol=2e-5)
    heading = line.heading_rad(h[:-1])
    np.testing.assert_allclose(np.arctan2(np.diff(y), np.diff(x)), heading, atol=5e-3)
    with pytest.raises(ValueError):
        line.point(line.length_m + 1.0)


def test_highway_max_curvature(line):
    h = np.linspace(0.0, line.length_m, 400_001)
    kappa = line.curvature_per_m(h)
    assert np.abs(kappa).max() == pytest.approx(0.01233, abs=5e-5)
    # Independently, from the turning of the heading per metre.
    heading = np.unwrap(line.heading_rad(h))
    kappa_fd = np.diff(heading) / np.diff(h)
    assert np.abs(kappa_fd).max() == pytest.approx(0.01233, abs=5e-5)
    mid = 0.5 * (h[1:] + h[:-1])
    np.testing.assert_allclose(kappa_fd, line.curvature_per_m(mid), atol=1e-6)


def test_straight_line():
    straight = geometry.straight_line(1000.0)
    assert straight.length_m == pytest.approx(1000.0, abs=1e-9)
    x, y = straight.to_global(np.array([0.0, 250.0]), np.array([3.0, -2.0]))
    np.testing.assert_allclose(x, [0.0, 250.0], atol=1e-9)
    np.testing.assert_allclose(y, [3.0, -2.0], atol=1e-12)  # positive d = left = +y


def test_frenet_round_trip(rolling_highway):
    g = rolling_highway
    rng = np.random.default_rng(42)
    s = rng.uniform(0.0, g.length_m, 5000)
    d = rng.uniform(-6.0, 6.0, 5000)
    x, y, z = g.frenet_to_global(s, d)
    s_back, d_back = g.global_to_frenet(x, y)
    assert np.abs(s_back - s).max() < 1e-3
    assert np.abs(d_back - d).max() < 1e-3
    np.testing.assert_allclose(z, g.profile.elevation_m(s), atol=0)
    # d is the distance to the reference-line point at the same s, on the left for d > 0.
    x0, y0, _ = g.frenet_to_global(s, np.zeros_like(s))
    np.testing.assert_allclose(np.hypot(x - x0, y - y0), np.abs(d), atol=1e-9)
    heading = g.line.heading_rad(g.profile.horizontal_m(s))
    left = -(x - x0) * np.sin(heading) + (y - y0) * np.cos(heading)
    np.testing.assert_allclose(left, d, atol=1e-9)


def test_projection_onto_the_reference_line_is_exact(line):
    # Newton on the interpolated frame, then on the exact one: h and d to rounding.
    rng = np.random.default_rng(11)
    h, d = rng.uniform(0.0, line.length_m, 5000), rng.uniform(-12.0, 12.0, 5000)
    h_back, d_back = line.to_frenet(*line.to_global(h, d))
    assert np.abs(h_back - h).max() < 1e-9
    assert np.abs(d_back - d).max() < 1e-9


def test_frenet_s_is_3d_arc_length(rolling_highway):
    g = rolling_highway
    assert g.length_m > g.line.length_m + 2.0  # the hills add ~2.9 m of surface length
    assert g.length_m == pytest.approx(3790.535, abs=0.01)
    for ds in (1.0, 5.0):
        s = np.arange(0.0, g.length_m, ds)
        x, y, z = g.frenet_to_global(s, np.zeros_like(s))
        step = np.sqrt(np.diff(x) ** 2 + np.diff(y) ** 2 + np.diff(z) ** 2)
        np.testing.assert_allclose(step, ds, rtol=1e-3)
        # Sharper than asked: the chord of an arc of length ds and curvature k is shorter by
        # (k ds)^2 / 24 (relative); beyond that the 3-D step equals ds to ~2e-6.
        assert np.abs(step / ds - 1.0).max() < (0.01233 * ds) ** 2 / 24 + 2e-6


def test_lane_index(rolling_highway):
    assert rolling_highway.lane_offsets_m == (-4.0, 0.0, 4.0)
    assert rolling_highway.lane_width_m == 4.0
    np.testing.assert_array_equal(rolling_highway.lane_index(np.array([-4.0, 0.0, 4.0, -1.9, 2.1])), [0, 1, 2, 1, 2])
    np.testing.assert_array_equal(rolling_highway.lane_index(np.array([-6.0, -2.1, 1.9, 6.0])), [0, 0, 1, 2])
    assert int(rolling_highway.lane_index(-3.0)) == 0


def test_single_lane_geometry():
    profile = road.named("steep")
    g = network.road_geometry("single_lane", profile)
    assert g.length_m == pytest.approx(network.SINGLE_LANE_LENGTH_M, abs=1e-6)
    s = np.linspace(0.0, g.length_m, 1001)
    x, y, z = g.frenet_to_global(s, np.zeros_like(s))
    np.testing.assert_allclose(x, profile.horizontal_m(s), atol=1e-6)
    np.testing.assert_allclose(y, 0.0, atol=1e-9)
    np.testing.assert_allclose(z, profile.elevation_m(s), atol=0)
    flat = network.road_geometry("three_lane", road.named("flat"))
    assert flat.length_m == pytest.approx(flat.line.length_m, abs=1e-6)


def test_the_interpolated_plane_frame_is_within_a_tenth_of_a_millimetre(rolling_highway):
    g = rolling_highway
    rng = np.random.default_rng(7)
    s, d = rng.uniform(0.0, g.length_m, 20000), rng.uniform(-6.0, 6.0, 20000)
    x, y, _ = g.frenet_to_global(s, d)
    xi, yi, kappa = g.plane_frame(s, d)
    assert np.hypot(x - xi, y - yi).max() < 1e-4
    np.testing.assert_allclose(kappa, g.line.curvature_per_m(g.profile.horizontal_m(s)), atol=1e-5)


def test_boxes_overlap_on_hand_made_bodies():
    # A 7.5 m x 2.4 m truck, front bumper at the origin, heading +x; 4.5 m x 2.0 m cars.
    fronts = np.array([[3.0, 0.0], [-7.4, 0.0], [-8.0, 0.0], [4.4, 2.15], [4.4, 2.25], [-2.0, 2.3]])
    hits = geometry.boxes_overlap((0.0, 0.0), 0.0, 7.5, 2.4, fronts, np.zeros(6), np.full(6, 4.5), np.full(6, 2.0))
    assert hits.tolist() == [True, True, False, True, False, False]
    # A car turned by 90 degrees just touching the truck's left side from above does not overlap; lowered 0.1 m it does.
    up = geometry.boxes_overlap((0.0, 0.0), 0.0, 7.5, 2.4, np.array([[-3.0, 1.25], [-3.0, 1.15]]), np.full(2, -np.pi / 2),
                                np.full(2, 4.5), np.full(2, 2.0))
    assert up.tolist() == [False, True]


def test_body_corners_lie_behind_the_front_bumper():
    corners = geometry.body_corners((10.0, 5.0), np.pi / 2, 4.0, 2.0)  # heading +y
    np.testing.assert_allclose(corners, [[9.0, 5.0], [11.0, 5.0], [11.0, 1.0], [9.0, 1.0]], atol=1e-12)
    many = geometry.body_corners(np.zeros((3, 2)), np.zeros(3), np.full(3, 4.0), np.full(3, 2.0))
    assert many.shape == (3, 4, 2)


def test_the_chord_road_is_the_same_road_in_the_spline_parameter(rolling_highway):
    chord = geometry.ChordRoad.of(rolling_highway)
    line = rolling_highway.line
    t = np.array([0.0, 100.0, 500.0, 583.0, 1500.0, 2300.0, 3700.0])
    s = chord.road_m(t)
    # s(t) is the road distance of the line's point at parameter t: the same plane point either way.
    x, y, z = chord.frenet_to_global(t, 4.0)
    np.testing.assert_allclose(np.stack(rolling_highway.frenet_to_global(s, 4.0)), np.stack([x, y, z]), atol=1e-6)
    np.testing.assert_allclose(line.to_global(rolling_highway.profile.horizontal_m(s), 0.0), (line.spline_x(t), line.spline_y(t)), atol=1e-6)
    back_t, back_d = chord.global_to_frenet(x, y)
    np.testing.assert_allclose(back_t, t, atol=1e-6)
    np.testing.assert_allclose(back_d, 4.0, atol=1e-6)
    np.testing.assert_allclose(chord.coordinate(s), t, atol=1e-6)
    # ds/dt = |P'(t)| / cos(theta): the road metres per unit of t (METHOD 6.1: 1.381 at t = 100, 0.677 at 500 on the plane).
    plane = np.hypot(line.spline_x(t, 1), line.spline_y(t, 1))
    np.testing.assert_allclose(chord.stretch(t), plane / np.cos(rolling_highway.profile.slope_rad(s)), rtol=1e-7)
    np.testing.assert_allclose(plane[1:3], (1.381, 0.677), atol=6e-4)
    np.testing.assert_allclose(chord.stretch(t[1:-1]), (chord.road_m(t[1:-1] + 1e-3) - chord.road_m(t[1:-1] - 1e-3)) / 2e-3, rtol=1e-6)
    assert chord.length_m == line.t_end and float(chord.road_m(line.t_end)) == pytest.approx(rolling_highway.length_m, abs=1e-6)
    # The road's own coordinate: stretch 1, the identity both ways.
    assert rolling_highway.stretch(t) == 1.0 and rolling_highway.road_m(t) is t and rolling_highway.coordinate(s) is s


def test_the_references_plane_points_jump_by_the_rest_of_t_less_its_metres_at_a_table_sample(line):
    # At t = 100 a unit of t is 1.381 m of the line (METHOD 6.1): the reference's points run 0.1 m along the heading of the
    # sample at 100.0 up to the next sample, where they jump by 0.1 x 0.381 = 0.038 m onto the line, forward.
    base, step = 100.0, geometry.REFERENCE_TABLE_STEP
    stretch = float(np.hypot(line.spline_x(base, 1), line.spline_y(base, 1)))
    assert stretch == pytest.approx(1.381, abs=6e-4)
    below = np.stack(geometry.reference_points(line, base + step - 1e-9, 0.0))
    at = np.stack(geometry.reference_points(line, base + step + 1e-9, 0.0))
    heading = np.arctan2(line.spline_y(base, 1), line.spline_x(base, 1))
    np.testing.assert_allclose(below, (line.spline_x(base) + step * np.cos(heading), line.spline_y(base) + step * np.sin(heading)), atol=1e-8)
    np.testing.assert_allclose(at, (line.spline_x(base + step), line.spline_y(base + step)), atol=1e-7)
    jump = at - below
    assert float(np.hypot(*jump)) == pytest.approx(step * (stretch - 1.0), abs=2e-4)
    assert float(jump @ (np.cos(heading), np.sin(heading))) > 0.99 * float(np.hypot(*jump))  # along the heading
    # d goes along the sample's left normal; on the table samples the points are the line's own.
    left = np.stack(geometry.reference_points(line, base, 4.0)) - np.stack(geometry.reference_points(line, base, 0.0))
    np.testing.assert_allclose(left, 4.0 * np.array([-np.sin(heading), np.cos(heading)]), atol=1e-9)
