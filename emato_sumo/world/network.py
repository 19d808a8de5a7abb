"""SUMO networks with elevation, built with netconvert from plain XML, and read back.

Three roads (docs/method.md, decision 5): ``single_lane``, a straight one-lane road of
``SINGLE_LANE_LENGTH_M`` for car following, ``three_lane``, the paper's curved highway
(three 4 m lanes, the middle lane on the reference line), and ``three_lane_long``, the same
highway's curve laid end to end ``LONG_HIGHWAY_REPEATS`` times (about 7.6 km), for the traffic
stream (``traffic.inflow``). A road's 3-D shape samples it every
``SHAPE_SPACING_M`` or closer. Each highway is ONE edge; the single-lane road is a chain of
edges of about ``EDGE_LENGTH_M[road]`` (1 km) joined without internal lanes, because SUMO
looks a vehicle's position up by walking its lane's shape points from the lane's start, so
on one 25 km edge its step grows with the distance driven (2.6x from the first to the last
tenth of the HWFET window, issue 28). The first
edge is ``EDGE_ID``, the next ones ``road.<start in m>``: the names netconvert gives a split
edge. Along a chain the road distance ``s`` is the vehicle's lane position plus the start
of its edge (:class:`EdgeChain`), which equals the slope profile's ``s`` to a few parts per
million (SUMO measures the polyline, whose chords are slightly shorter than the curve;
2.4 cm over the 3.8 km highway). Netconvert runs with ``--precision 4`` and grade smoothing
off. The header netconvert writes is normalised (no timestamp, relative input names), so a
rebuild reproduces the committed files byte for byte.

Planners read the slope ahead from a built network with :func:`lane_slope_profile` (the
3-D shape of the lane and of the lanes it continues on), not from the profile formula, so
any SUMO network with elevation works.
"""

from __future__ import annotations

import bisect
import hashlib
import itertools
import logging
import math
import re
import subprocess
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from xml.sax import SAXException
from xml.sax.saxutils import quoteattr

import numpy as np

from emato_sumo.core.io import cache_dir, scratch_dir, write_text_atomic
from emato_sumo.world import road
from emato_sumo.world.geometry import RoadGeometry, paper_highway_line, straight_line

log = logging.getLogger(__name__)

ROAD_NAMES = ("single_lane", "three_lane", "three_lane_long")
LONG_HIGHWAY_REPEATS = 2  # copies of the paper's curve in three_lane_long
SINGLE_LANE_LENGTH_M = 25_000.0
LANE_WIDTH_M = 4.0
SHAPE_SPACING_M = 5.0
SPEED_LIMIT_MPS = 40.0  # above every drive cycle's peak (EUDC 33.3 m/s); egos are speed-mode 0
EDGE_ID = "road"  # the road's first edge
EDGE_LENGTH_M = {"single_lane": 1_000.0, "three_lane": math.inf, "three_lane_long": math.inf}
"""The longest edge of each road [m] (a road longer than that is a chain of edges)."""
NETWORK_DIR = Path(__file__).resolve().parent / "data" / "networks"  # the project's networks/ links here

_LANE_OFFSETS_M = {"single_lane": (0.0,), "three_lane": (-LANE_WIDTH_M, 0.0, LANE_WIDTH_M),
                   "three_lane_long": (-LANE_WIDTH_M, 0.0, LANE_WIDTH_M)}


def road_geometry(road_name: str, profile: road.SlopeProfile) -> RoadGeometry:
    """The geometry of road ``road_name`` (``ROAD_NAMES``) with slope ``profile``."""
    if road_name == "single_lane":
        line = straight_line(float(profile.horizontal_m(road_length_m(road_name, profile))))
    elif road_name == "three_lane":
        line = paper_highway_line()
    elif road_name == "three_lane_long":
        line = paper_highway_line(LONG_HIGHWAY_REPEATS)
    else:
        raise ValueError(f"unknown road {road_name!r}: allowed {', '.join(ROAD_NAMES)}")
    return RoadGeometry(road_name, line, profile, _LANE_OFFSETS_M[road_name], LANE_WIDTH_M)


