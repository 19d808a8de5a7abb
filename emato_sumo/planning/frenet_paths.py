"""The expressions of the Frenet candidates, written once over two array backends.

A candidate's path along the road (heading, curvature, path speed and acceleration, length,
fuel rate), its tests (jerk, curvature, vehicle bounds, clearance to each vehicle) and its
costs are the functions here. Each takes an array backend ``ops`` and evaluates either
:data:`NUMPY`, on batches of candidates (arrays of shape (..., samples), samples on the last
axis), or :data:`emato_sumo.planning.frenet_compiled.CASADI`, on one candidate's CasADi ``SX``
row vectors (1, samples), from which that module generates the compiled evaluation. The
numpy evaluation is the one without a C compiler and the compiled one's test oracle
(docs/method.md section 6.4 for the model; :mod:`emato_sumo.planning.frenet` for its use).

Index with ``x[:, k]`` (one value per candidate), ``x[:, :1]`` (one column, to broadcast
along the samples) and ``x[:, 1:]``: both backends read them alike; everything else that
differs between numpy and CasADi goes through ``ops``.
"""

from __future__ import annotations

from functools import reduce
from typing import Any

import numpy as np

from emato_sumo.planning.settings import FrenetSettings
from emato_sumo.world.vehicles import VehicleModel, fmax, math_module

# How much closer than now a vehicle inside the safety radius may come: steering away turns the
# body, and its centre (behind the front bumper the plan controls) first swings a few mm the other way.
CLOSER_TOLERANCE_M = 0.05
FOOTPRINT_REACH_FACTOR = 1.2  # the footprint test looks at pairs closer than this times their reach


class _NumpyOps:
    """Numpy on arrays of shape (..., samples)."""

    sqrt, hypot, arctan2, abs, minimum = np.sqrt, np.hypot, np.arctan2, np.abs, np.minimum  # ufuncs: not bound as methods

    @staticmethod
    def round(x: Any) -> Any:
        return np.round(x)

    @staticmethod
    def all(*tests: Any) -> Any:
        return reduce(np.logical_and, tests)

    @staticmethod
    def amin(x: Any) -> Any:
        return x.min(axis=-1)

    @staticmethod
    def amax(x: Any) -> Any:
        return x.max(axis=-1)

    @staticmethod
    def asum(x: Any) -> Any:
        return x.sum(axis=-1)

    @staticmethod
    def cumsum(x: Any) -> Any:
        return np.cumsum(x, axis=-1)

    @staticmethod
    def first(x: Any) -> Any:
        return x[..., 0]

    @staticmethod
    def zero_column(x: Any) -> Any:
        return np.zeros(x.shape[:-1] + (1,))

    @staticmethod
    def join(*parts: Any) -> Any:
        return np.concatenate(parts, axis=-1)


NUMPY = _NumpyOps()


def cumulative_trapezoid(ops: Any, rate: Any, dt_s: float) -> Any:
    """Integral from 0 of ``rate`` sampled every ``dt_s`` along the samples (trapezoidal rule)."""
    steps = 0.5 * (rate[:, 1:] + rate[:, :-1]) * dt_s
    return ops.join(ops.zero_column(rate), ops.cumsum(steps))


def gradient(ops: Any, f: Any, dt_s: float) -> Any:
    """Time derivative of ``f`` sampled every ``dt_s``: central differences inside,
    second-order one-sided ones at the ends (``np.gradient(f, dt_s, axis=-1, edge_order=2)``)."""
    start = (-1.5 / dt_s) * f[:, :1] + (2.0 / dt_s) * f[:, 1:2] + (-0.5 / dt_s) * f[:, 2:3]
    end = (0.5 / dt_s) * f[:, -3:-2] + (-2.0 / dt_s) * f[:, -2:-1] + (1.5 / dt_s) * f[:, -1:]
    return ops.join(start, (f[:, 2:] - f[:, :-2]) / (2.0 * dt_s), end)


