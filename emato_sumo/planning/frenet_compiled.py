"""The Frenet candidates' evaluation compiled to C, generated from :mod:`~emato_sumo.planning.frenet_paths`.

The expressions of a candidate's path, tests and costs and of its clearance to the traffic
are evaluated once on one candidate's CasADi ``SX`` row vectors (the backend :data:`CASADI`),
mapped over ``CHUNK`` candidates and compiled into a cached library by
:func:`~emato_sumo.planning.solver.compiled.compiled_functions` (the NLPs' cache, keyed by
the functions' serialisation; the same compile notice). Two functions:

* **paths**: from the Frenet states ``s``, ``d`` (value and three derivatives) and the road
  under the front bumper (plane point, reference-line curvature, slope: the road's table
  look-ups, made in numpy by :func:`~emato_sumo.planning.frenet.road_lookups`) the path
  (heading, curvature, path speed and acceleration, length, fuel rate), the tests without
  traffic and the three costs;
* **clearance**: the collision margin and the footprint test against up to ``VEHICLES``
  vehicles; more vehicles take several calls (margins combined by their minimum, footprints
  by "all pass"), fewer are padded with copies of the first (which change neither).

The numpy evaluation (:func:`~emato_sumo.planning.frenet.evaluate_paths`,
:func:`~emato_sumo.planning.frenet.check`, :func:`~emato_sumo.planning.frenet.score`) is the
same expressions on arrays; it runs where no library can be compiled, and the tests hold the
two equal to 1e-12. Both run on numpy buffers (:class:`~emato_sumo.planning.solver.buffered.BoundFunction`):
the Python cost of a planning call is a few copies and one call per ``CHUNK`` candidates.
"""

from __future__ import annotations

import math
from functools import lru_cache, reduce
from typing import Any

import casadi as ca
import numpy as np

from emato_sumo.planning.frenet_paths import pair_margin, pair_near, pair_overlap, path_costs, path_tests, road_path
from emato_sumo.planning.settings import FrenetSettings
from emato_sumo.planning.solver.buffered import BoundFunction
from emato_sumo.planning.solver.compiled import compiled_functions
from emato_sumo.planning.types import Horizon
from emato_sumo.world.geometry import body_centre
from emato_sumo.world.vehicles import VehicleModel

CHUNK = 32  # candidates per call
VEHICLES = 16  # traffic vehicles per clearance call
PATH_OUTPUTS = ("heading", "curvature", "v", "a", "l", "rate")  # road_path's, one value per sample
COSTS = ("QF-V", "QF-M", "QF-E")
STATE_INPUTS = 8  # s, s', s'', s''', d, d', d'', d'''
ROAD_INPUTS = ("x", "y", "kappa", "theta")  # the road under the front bumper


class _CasadiOps:
    """The :mod:`~emato_sumo.planning.frenet_paths` backend on one candidate's CasADi ``SX`` row
    vectors (1, samples); tests are 0 or 1."""

    @staticmethod
    def sqrt(x: Any) -> Any:
        return ca.sqrt(x)

    @staticmethod
    def hypot(x: Any, y: Any) -> Any:
        return ca.hypot(x, y)

    @staticmethod
    def arctan2(y: Any, x: Any) -> Any:
        return ca.atan2(y, x)

    @staticmethod
    def abs(x: Any) -> Any:
        return ca.fabs(x)

    @staticmethod
    def minimum(x: Any, y: Any) -> Any:
        return ca.fmin(x, y)

    @staticmethod
    def round(x: Any) -> Any:
        return ca.floor(x + 0.5)  # numpy's rounds halves to even: only a turn of exactly pi differs

    @staticmethod
    def all(*tests: Any) -> Any:
        return reduce(ca.logic_and, tests)

    @staticmethod
    def amin(x: Any) -> Any:
        return ca.mmin(x)

    @staticmethod
    def amax(x: Any) -> Any:
        return ca.mmax(x)

    @staticmethod
    def asum(x: Any) -> Any:
        return ca.sum2(x)

    @staticmethod
    def cumsum(x: Any) -> Any:
        return ca.cumsum(x, 1)

    @staticmethod
    def first(x: Any) -> Any:
        return x[0]

    @staticmethod
    def zero_column(x: Any) -> Any:
        return ca.SX.zeros(1, 1)

    @staticmethod
    def join(*parts: Any) -> Any:
        return ca.horzcat(*parts)


CASADI = _CasadiOps()


def test_names(settings: FrenetSettings) -> tuple[str, ...]:
    """The tests :func:`~emato_sumo.planning.frenet_paths.path_tests` makes, in its order."""
    return ("jerk",) + (("jerk_sum",) if settings.jerk_sum_limit is not None else ()) + ("curvature", "bounds")


