"""Road geometry: horizontal reference lines, lane layouts and the Frenet <-> global maps.

A :class:`ReferenceLine` is a plane curve parametrised by its TRUE horizontal arc length
``h`` [m] (docs/method.md, decision 5; the reference implementation used the chord-length
spline parameter instead). A :class:`RoadGeometry` adds a slope profile and lanes: the
Frenet coordinate ``s`` [m] is the distance along the road surface of the reference line
(3-D arc length, equal to SUMO's lane position on the lane that lies on the reference
line), ``d`` [m] the lateral offset, positive to the left (a :class:`ChordRoad` is the same
road in the reference's coordinate, ``s`` the spline parameter). The point at ``(s, d)`` is

    (x, y) = P(h(s)) + d * n(h(s)),   z = z(s),   h(s) = integral_0^s cos(theta) ds,

with ``n`` the left unit normal of the reference line; the road is flat across its width.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # scipy is imported where it is used: 0.2 s that car-following runs never need
    from scipy.interpolate import CubicHermiteSpline, CubicSpline
    from scipy.spatial import cKDTree

from emato_sumo.world.road import SlopeProfile
from emato_sumo.world.uniform_table import UniformTable

# The paper's curved highway (docs/method.md section 3.4): waypoints of the 2-D cubic spline.
HIGHWAY_WAYPOINTS_X = (0.0, 350.0, 700.0, 1300.0, 1700.0, 2500.0, 2900.0)
HIGHWAY_WAYPOINTS_Y = (0.0, 500.0, 150.0, 65.0, 0.0, -500.0, 0.0)

_TABLE_STEP_M = 0.5  # arc-length table used to invert h(t) and to seed projections
_TABLE_NEWTON_ITERATIONS = 3  # projection steps on the interpolated frame before the exact one
_FRAME_TABLE_STEP_M = 0.25


@dataclass(frozen=True)
class ReferenceLine:
    """A plane curve ``P(t)`` (two cubic splines of a parameter ``t``) re-parametrised by arc length.

    Use :func:`straight_line` or :func:`spline_through` to build one.
    """

    name: str
    spline_x: CubicSpline = field(repr=False)
    spline_y: CubicSpline = field(repr=False)
    t_end: float

    @cached_property
    def _arc_table(self) -> tuple[np.ndarray, np.ndarray, CubicSpline]:
        # Arc length h(t) by 5-point Gauss-Legendre on a fine t grid, then t(h) as a spline.
        n = max(2, int(np.ceil(self.t_end / _TABLE_STEP_M)) + 1)
        t = np.linspace(0.0, self.t_end, n)
        nodes, weights = np.polynomial.legendre.leggauss(5)
        mid, half = 0.5 * (t[1:] + t[:-1]), 0.5 * np.diff(t)
        tq = mid[:, None] + half[:, None] * nodes[None, :]
        speed = np.hypot(self.spline_x(tq, 1), self.spline_y(tq, 1))
        h = np.concatenate(([0.0], np.cumsum((speed * weights).sum(axis=1) * half)))
        from scipy.interpolate import CubicSpline

        return t, h, CubicSpline(h, t)

    @property
    def length_m(self) -> float:
        """Horizontal arc length of the whole line [m]."""
        return float(self._arc_table[1][-1])

    def _t(self, h_m: np.ndarray | float) -> np.ndarray:
        h = np.asarray(h_m, dtype=float)
        if h.size and (h.min() < -1e-6 or h.max() > self.length_m + 1e-6):
            raise ValueError(f"reference line {self.name!r} spans h in [0, {self.length_m:.3f}] m; asked for [{h.min():.3f}, {h.max():.3f}]")
        return self._arc_table[2](h)

    def point(self, h_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Plane coordinates ``(x, y)`` [m] at arc length ``h_m`` [m]."""
        t = self._t(h_m)
        return self.spline_x(t), self.spline_y(t)

    def heading_rad(self, h_m: np.ndarray | float) -> np.ndarray:
        """Direction of travel [rad, counter-clockwise from +x] at arc length ``h_m``."""
        t = self._t(h_m)
        return np.arctan2(self.spline_y(t, 1), self.spline_x(t, 1))

    def frame(self, h_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Point ``(x, y)`` [m], unit tangent ``(tx, ty)`` and signed curvature [1/m, positive
        turning left] at arc length ``h_m`` [m], from one evaluation of the parameter."""
        t = self._t(h_m)
        dx, dy = self.spline_x(t, 1), self.spline_y(t, 1)
        ddx, ddy = self.spline_x(t, 2), self.spline_y(t, 2)
        norm = np.hypot(dx, dy)
        return self.spline_x(t), self.spline_y(t), dx / norm, dy / norm, (dx * ddy - dy * ddx) / norm**3

    def curvature_per_m(self, h_m: np.ndarray | float) -> np.ndarray:
        """Signed curvature [1/m] (positive turning left) at arc length ``h_m``."""
        return self.frame(h_m)[4]

    def to_global(self, h_m: np.ndarray | float, d_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)`` [m] of the point at arc length ``h_m`` and left offset ``d_m``."""
        px, py, tx, ty, _ = self.frame(h_m)
        return px - d_m * ty, py + d_m * tx

    @cached_property
    def _frame_table(self) -> UniformTable:
        n = max(2, int(np.ceil(self.length_m / _FRAME_TABLE_STEP_M)) + 1)
        h = np.linspace(0.0, self.length_m, n)
        return UniformTable(h[1] - h[0], np.stack(self.frame(h)))  # rows: x, y, tx, ty, curvature

    def frame_interpolated(self, h_m: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`frame` linearly interpolated from a table every ``_FRAME_TABLE_STEP_M``:
        about ten times faster on many points; positions within ``step^2 kappa / 8`` (0.1 mm
        on the paper's highway), the unit tangent renormalised."""
        x, y, tx, ty, kappa = self._frame_table(h_m)
        norm = np.hypot(tx, ty)
        return x, y, tx / norm, ty / norm, kappa

    @cached_property
    def _seed_tree(self) -> tuple[cKDTree, np.ndarray]:
        h = np.linspace(0.0, self.length_m, max(2, int(np.ceil(self.length_m / _TABLE_STEP_M)) + 1))
        x, y = self.point(h)
        from scipy.spatial import cKDTree

        return cKDTree(np.column_stack([x, y])), h

    def to_frenet(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Project plane points onto the line: ``(h, d)`` [m] of the closest point.

        Seeds from the nearest table point, then Newton steps on ``(q - P(h)) . T(h) = 0``:
        on the interpolated frame (:meth:`frame_interpolated`, a third of the cost), which
        bring ``h`` within its 0.1 mm, then one on the exact frame, which squares that error;
        ``d`` is the offset from that last frame (off by ``d (kappa dh)^2 / 2`` for its ``dh``,
        1e-12 m on the paper's highway). Valid for points closer to the line than its
        smallest radius of curvature.
        """
        x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
        tree, table_h = self._seed_tree
        _, index = tree.query(np.column_stack([x.ravel(), y.ravel()]))
        h = table_h[index].reshape(x.shape)
        for frame in (self.frame_interpolated,) * _TABLE_NEWTON_ITERATIONS + (self.frame,):
            px, py, tx, ty, kappa = frame(h)
            along = (x - px) * tx + (y - py) * ty
            across = -(x - px) * ty + (y - py) * tx
            h = np.clip(h + along / (1.0 - kappa * across), 0.0, self.length_m)
        return h, across


def straight_line(length_m: float, name: str = "straight") -> ReferenceLine:
    """The x axis from 0 to ``length_m`` [m]."""
    t = np.array([0.0, length_m])
    from scipy.interpolate import CubicSpline

    return ReferenceLine(name, CubicSpline(t, t), CubicSpline(t, np.zeros(2)), float(length_m))


def spline_through(x_m: tuple[float, ...], y_m: tuple[float, ...], name: str) -> ReferenceLine:
    """Natural cubic splines ``x(t)``, ``y(t)`` through waypoints, ``t`` = cumulative chord length."""
    x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    t = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
    from scipy.interpolate import CubicSpline

    return ReferenceLine(name, CubicSpline(t, x, bc_type="natural"), CubicSpline(t, y, bc_type="natural"), float(t[-1]))


def paper_highway_line(repeats: int = 1) -> ReferenceLine:
    """The curved reference line of the paper's Frenet study (docs/method.md section 3.4);
    with ``repeats`` > 1 its waypoints laid end to end that many times (each copy shifted by
    the last waypoint's ``x``; the curve returns to ``y = 0`` there), one natural spline
    through all of them: the longer highway of the traffic stream."""
    x, y = list(HIGHWAY_WAYPOINTS_X), list(HIGHWAY_WAYPOINTS_Y)
    for copy in range(1, repeats):
        x += [copy * HIGHWAY_WAYPOINTS_X[-1] + value for value in HIGHWAY_WAYPOINTS_X[1:]]
        y += list(HIGHWAY_WAYPOINTS_Y[1:])
    return spline_through(tuple(x), tuple(y), name="paper_highway" if repeats == 1 else f"paper_highway_x{repeats}")


@dataclass(frozen=True)
class RoadGeometry:
    """A road: reference line, slope profile and lanes (lane ``i`` centred at ``lane_offsets_m[i]``).

    Lanes are numbered from the right as in SUMO; the reference line is ``d = 0``.
    """

    name: str
    line: ReferenceLine
    profile: SlopeProfile
    lane_offsets_m: tuple[float, ...]
    lane_width_m: float

    @cached_property
    def length_m(self) -> float:
        """Length of the road along the reference line's surface (3-D arc length) [m]."""
        return float(self.profile.distance_at_horizontal_m(self.line.length_m))

    def frenet_to_global(self, s_m: np.ndarray | float, d_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, z)`` [m] of the road point at Frenet ``(s, d)`` [m]."""
        h = np.minimum(self.profile.horizontal_m(s_m), self.line.length_m)
        x, y = self.line.to_global(h, d_m)
        return x, y, self.profile.elevation_m(s_m)

    def reference_frame(self, s_m: np.ndarray) -> tuple[np.ndarray, ...]:
        """Point ``(x, y)`` [m], unit tangent ``(tx, ty)`` and curvature [1/m] of the reference
        line at Frenet ``s_m``, from the interpolated frame (:meth:`ReferenceLine.frame_interpolated`)."""
        return self.line.frame_interpolated(self.profile.horizontal_m(s_m))

    def plane_frame(self, s_m: np.ndarray, d_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plane point ``(x, y)`` [m] at Frenet ``(s, d)`` and the reference line's curvature
        there [1/m], from the interpolated frame (the candidate planner's hot path; within
        0.1 mm of :meth:`frenet_to_global` on the paper's highway; past the line's end, where
        rounding may put ``h``, the table holds its end values)."""
        return offset_point(self.reference_frame(s_m), d_m)

    def global_to_frenet(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Frenet ``(s, d)`` [m] of plane point ``(x, y)`` (its elevation is implied by ``s``)."""
        h, d = self.line.to_frenet(x_m, y_m)
        return self.profile.distance_at_horizontal_m(h), d

    def lane_index(self, d_m: np.ndarray | float) -> np.ndarray:
        """Index of the lane whose centre is closest to lateral offset ``d_m``."""
        offsets = np.asarray(self.lane_offsets_m)
        return np.abs(np.asarray(d_m, dtype=float)[..., None] - offsets).argmin(axis=-1)

    # The Frenet coordinate ``s`` of this road is the road distance itself; :class:`ChordRoad`
    # overrides these three with the reference's coordinate.

    def stretch(self, s: np.ndarray | float) -> float:
        """Road distance [m] per unit of the Frenet ``s`` at ``s``: 1 here."""
        return 1.0

    def road_m(self, s: np.ndarray | float) -> np.ndarray | float:
        """Road distance [m] at Frenet ``s``: ``s`` itself here."""
        return s

    def coordinate(self, s_m: np.ndarray | float) -> np.ndarray | float:
        """Frenet ``s`` at road distance ``s_m`` [m] (the inverse of :meth:`road_m`): ``s_m`` here."""
        return s_m


@dataclass(frozen=True)
class ChordRoad(RoadGeometry):
    """A road whose Frenet ``s`` is its reference line's spline parameter ``t`` (the cumulative
    chord length of the waypoints), the reference implementation's coordinate (docs/method.md
    decision 5; ``reference.chord_coordinate``); ``d`` stays the lateral offset [m].

    The same road as the :class:`RoadGeometry` it is made from (:meth:`of`): every point, frame
    and projection is that road's, at the road distance ``s(t)`` of the parameter, so only the
    coordinate differs. ``s(t) = s_road(h(t))`` with the arc length ``h(t)`` the line tabulates
    and ``ds/dt = |P'(t)| / cos(theta)`` (:meth:`stretch`; ``dh/dt`` on a flat road), both as
    a cubic Hermite spline through the table, and its inverse likewise.
    """

    @classmethod
    def of(cls, road: RoadGeometry) -> ChordRoad:
        """``road`` in the chord-length coordinate."""
        return cls(road.name, road.line, road.profile, road.lane_offsets_m, road.lane_width_m)

    @cached_property
    def _maps(self) -> tuple[CubicHermiteSpline, CubicHermiteSpline]:
        from scipy.interpolate import CubicHermiteSpline

        t, h, _ = self.line._arc_table
        s = self.profile.distance_at_horizontal_m(h)
        s_per_t = np.hypot(self.line.spline_x(t, 1), self.line.spline_y(t, 1)) / np.cos(self.profile.slope_rad(s))
        return CubicHermiteSpline(t, s, s_per_t), CubicHermiteSpline(s, t, 1.0 / s_per_t)

    @cached_property
    def length_m(self) -> float:
        """The road's end in units of ``t``: the line's last parameter."""
        return float(self.line.t_end)

    def stretch(self, s: np.ndarray | float) -> np.ndarray:
        """Road distance [m] per unit of ``t`` at ``t = s`` (0.605 to 1.417 on the paper's highway)."""
        return self._maps[0](np.clip(s, 0.0, self.length_m), 1)

    def road_m(self, s: np.ndarray | float) -> np.ndarray:
        """Road distance [m] at parameter ``t = s`` (clipped to the road)."""
        return self._maps[0](np.clip(s, 0.0, self.length_m))

    def coordinate(self, s_m: np.ndarray | float) -> np.ndarray:
        """Parameter ``t`` at road distance ``s_m`` [m] (clipped to the road)."""
        inverse = self._maps[1]
        return inverse(np.clip(s_m, 0.0, inverse.x[-1]))

    def frenet_to_global(self, s_m: np.ndarray | float, d_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, z)`` [m] of the road point at ``(t, d)``."""
        return super().frenet_to_global(self.road_m(s_m), d_m)

    def reference_frame(self, s_m: np.ndarray) -> tuple[np.ndarray, ...]:
        """The reference line's point, unit tangent and curvature at ``t`` (see
        :meth:`RoadGeometry.reference_frame`; :meth:`plane_frame` offsets it)."""
        return super().reference_frame(self.road_m(s_m))

    def global_to_frenet(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(t, d)`` of plane point ``(x, y)``."""
        s, d = super().global_to_frenet(x_m, y_m)
        return self.coordinate(s), d


REFERENCE_TABLE_STEP = 0.1  # the reference's table of its line: every 0.1 of the spline parameter t


def reference_points(line: ReferenceLine, t: np.ndarray | float, d: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The reference implementation's plane points at ``(t, d)`` (docs/method.md section 3.4,
    decision 26): the point of its table sample below ``t`` (every :data:`REFERENCE_TABLE_STEP`
    of the spline parameter), the rest of ``t`` in METRES along that sample's heading and
    ``d`` [m] along its left normal. Where a unit of ``t`` is ``sigma`` metres of the line the
    points jump by ``|1 - sigma|`` times the table step at every table sample (up to 0.042 m
    on the paper's highway, ``sigma`` 0.605 to 1.417), so their differences are not the motion's."""
    t = np.asarray(t, dtype=float)
    base = np.floor(t / REFERENCE_TABLE_STEP) * REFERENCE_TABLE_STEP
    heading = np.arctan2(line.spline_y(base, 1), line.spline_x(base, 1))
    along = t - base
    return (line.spline_x(base) + along * np.cos(heading) - d * np.sin(heading),
            line.spline_y(base) + along * np.sin(heading) + d * np.cos(heading))


def offset_point(frame: tuple[np.ndarray, ...], d_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane point ``(x, y)`` [m] at lateral offset ``d_m`` [m] from the reference-line points of
    ``frame`` (:meth:`RoadGeometry.reference_frame`) and the line's curvature there [1/m]."""
    px, py, tx, ty, kappa = frame
    return px - d_m * ty, py + d_m * tx, kappa


def body_centre(x_m: np.ndarray | float, y_m: np.ndarray | float, heading_rad: np.ndarray | float,
                length_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of vehicle bodies from their front-bumper points ``(x, y)`` [m], heading [rad] and length [m]."""
    half = 0.5 * np.asarray(length_m, dtype=float)
    return np.asarray(x_m) - half * np.cos(heading_rad), np.asarray(y_m) - half * np.sin(heading_rad)


def body_corners(front: np.ndarray, heading: np.ndarray | float, length: np.ndarray | float, width: np.ndarray | float) -> np.ndarray:
    """Corners [m] of vehicle bodies: each the rectangle behind its front-bumper point
    ``front`` (``(x, y)``, shape (..., 2)) along its heading [rad, counter-clockwise from +x],
    ``length`` [m] long and ``width`` [m] wide; shape (..., 4, 2): front left, front right,
    rear right, rear left."""
    front, heading = np.asarray(front, dtype=float), np.asarray(heading, dtype=float)
    length, width = np.asarray(length, dtype=float), np.asarray(width, dtype=float)
    along = np.stack([np.cos(heading), np.sin(heading)], axis=-1) * (0.5 * length)[..., None]
    across = np.stack([-np.sin(heading), np.cos(heading)], axis=-1) * (0.5 * width)[..., None]
    centre = front - along
    return np.stack([centre + along + across, centre + along - across, centre - along - across, centre - along + across], axis=-2)


def boxes_overlap(front_a: tuple[float, float], heading_a: float, length_a: float, width_a: float,
                  front_b: np.ndarray, heading_b: np.ndarray, length_b: np.ndarray, width_b: np.ndarray) -> np.ndarray:
    """Whether vehicle body A overlaps each body B (separating-axis test on oriented rectangles,
    the bodies of :func:`body_corners`); ``front_b`` has shape (k, 2), the other B arguments
    shape (k,)."""
    front_b = np.atleast_2d(np.asarray(front_b, dtype=float))
    k = len(front_b)
    a = np.broadcast_to(body_corners(front_a, heading_a, length_a, width_a), (k, 4, 2))
    b = body_corners(front_b, heading_b, length_b, width_b)
    overlap = np.ones(k, dtype=bool)
    for box in (a, b):
        for edge in (box[:, 1] - box[:, 0], box[:, 3] - box[:, 0]):
            axis = edge / np.linalg.norm(edge, axis=-1, keepdims=True)
            pa, pb = np.einsum("kcd,kd->kc", a, axis), np.einsum("kcd,kd->kc", b, axis)
            overlap &= (pa.max(axis=1) > pb.min(axis=1)) & (pb.max(axis=1) > pa.min(axis=1))
    return overlap
