"""SUMO networks with elevation, built with netconvert from plain XML, and read back.

Two roads (docs/method.md, decision 5): ``single_lane``, a straight one-lane road of
``SINGLE_LANE_LENGTH_M`` for car following, and ``three_lane``, the paper's curved highway
(three 4 m lanes, the middle lane on the reference line). Each road is ONE edge whose 3-D
shape samples the road every ``SHAPE_SPACING_M`` or closer, so SUMO's lane position on the
reference lane equals the road distance ``s`` of the slope profile (to a few parts per
million: SUMO measures the polyline, whose chords are slightly shorter than the curve;
2.4 cm over the 3.8 km highway). Netconvert runs with
``--precision 4`` and grade smoothing off. The header netconvert writes is normalised (no
timestamp, relative input names), so a rebuild reproduces the committed files byte for byte.

Planners read the slope ahead from a built network with :func:`lane_slope_profile` (the
lane's 3-D shape), not from the profile formula, so any SUMO network with elevation works.
"""

from __future__ import annotations

import hashlib
import logging
import re
import subprocess
from functools import lru_cache
from pathlib import Path
from xml.sax import SAXException
from xml.sax.saxutils import quoteattr

import numpy as np

from emato_sumo.core.io import cache_dir, scratch_dir, write_text_atomic
from emato_sumo.world import road
from emato_sumo.world.geometry import RoadGeometry, paper_highway_line, straight_line

log = logging.getLogger(__name__)

ROAD_NAMES = ("single_lane", "three_lane")
SINGLE_LANE_LENGTH_M = 25_000.0
LANE_WIDTH_M = 4.0
SHAPE_SPACING_M = 5.0
SPEED_LIMIT_MPS = 40.0  # above every drive cycle's peak (EUDC 33.3 m/s); egos are speed-mode 0
EDGE_ID = "road"
NETWORK_DIR = Path(__file__).resolve().parent / "data" / "networks"  # the project's networks/ links here

_LANE_OFFSETS_M = {"single_lane": (0.0,), "three_lane": (-LANE_WIDTH_M, 0.0, LANE_WIDTH_M)}


def road_geometry(road_name: str, profile: road.SlopeProfile) -> RoadGeometry:
    """The geometry of road ``road_name`` (``ROAD_NAMES``) with slope ``profile``."""
    if road_name == "single_lane":
        line = straight_line(float(profile.horizontal_m(road_length_m(road_name, profile))))
    elif road_name == "three_lane":
        line = paper_highway_line()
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


def _shape_samples(geometry: RoadGeometry, spacing_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    length = geometry.length_m
    s = np.linspace(0.0, length, int(np.ceil(length / spacing_m)) + 1)
    return geometry.frenet_to_global(s, np.zeros_like(s))


def _plain_xml(geometry: RoadGeometry, spacing_m: float) -> tuple[str, str]:
    x, y, z = _shape_samples(geometry, spacing_m)
    shape = " ".join(f"{a:.4f},{b:.4f},{c:.4f}" for a, b, c in zip(x, y, z))
    nodes = (
        "<nodes>\n"
        f'    <node id="start" x="{x[0]:.4f}" y="{y[0]:.4f}" z="{z[0]:.4f}" type="dead_end"/>\n'
        f'    <node id="end" x="{x[-1]:.4f}" y="{y[-1]:.4f}" z="{z[-1]:.4f}" type="dead_end"/>\n'
        "</nodes>\n"
    )
    edges = (
        "<edges>\n"
        f'    <edge id="{EDGE_ID}" from="start" to="end" numLanes="{len(geometry.lane_offsets_m)}" '
        f'width="{geometry.lane_width_m:g}" speed="{SPEED_LIMIT_MPS:g}" spreadType="center" '
        f"shape={quoteattr(shape)}/>\n"
        "</edges>\n"
    )
    return nodes, edges


def netconvert_binary() -> str:
    """Path of the netconvert executable shipped with the ``eclipse-sumo`` package."""
    import sumolib

    return sumolib.checkBinary("netconvert")


_GENERATED_ON = re.compile(r"<!-- generated on \S+ by ")


def build_network(geometry: RoadGeometry, out_path: Path, spacing_m: float = SHAPE_SPACING_M) -> Path:
    """Write the SUMO network of ``geometry`` to ``out_path`` (atomically) and return it."""
    if not 0 < spacing_m <= SHAPE_SPACING_M:
        raise ValueError(f"shape spacing must be in (0, {SHAPE_SPACING_M:g}] m, got {spacing_m:g}")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    nodes, edges = _plain_xml(geometry, spacing_m)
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
    key = hashlib.sha256(np.round(profile.slope_rad(grid), 12).tobytes() + road_name.encode()).hexdigest()[:16]
    path = cache_dir("networks") / f"{road_name}_{profile.name}_{key}.net.xml"
    return path if path.is_file() else build_network(road_geometry(road_name, profile), path)


def build_standard_networks(directory: Path = NETWORK_DIR) -> list[Path]:
    """Build ``<road_name>_<profile>.net.xml`` for every road and named profile."""
    return [
        build_network(road_geometry(road_name, road.named(name)), network_path(road_name, name, directory))
        for road_name in ROAD_NAMES
        for name in road.PROFILE_NAMES
    ]


@lru_cache(maxsize=16)
def _lane_shape(net_path: Path, lane_id: str, mtime_ns: int) -> np.ndarray:
    import sumolib

    try:
        net = sumolib.net.readNet(str(net_path), withInternal=False)
        shape = net.getLane(lane_id).getShape3D()
    except (SAXException, LookupError, AttributeError, UnicodeDecodeError) as exc:  # what sumolib raises on other files
        raise ValueError(f"{net_path}: not a SUMO network with a lane {lane_id} ({type(exc).__name__}: {exc})") from None
    return np.asarray(shape, dtype=float)


def lane_slope_profile(net_path: str | Path, lane_id: str) -> road.TabulatedProfile:
    """Slope along a lane of a built network, by lane position (3-D arc length) [m].

    Each shape segment's slope ``asin(dz/dl)`` is assigned to its midpoint and interpolated
    linearly between midpoints (extrapolated linearly to both lane ends); elevations are
    the shape's own.
    """
    path = Path(net_path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"SUMO network {path} not found")
    shape = _lane_shape(path, lane_id, path.stat().st_mtime_ns)
    if shape.shape[1] < 3:
        raise ValueError(f"{net_path}: lane {lane_id} has no elevation (2-D shape)")
    seg = np.diff(shape, axis=0)
    length = np.linalg.norm(seg, axis=1)
    position = np.concatenate(([0.0], np.cumsum(length)))
    theta = np.arcsin(seg[:, 2] / length)
    midpoints = 0.5 * (position[1:] + position[:-1])
    if len(theta) > 1:
        first = theta[0] - (theta[1] - theta[0]) * midpoints[0] / (midpoints[1] - midpoints[0])
        last = theta[-1] + (theta[-1] - theta[-2]) * (position[-1] - midpoints[-1]) / (midpoints[-1] - midpoints[-2])
    else:
        first = last = theta[0]
    return road.TabulatedProfile(
        name=f"{Path(net_path).name}:{lane_id}",
        length_m=float(position[-1]),
        start_elevation_m=float(shape[0, 2]),
        s_table_m=np.concatenate(([0.0], midpoints, [position[-1]])),
        theta_table_rad=np.concatenate(([first], theta, [last])),
    )
