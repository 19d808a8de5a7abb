"""Least-squares fit of the fuel polynomial and the paper's accuracy metric.

The model (the one of :class:`emato_sumo.world.vehicles.VehicleModel`) is linear in its eight
coefficients, ``f(v, a_t) = o0 + o1 v + o2 v^2 + o3 v^3 + o4 v^4 + (c0 + c1 v + c2 v^2) a_t``
[mL/s], so the fit is one linear least-squares problem over the sampled points of the
traction region.

**Accuracy** (the paper's metric): ``100 % - MAPE``, the mean absolute percentage error of
the fitted rate against the sampled rate, over the fitted points: speed above zero,
traction above zero, and a rate above idle (idle and fuel-cut points, where an engine map
or emission model returns the idle or zero rate whatever the polynomial says, are left out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

IDLE_MARGIN = 1.01  # rates within 1 % of idle count as idle (left out of fit and metric)
REGION_V_STEP_MPS = 5.0
REGION_A_STEP_MPS2 = 0.5


def design_matrix(v_mps: np.ndarray, a_traction_mps2: np.ndarray) -> np.ndarray:
    """Columns ``1, v, v^2, v^3, v^4, a_t, v a_t, v^2 a_t`` (rows = points)."""
    v, a = np.asarray(v_mps, dtype=float), np.asarray(a_traction_mps2, dtype=float)
    return np.column_stack([np.ones_like(v), v, v**2, v**3, v**4, a, v * a, v * v * a])


def fitted_points(v_mps: np.ndarray, a_traction_mps2: np.ndarray, rate_mlps: np.ndarray, idle_mlps: float) -> np.ndarray:
    """Mask of the points the fit and its accuracy use (moving, pulling, above idle)."""
    return (np.asarray(v_mps) > 0) & (np.asarray(a_traction_mps2) > 0) & (np.asarray(rate_mlps) > IDLE_MARGIN * idle_mlps)


@dataclass(frozen=True)
class FuelFit:
    """A fitted fuel polynomial with its accuracy on the points it was fitted to."""

    o: tuple[float, float, float, float, float]
    c: tuple[float, float, float]
    idle_mlps: float
    accuracy_pct: float
    points: int
    worst_regions: tuple[dict, ...]  # (speed, traction) cells with the largest mean |error|

    def rate(self, v_mps: np.ndarray, a_traction_mps2: np.ndarray) -> np.ndarray:
        """The fitted polynomial [mL/s] (no idle clamp)."""
        return design_matrix(v_mps, a_traction_mps2) @ np.array([*self.o, *self.c])


def accuracy_pct(measured: np.ndarray, predicted: np.ndarray) -> float:
    """``100 (1 - mean |predicted - measured| / measured)`` [%]."""
    measured = np.asarray(measured, dtype=float)
    return float(100.0 * (1.0 - np.mean(np.abs(np.asarray(predicted) - measured) / measured)))


def worst_regions(v_mps: np.ndarray, a_traction_mps2: np.ndarray, relative_error: np.ndarray, count: int = 3) -> tuple[dict, ...]:
    """The ``count`` cells of a 5 m/s x 0.5 m/s^2 grid with the largest mean relative error."""
    iv = np.floor(np.asarray(v_mps) / REGION_V_STEP_MPS).astype(int)
    ia = np.floor(np.asarray(a_traction_mps2) / REGION_A_STEP_MPS2).astype(int)
    cells = {}
    for key in set(zip(iv.tolist(), ia.tolist(), strict=True)):
        members = (iv == key[0]) & (ia == key[1])
        cells[key] = (float(np.mean(relative_error[members])), int(members.sum()))
    ranked = sorted(cells.items(), key=lambda item: -item[1][0])[:count]
    return tuple(
        {"v_mps": [key[0] * REGION_V_STEP_MPS, (key[0] + 1) * REGION_V_STEP_MPS],
         "a_traction_mps2": [key[1] * REGION_A_STEP_MPS2, (key[1] + 1) * REGION_A_STEP_MPS2],
         "mean_abs_error_pct": round(100.0 * error, 3), "points": n}
        for key, (error, n) in ranked
    )


def fit(v_mps: np.ndarray, a_traction_mps2: np.ndarray, rate_mlps: np.ndarray, idle_mlps: float) -> FuelFit:
    """Least-squares fit over the traction region (see :func:`fitted_points`).

    Raises ``ValueError`` when fewer points than coefficients remain, or the points do not
    determine the coefficients (e.g. a single speed).
    """
    v, a, rate = (np.asarray(x, dtype=float).ravel() for x in (v_mps, a_traction_mps2, rate_mlps))
    if not (len(v) == len(a) == len(rate)):
        raise ValueError("speed, traction and rate samples must have the same length")
    keep = fitted_points(v, a, rate, idle_mlps)
    matrix = design_matrix(v[keep], a[keep])
    if keep.sum() < matrix.shape[1] or np.linalg.matrix_rank(matrix) < matrix.shape[1]:
        raise ValueError(f"{int(keep.sum())} points above idle with v > 0 and a_t > 0 do not determine the 8 coefficients: "
                         "sample more speeds and accelerations")
    coefficients, *_ = np.linalg.lstsq(matrix, rate[keep], rcond=None)
    predicted = matrix @ coefficients
    relative = np.abs(predicted - rate[keep]) / rate[keep]
    return FuelFit(
        o=tuple(float(x) for x in coefficients[:5]), c=tuple(float(x) for x in coefficients[5:]), idle_mlps=float(idle_mlps),
        accuracy_pct=accuracy_pct(rate[keep], predicted), points=int(keep.sum()),
        worst_regions=worst_regions(v[keep], a[keep], relative),
    )