def paths_function(vehicle: VehicleModel, settings: FrenetSettings, horizon: Horizon, circle_only: bool,
                   every_sample: bool) -> ca.Function:
    """One candidate's path, tests and costs (the module doc), from the expressions of frenet_paths."""
    n = horizon.n
    states = [ca.SX.sym(name, 1, n) for name in ("s", "s1", "s2", "s3", "d", "d1", "d2", "d3")]
    road = [ca.SX.sym(name, 1, n) for name in ROAD_INPUTS]
    s, d = tuple(states[:4]), tuple(states[4:])
    path = road_path(CASADI, s, d, *road, vehicle, horizon.dt_s)
    tests = path_tests(CASADI, s, d, path, settings, vehicle, circle_only)
    costs = path_costs(CASADI, s, d, path["rate"], settings, horizon.dt_s, every_sample)
    outputs = [path[name] for name in PATH_OUTPUTS] + [tests[name] for name in test_names(settings)] + [costs[name] for name in COSTS]
    return ca.Function("frenet_paths", states + road, [ca.densify(out) for out in outputs])


def clearance_function(vehicle: VehicleModel, settings: FrenetSettings, horizon: Horizon, circle_only: bool) -> ca.Function:
    """One candidate's collision margin and footprint test against ``VEHICLES`` vehicles: inputs
    the front bumper's ``x, y, heading, s, d`` (1, samples), the vehicles' centres ``x, y, s, d``
    (samples, vehicles: column ``v`` is vehicle ``v``) and their summed half lengths (gap
    included) and half widths (vehicles, 1)."""
    n, length = horizon.n, vehicle.sumo.length_m
    x, y, heading, s, d = (ca.SX.sym(name, 1, n) for name in ("x", "y", "heading", "s", "d"))
    tx, ty, ts, td = (ca.SX.sym(name, n, VEHICLES) for name in ("tx", "ty", "ts", "td"))
    length_sum, width_sum = ca.SX.sym("length_sum", VEHICLES), ca.SX.sym("width_sum", VEHICLES)
    cx, cy = body_centre(x, y, heading, length)
    margins, touching = [], []
    for v in range(VEHICLES):
        margin, closest = pair_margin(CASADI, cx - tx[:, v].T, cy - ty[:, v].T, settings.safety_radius_m, circle_only)
        margins.append(margin)
        if not circle_only:
            near = pair_near(CASADI, closest, length_sum[v], width_sum[v])
            touching.append(ca.logic_and(near, pair_overlap(CASADI, s, d, ts[:, v].T, td[:, v].T, length, length_sum[v], width_sum[v])))
    footprint = ca.logic_not(reduce(ca.logic_or, touching)) if touching else ca.SX(1.0)
    return ca.Function("frenet_clearance", [x, y, heading, s, d, tx, ty, ts, td, length_sum, width_sum],
                       [ca.densify(reduce(ca.fmin, margins)), ca.densify(footprint)])


