"""Quintic polynomials in time, vectorised over many candidates.

:func:`quintic` joins a start state (x, x', x'') to an end state (x, x', x'') in time ``T``.
Boundary values and ``T`` may be arrays of the same shape (one polynomial each);
:meth:`Polynomial.evaluate` samples every polynomial on a common time grid and returns arrays
of shape ``(n_polynomials, n_times)`` (or ``(n_times,)`` for scalars).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from emato_sumo.planning.types import sample_times

ArrayLike = float | np.ndarray


@lru_cache(maxsize=4)
def _derivative_factors(terms: int) -> tuple[np.ndarray, np.ndarray]:
    """(4, terms) factors and exponents: derivative ``order`` (0-3) of ``t^i`` is
    ``factor[order, i] * t^exponent[order, i]`` (``i! / (i - order)!``, zero for ``i < order``)."""
    factor = np.array([[math.perm(i, order) for i in range(terms)] for order in range(4)], dtype=float)
    exponent = np.maximum(np.arange(terms)[None, :] - np.arange(4)[:, None], 0)
    return factor, exponent


def _bases(t: np.ndarray, terms: int = 6) -> np.ndarray:
    """(4, terms, m) array: row ``i`` of block ``order`` is derivative ``order`` of ``t^i`` at times ``t``."""
    factor, exponent = _derivative_factors(terms)
    return factor[:, :, None] * np.asarray(t, dtype=float)[None, None, :] ** exponent[:, :, None]


@lru_cache(maxsize=16)
def _grid_basis(n: int, dt_s: float, terms: int) -> np.ndarray:
    """(terms, 4 n) matrix of the value and first three derivatives of ``t^i`` on the grid
    ``t_k = k dt_s`` (cached: the planners sample the same horizon every step; read-only)."""
    basis = np.concatenate(_bases(sample_times(n, dt_s), terms), axis=1)
    basis.flags.writeable = False
    return basis


@dataclass(frozen=True)
class Polynomial:
    """``x(t) = sum_i coefficients[..., i] t^i``; the leading axes index the polynomials."""

    coefficients: np.ndarray

    def evaluate(self, t_s: np.ndarray, order: int = 0) -> np.ndarray:
        """Value (order 0) or derivative (orders 1-3) at times ``t_s`` [s]."""
        if order not in (0, 1, 2, 3):
            raise ValueError("order must be 0, 1, 2 or 3")
        return self.states(t_s)[order]

    def states(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration and jerk at times ``t_s`` (one product with the
        bases of all four)."""
        t = np.atleast_1d(t_s)
        lead, terms = self.coefficients.shape[:-1], self.coefficients.shape[-1]
        values = self.coefficients.reshape(-1, terms) @ _bases(t, terms)  # (4, polynomials, times)
        return tuple(values.reshape((4, *lead, len(t))))  # type: ignore[return-value]

    def states_on_grid(self, n: int, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration and jerk at ``t_k = k dt_s``, ``k = 0 .. n-1``
        (one matrix product with a cached basis: the per-step path of the planners)."""
        values = self.coefficients @ _grid_basis(n, float(dt_s), self.coefficients.shape[-1])
        return tuple(values[..., k * n : (k + 1) * n] for k in range(4))  # type: ignore[return-value]


def quintic(x0: ArrayLike, v0: ArrayLike, a0: ArrayLike, x1: ArrayLike, v1: ArrayLike, a1: ArrayLike, duration_s: ArrayLike) -> Polynomial:
    """Quintic with ``x(0), x'(0), x''(0) = x0, v0, a0`` and ``x(T), x'(T), x''(T) = x1, v1, a1``."""
    x0, v0, a0, x1, v1, a1, T = (np.asarray(v, dtype=float) for v in (x0, v0, a0, x1, v1, a1, duration_s))
    if np.any(T <= 0):
        raise ValueError("polynomial duration must be positive")
    # Closed-form solution of the 3x3 system for c3, c4, c5.
    dx = x1 - x0 - v0 * T - 0.5 * a0 * T**2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10 * dx - 4 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15 * dx + 7 * dv * T - da * T**2) / T**4
    c5 = (6 * dx - 3 * dv * T + 0.5 * da * T**2) / T**5
    columns = (x0, v0, 0.5 * a0, c3, c4, c5)
    coefficients = np.empty(np.broadcast_shapes(*(c.shape for c in columns)) + (6,))
    for i, column in enumerate(columns):
        coefficients[..., i] = column
    return Polynomial(coefficients)