def plane_heading_curvature(ops: Any, x: Any, y: Any) -> tuple[Any, Any]:
    """Heading [rad] and curvature [1/m] of plane polylines (rows), by forward differences."""
    dx, dy = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1]
    heading = ops.arctan2(dy, dx)
    turn = heading[:, 1:] - heading[:, :-1]
    turn = turn - (2.0 * np.pi) * ops.round(turn / (2.0 * np.pi))  # wrapped to [-pi, pi]
    curvature = turn / fmax(ops.hypot(dx, dy)[:, :-1], 1e-9)
    return ops.join(heading, heading[:, -1:]), ops.join(curvature, curvature[:, -1:], curvature[:, -1:])


def path_speed(slope_rad: Any, reference_curvature_per_m: Any, s_dot: Any, d: Any, d_dot: Any) -> Any:
    """Path speed [m/s] of Frenet motion ``(s', d, d')`` where the road has slope ``theta`` and
    its reference line curvature ``kappa``: ``sqrt((c s')^2 + d'^2)``,
    ``c^2 = cos^2(theta) (1 - kappa d)^2 + sin^2(theta)`` (floats, arrays, CasADi)."""
    lib = math_module(slope_rad, reference_curvature_per_m, s_dot, d, d_dot)
    c2 = (lib.cos(slope_rad) * (1.0 - reference_curvature_per_m * d)) ** 2 + lib.sin(slope_rad) ** 2
    return lib.sqrt(c2 * s_dot**2 + d_dot**2)


def road_path(ops: Any, s: tuple[Any, ...], d: tuple[Any, ...], x: Any, y: Any, kappa: Any, theta: Any, vehicle: VehicleModel,
              dt_s: float) -> dict[str, Any]:
    """The physical path of candidates with Frenet states ``s``, ``d`` (value and three
    derivatives each) whose front bumpers pass the plane points ``x, y`` [m], where the
    reference line's curvature is ``kappa`` [1/m] and the slope ``theta`` [rad]: ``heading``
    [rad], ``curvature`` [1/m], path speed ``v`` [m/s], its time derivative ``a`` [m/s^2],
    path length ``l`` [m] from the start and the executed fuel ``rate`` [mL/s]."""
    heading, curvature = plane_heading_curvature(ops, x, y)
    v = path_speed(theta, kappa, s[1], d[0], d[1])
    a = gradient(ops, v, dt_s)
    return {"heading": heading, "curvature": curvature, "v": v, "a": a, "l": cumulative_trapezoid(ops, v, dt_s),
            "rate": vehicle.executed_fuel_rate(v, a, theta)}


def motion_tests(ops: Any, jerk2: Any, s_dot_min_mps: Any, settings: FrenetSettings, vehicle: VehicleModel,
                 margin: float = 0.0) -> dict[str, Any]:
    """The tests of a candidate's motion alone, from its squared jerks (s and d jerk squared
    and summed, samples on the last axis [m^2/s^6]) and its smallest ``s'`` [m/s]: ``jerk`` (the
    largest within twice the vehicle's squared bound), ``jerk_sum`` (their sum below
    ``jerk_sum_limit``, when set) and ``forward`` (``s' >= 0``), each relaxed by the relative
    ``margin`` (the pre-test's, :meth:`~emato_sumo.planning.frenet.GridQuintics.motion_plausible`)."""
    tests = {"jerk": ops.amax(jerk2) <= 2.0 * vehicle.limits.jerk_max_mps3**2 * (1.0 + margin)}
    if settings.jerk_sum_limit is not None:
        tests["jerk_sum"] = ops.asum(jerk2) < settings.jerk_sum_limit * (1.0 + margin)
    tests["forward"] = s_dot_min_mps >= -margin
    return tests