class CompiledCandidates:
    """The compiled evaluation of one planner configuration, on numpy buffers for up to
    ``capacity`` candidates (grown on demand)."""

    def __init__(self, paths: ca.Function, clearance: ca.Function, settings: FrenetSettings, horizon: Horizon,
                 vehicle: VehicleModel):
        self.paths, self.clearance, self.settings, self.horizon, self.vehicle = paths, clearance, settings, horizon, vehicle
        self.tests = test_names(settings)
        n = horizon.n
        self.traffic = np.zeros((4, VEHICLES, n))  # centres x, y, s, d; (vehicles, samples) each
        self.sums = np.zeros((2, VEHICLES))  # half lengths and gap, half widths
        self.capacity = 0
        self._reserve(8 * CHUNK)

    def _reserve(self, rows: int) -> None:
        """Buffers and bound functions for at least ``rows`` candidates."""
        if rows <= self.capacity:
            return
        chunks = math.ceil(rows / CHUNK)
        self.capacity, n = chunks * CHUNK, self.horizon.n
        self.inputs = np.zeros((STATE_INPUTS + len(ROAD_INPUTS), self.capacity, n))
        self.outputs = np.zeros((len(PATH_OUTPUTS), self.capacity, n))
        self.scalars = np.zeros((len(self.tests) + len(COSTS) + 2, self.capacity))  # tests, costs, margin, footprint
        self._paths, self._clearance = [], []
        shared = {5 + i: array.reshape(-1) for i, array in enumerate(self.traffic)}
        shared.update({9: self.sums[0], 10: self.sums[1]})
        for k in range(chunks):
            rows_k = slice(k * CHUNK, (k + 1) * CHUNK)
            columns = [block.reshape(-1) for block in self.inputs[:, rows_k]]
            results = [block.reshape(-1) for block in self.outputs[:, rows_k]] + list(self.scalars[:-2, rows_k])
            self._paths.append(BoundFunction(self.paths, dict(enumerate(columns)), dict(enumerate(results))))
            x, y, heading, s, d = columns[8], columns[9], results[0], columns[0], columns[4]
            self._clearance.append(BoundFunction(self.clearance, {0: x, 1: y, 2: heading, 3: s, 4: d, **shared},
                                                 {0: self.scalars[-2, rows_k], 1: self.scalars[-1, rows_k]}))

    def evaluate(self, s_states: np.ndarray, d_states: np.ndarray, road: tuple[np.ndarray, ...], traffic: Any) -> dict[str, Any]:
        """The path, tests, costs and clearance of candidates with Frenet states ``s_states``,
        ``d_states`` (4, candidates, samples) over ``road`` (:data:`ROAD_INPUTS`, each
        (candidates, samples)) against ``traffic`` (a :class:`~emato_sumo.planning.frenet.TrafficForecast`
        on the same samples): ``path`` (:data:`PATH_OUTPUTS`), ``checks`` (bool, as
        :func:`~emato_sumo.planning.frenet.check` names them), ``costs`` and ``clearance_m``."""
        rows = s_states.shape[1]
        self._reserve(rows)
        self.inputs[:4, :rows] = s_states
        self.inputs[4:8, :rows] = d_states
        for i, values in enumerate(road):
            self.inputs[STATE_INPUTS + i, :rows] = values
        calls = math.ceil(rows / CHUNK)
        for k in range(calls):
            self._paths[k]()
        margin, footprint = self._traffic_tests(traffic, rows, calls)
        path = dict(zip(PATH_OUTPUTS, self.outputs[:, :rows].copy(), strict=True))
        scalars = self.scalars[:, :rows]
        checks = {name: scalars[i] > 0.5 for i, name in enumerate(self.tests)}
        checks["collision"] = margin >= -1e-9
        checks["footprint"] = footprint
        costs = {name: scalars[len(self.tests) + i].copy() for i, name in enumerate(COSTS)}
        return {"path": path, "checks": checks, "costs": costs, "clearance_m": margin}

    def _traffic_tests(self, traffic: Any, rows: int, calls: int) -> tuple[np.ndarray, np.ndarray]:
        """The margins [m] and footprint tests of the first ``rows`` candidates against ``traffic``."""
        if traffic.size == 0:
            return np.full(rows, np.inf), np.ones(rows, dtype=bool)
        settings, vehicle = self.settings, self.vehicle
        length_sum = 0.5 * (vehicle.sumo.length_m + traffic.length_m) + settings.min_gap_m
        width_sum = 0.5 * (vehicle.sumo.width_m + traffic.width_m)
        margin, footprint = np.full(rows, np.inf), np.ones(rows, dtype=bool)
        for start in range(0, traffic.size, VEHICLES):
            part = slice(start, start + VEHICLES)
            for buffer, values in zip(self.traffic, (traffic.x_m, traffic.y_m, traffic.s_m, traffic.d_m), strict=True):
                buffer[:] = values[start]  # padding: copies of the part's first vehicle
                buffer[: len(values[part])] = values[part]
            for buffer, values in zip(self.sums, (length_sum, width_sum), strict=True):
                buffer[:] = values[start]
                buffer[: len(values[part])] = values[part]
            for k in range(calls):
                self._clearance[k]()
            np.minimum(margin, self.scalars[-2, :rows], out=margin)
            footprint &= self.scalars[-1, :rows] > 0.5
        return margin, footprint


@lru_cache(maxsize=16)
def compiled_candidates(vehicle: VehicleModel, settings: FrenetSettings, horizon: Horizon, circle_only: bool,
                        every_sample: bool) -> CompiledCandidates | None:
    """The compiled evaluation of a planner configuration (one per process: every ego of a run
    shares it), or ``None`` when it cannot be compiled (the planner then evaluates in numpy)."""
    functions = [paths_function(vehicle, settings, horizon, circle_only, every_sample).map(CHUNK),
                 clearance_function(vehicle, settings, horizon, circle_only).map("frenet_clearance", "serial", CHUNK,
                                                                                  list(range(5, 11)), [])]
    loaded = compiled_functions(functions, f"the Frenet candidates for {vehicle.name}, N = {horizon.n}")
    if loaded is functions:
        return None
    return CompiledCandidates(*loaded, settings, horizon, vehicle)