def road_length_m(road_name: str, profile: road.SlopeProfile) -> float:
    """Length [m] of road ``road_name`` with slope ``profile`` along its reference line's surface:
    ``road_geometry(road_name, profile).length_m``, computed for the straight single-lane road
    without building its geometry (whose splines need scipy, which validation does without)."""
    if road_name == "single_lane":
        return min(SINGLE_LANE_LENGTH_M, profile.length_m)
    return road_geometry(road_name, profile).length_m


def network_path(road_name: str, profile_name: str, directory: Path = NETWORK_DIR) -> Path:
    """Path of the standard network ``<road_name>_<profile>.net.xml`` in ``directory``."""
    return Path(directory) / f"{road_name}_{profile_name}.net.xml"


def reference_lane_id(road_name: str) -> str:
    """SUMO id of the lane of road ``road_name`` that lies on the reference line (``d = 0``)."""
    return f"{EDGE_ID}_{_LANE_OFFSETS_M[road_name].index(0.0)}"


def _shape_samples(geometry: RoadGeometry, spacing_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Road distance ``s`` [m] of the shape points (every ``spacing_m`` or closer) and their ``x, y, z`` [m]."""
    length = geometry.length_m
    s = np.linspace(0.0, length, int(np.ceil(length / spacing_m)) + 1)
    return (s, *geometry.frenet_to_global(s, np.zeros_like(s)))


def _edge_bounds(points: int, length_m: float, edge_length_m: float) -> list[int]:
    """Indices of the shape points where the edges of a road of ``points`` points start and end:
    as many edges as ``edge_length_m`` needs, as equal in length as the points allow."""
    edges = max(1, math.ceil(length_m / edge_length_m - 1e-9))
    return [round(i * (points - 1) / edges) for i in range(edges + 1)]


def _plain_xml(geometry: RoadGeometry, spacing_m: float, edge_length_m: float) -> tuple[str, str]:
    s, x, y, z = _shape_samples(geometry, spacing_m)
    bounds = _edge_bounds(len(s), geometry.length_m, edge_length_m)
    starts_m = s[bounds]
    node_ids = ["start"] + [f"at{start:.0f}" for start in starts_m[1:-1]] + ["end"]
    node_types = [' type="dead_end"'] + [""] * (len(bounds) - 2) + [' type="dead_end"']  # the road's ends; priority between edges
    node_lines = [f'    <node id="{node}" x="{x[i]:.4f}" y="{y[i]:.4f}" z="{z[i]:.4f}"{node_type}/>\n'
                  for node, i, node_type in zip(node_ids, bounds, node_types, strict=True)]
    edge_lines = []
    for k, (first, last) in enumerate(itertools.pairwise(bounds)):
        shape = " ".join(f"{a:.4f},{b:.4f},{c:.4f}" for a, b, c in zip(x[first:last + 1], y[first:last + 1], z[first:last + 1]))
        edge_id = EDGE_ID if k == 0 else f"{EDGE_ID}.{starts_m[k]:.0f}"
        edge_lines.append(
            f'    <edge id="{edge_id}" from="{node_ids[k]}" to="{node_ids[k + 1]}" numLanes="{len(geometry.lane_offsets_m)}" '
            f'width="{geometry.lane_width_m:g}" speed="{SPEED_LIMIT_MPS:g}" spreadType="center" '
            f"shape={quoteattr(shape)}/>\n"
        )
    return "<nodes>\n" + "".join(node_lines) + "</nodes>\n", "<edges>\n" + "".join(edge_lines) + "</edges>\n"


def netconvert_binary() -> str:
    """Path of the netconvert executable shipped with the ``eclipse-sumo`` package."""
    import sumolib

    return sumolib.checkBinary("netconvert")


_GENERATED_ON = re.compile(r"<!-- generated on \S+ by ")


def build_network(geometry: RoadGeometry, out_path: Path, spacing_m: float = SHAPE_SPACING_M,
                  edge_length_m: float | None = None) -> Path:
    """Write the SUMO network of ``geometry`` to ``out_path`` (atomically) and return it:
    edges of at most ``edge_length_m`` [m] (default: the road's own, :data:`EDGE_LENGTH_M`;
    ``math.inf``: one edge) with shape points every ``spacing_m`` [m] or closer."""
    if not 0 < spacing_m <= SHAPE_SPACING_M:
        raise ValueError(f"shape spacing must be in (0, {SHAPE_SPACING_M:g}] m, got {spacing_m:g}")
    edge_length_m = EDGE_LENGTH_M[geometry.name] if edge_length_m is None else edge_length_m
    if not edge_length_m >= spacing_m:
        raise ValueError(f"edges must be at least one shape spacing ({spacing_m:g} m) long, got {edge_length_m:g} m")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    nodes, edges = _plain_xml(geometry, spacing_m, edge_length_m)
    with scratch_dir("netconvert") as work:
        work_dir = Path(work)
        (work_dir / "road.nod.xml").write_text(nodes)
        (work_dir / "road.edg.xml").write_text(edges)
        command = [
            netconvert_binary(),
            "--node-files", "road.nod.xml",
            "--edge-files", "road.edg.xml",
            "--output-file", out_path.name,
            "--precision", "4",
            "--geometry.max-grade.fix", "false",
            "--offset.disable-normalization", "true",
            "--no-turnarounds", "true",
            "--no-internal-links", "true",
        ]
        result = subprocess.run(command, cwd=work_dir, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"netconvert failed for {out_path.name}:\n{result.stderr.strip()}")
        text = (work_dir / out_path.name).read_text()
        text = _GENERATED_ON.sub("<!-- generated by ", text, count=1)
        write_text_atomic(text, out_path)
    log.info("wrote %s", out_path)
    return out_path


def cached_network(road_name: str, profile: road.SlopeProfile) -> Path:
    """The network of road ``road_name`` with a user profile, built once into the cache folder
    (``$EMATO_CACHE``, default ``~/.cache/emato_sumo``), keyed by the profile's samples."""
    grid = np.arange(0.0, profile.length_m, 1.0)
    layout = f"{road_name}:{EDGE_LENGTH_M[road_name]:g}"  # a network of another layout is not reused
    key = hashlib.sha256(np.round(profile.slope_rad(grid), 12).tobytes() + layout.encode()).hexdigest()[:16]
    path = cache_dir("networks") / f"{road_name}_{profile.name}_{key}.net.xml"
    return path if path.is_file() else build_network(road_geometry(road_name, profile), path)


def build_standard_networks(directory: Path = NETWORK_DIR) -> list[Path]:
    """Build ``<road_name>_<profile>.net.xml`` for every road and named profile."""
    return [
        build_network(road_geometry(road_name, road.named(name)), network_path(road_name, name, directory))
        for road_name in ROAD_NAMES
        for name in road.PROFILE_NAMES
    ]


@dataclass(frozen=True)
class EdgeChain:
    """The edges of a road in driving order and where each starts along the road: the sum of
    the lane lengths before it [m] (SUMO's own lengths, so a vehicle's lane position plus its
    edge's start runs on without a jump from one edge to the next)."""

    edge_ids: tuple[str, ...]
    starts_m: tuple[float, ...]
    length_m: float

    @cached_property
    def _start_of(self) -> dict[str, float]:
        return dict(zip(self.edge_ids, self.starts_m, strict=True))

    def start_m(self, edge_id: str) -> float:
        """Where edge ``edge_id`` starts along the road [m]."""
        return self._start_of[edge_id]

    def locate(self, s_m: float) -> tuple[int, float]:
        """The index of the edge that road distance ``s_m`` [m] lies on and the lane position
        there [m] (beyond the road's end: on the last edge, past its end)."""
        index = max(0, bisect.bisect_right(self.starts_m, s_m) - 1)
        return index, s_m - self.starts_m[index]


@lru_cache(maxsize=16)
def _lane_chain(net_path: Path, lane_id: str, mtime_ns: int) -> tuple[tuple[str, ...], tuple[float, ...], tuple[np.ndarray, ...]]:
    """Lane ``lane_id`` and the lanes of the same index it runs on (each edge's only successor,
    up to a dead end): their edge ids, SUMO lengths [m] and 3-D shapes."""
    import sumolib

    try:
        net = sumolib.net.readNet(str(net_path), withInternal=False)
        lane = net.getLane(lane_id)
    except (SAXException, LookupError, AttributeError, UnicodeDecodeError) as exc:  # what sumolib raises on other files
        raise ValueError(f"{net_path}: not a SUMO network with a lane {lane_id} ({type(exc).__name__}: {exc})") from None
    index, edge = lane.getIndex(), lane.getEdge()
    edge_ids, lengths, shapes = [], [], []
    while True:
        lane = edge.getLanes()[index]
        edge_ids.append(edge.getID())
        lengths.append(float(lane.getLength()))
        shapes.append(np.asarray(lane.getShape3D(), dtype=float))
        successors = list(edge.getOutgoing().items())
        if len(successors) != 1 or successors[0][0].getID() in edge_ids or len(successors[0][0].getLanes()) <= index:
            break
        following, connections = successors[0]
        if any(c.getViaLaneID() for c in connections):
            raise ValueError(f"{net_path}: edges {edge.getID()} and {following.getID()} meet through an internal lane, which "
                             "moves the lane position off the road distance: build the network with --no-internal-links")
        edge = following
    return tuple(edge_ids), tuple(lengths), tuple(shapes)


def _checked_path(net_path: str | Path) -> Path:
    path = Path(net_path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"SUMO network {path} not found")
    return path


def road_edges(net_path: str | Path, lane_id: str) -> EdgeChain:
    """The chain of edges that lane ``lane_id`` starts (see :func:`lane_slope_profile`), with
    where each edge starts along that lane."""
    path = _checked_path(net_path)
    edge_ids, lengths, _ = _lane_chain(path, lane_id, path.stat().st_mtime_ns)
    starts = np.concatenate(([0.0], np.cumsum(lengths)))
    return EdgeChain(edge_ids, tuple(starts[:-1].tolist()), float(starts[-1]))


def lane_slope_profile(net_path: str | Path, lane_id: str) -> road.TabulatedProfile:
    """Slope along a lane of a built network and the lanes it runs on (its edge's only
    successor, edge after edge, up to a dead end), by position along them [m]: the 3-D arc
    length of the lane shapes, one after the other.

    Each shape segment's slope ``asin(dz/dl)`` is assigned to its midpoint and interpolated
    linearly between midpoints (extrapolated linearly to both ends); elevations are the
    shape's own.
    """
    path = _checked_path(net_path)
    _, _, shapes = _lane_chain(path, lane_id, path.stat().st_mtime_ns)
    if any(shape.shape[1] < 3 for shape in shapes):
        raise ValueError(f"{net_path}: lane {lane_id} or a lane it runs on has no elevation (2-D shape)")
    segments = [np.diff(shape, axis=0) for shape in shapes]
    positions, end = [], 0.0  # of each lane's shape points, from the first lane's start
    for seg in segments:
        positions.append(end + np.concatenate(([0.0], np.cumsum(np.linalg.norm(seg, axis=1)))))
        end = float(positions[-1][-1])
    seg = np.concatenate(segments)
    theta = np.arcsin(seg[:, 2] / np.linalg.norm(seg, axis=1))
    midpoints = np.concatenate([0.5 * (position[1:] + position[:-1]) for position in positions])
    if len(theta) > 1:
        first = theta[0] - (theta[1] - theta[0]) * midpoints[0] / (midpoints[1] - midpoints[0])
        last = theta[-1] + (theta[-1] - theta[-2]) * (end - midpoints[-1]) / (midpoints[-1] - midpoints[-2])
    else:
        first = last = theta[0]
    return road.TabulatedProfile(
        name=f"{Path(net_path).name}:{lane_id}",
        length_m=end,
        start_elevation_m=float(shapes[0][0, 2]),
        s_table_m=np.concatenate(([0.0], midpoints, [end])),
        theta_table_rad=np.concatenate(([first], theta, [last])),
    )