def path_tests(ops: Any, s: tuple[Any, ...], d: tuple[Any, ...], path: dict[str, Any], settings: FrenetSettings,
               vehicle: VehicleModel, circle_only: bool) -> dict[str, Any]:
    """The tests of candidates without the traffic: ``jerk``, ``jerk_sum`` (see
    :func:`motion_tests`), ``curvature`` (``|kappa_path| <= max_curvature_per_m``) and
    ``bounds`` (``s' >= 0``, and unless ``circle_only`` path speed and acceleration within the
    vehicle's bounds); ``path`` is :func:`road_path`'s."""
    limits = vehicle.limits
    tests = motion_tests(ops, s[3] ** 2 + d[3] ** 2, ops.amin(s[1]), settings, vehicle)
    forward = tests.pop("forward")
    tests["curvature"] = ops.amax(ops.abs(path["curvature"])) <= settings.max_curvature_per_m
    v, a = path["v"], path["a"]
    tests["bounds"] = forward if circle_only else ops.all(
        forward, ops.amin(v) >= limits.v_mps[0], ops.amax(v) <= limits.v_mps[1], ops.amin(a) >= limits.a_mps2[0],
        ops.amax(a) <= limits.a_mps2[1])
    return tests


def path_costs(ops: Any, s: tuple[Any, ...], d: tuple[Any, ...], rate: Any, settings: FrenetSettings, dt_s: float,
               every_sample: bool) -> dict[str, Any]:
    """The QF-V, QF-M and QF-E costs of candidates with fuel ``rate`` [mL/s]: the speed cost
    ``r_v`` (the summed squares of ``s' - v_d``), the jerk cost ``r_jerk`` (the summed squared
    jerks of ``s`` and ``d``) and ``r_fe``, the fuel per metre of ``s`` [mL/m]: the rate at the
    start of each step times ``dt_s`` or, with ``every_sample`` (the reference's ``cumsum``),
    the rate of every sample, the last included. QF-M is ``0.001 r_jerk + r_v + 100 r_fe``."""
    r_v = ops.asum((s[1] - settings.v_desired_mps) ** 2)
    r_jerk = ops.asum(s[3] ** 2 + d[3] ** 2)
    fuel = ops.asum((rate if every_sample else rate[:, :-1]) * dt_s)
    r_fe = fuel / fmax(s[0][:, -1] - s[0][:, 0], 1e-9)
    return {"QF-V": r_v, "QF-M": 1e-3 * r_jerk + r_v + 100.0 * r_fe, "QF-E": r_fe}


def pair_margin(ops: Any, dx: Any, dy: Any, safety_radius_m: float, circle_only: bool) -> tuple[Any, Any]:
    """Collision margin [m] of pairs of ego and vehicle centres ``dx, dy`` [m] apart (samples on
    the last axis, sample 0 the present) and their closest approach [m]: the smallest centre
    distance minus the safety radius, or, for a vehicle already closer than that now (unless
    ``circle_only``), minus its present distance less ``CLOSER_TOLERANCE_M``."""
    present = ops.hypot(ops.first(dx), ops.first(dy))
    closest = ops.sqrt(ops.amin(dx * dx + dy * dy))
    required = safety_radius_m if circle_only else ops.minimum(safety_radius_m, present - CLOSER_TOLERANCE_M)
    return closest - required, closest


def pair_near(ops: Any, closest_m: Any, length_sum_m: Any, width_sum_m: Any) -> Any:
    """Whether pairs whose centres come ``closest_m`` near may touch, the footprint test's pairs:
    the plane distance is at least the Frenet separation shrunk by at most ``1 - kappa |d|``
    on this road, so pairs farther than ``FOOTPRINT_REACH_FACTOR`` times their reach cannot."""
    return closest_m < FOOTPRINT_REACH_FACTOR * ops.hypot(length_sum_m, width_sum_m)


def pair_overlap(ops: Any, s: Any, d: Any, s_other: Any, d_other: Any, ego_length_m: float, length_sum_m: Any,
                 width_sum_m: Any) -> Any:
    """Whether the ego's body (front bumper at Frenet ``s, d``) and another's (centred at
    ``s_other, d_other``) overlap at some sample, laterally (``|d - d_other|`` below the half
    widths summed, ``width_sum_m``) and along the road (the centres closer than the half lengths
    and the bumper gap summed, ``length_sum_m``)."""
    lateral = ops.abs(d - d_other) < width_sum_m
    along = ops.abs(s - 0.5 * ego_length_m - s_other) < length_sum_m
    return ops.amax(ops.all(lateral, along))
