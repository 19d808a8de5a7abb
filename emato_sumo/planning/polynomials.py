"""Quintic polynomials in time, vectorised over many candidates.

:func:`quintic` joins a start state (x, x', x'') to an end state (x, x', x'') in time ``T``.
Boundary values and ``T`` may be arrays of the same shape (one polynomial each);
:meth:`Polynomial.evaluate` samples every polynomial on a common time grid and returns arrays
of shape ``(n_polynomials, n_times)`` (or ``(n_times,)`` for scalars).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ArrayLike = float | np.ndarray


def _coefficient_rows(c: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """Derivative ``order`` (0-3) of sum_i c_i t^i for coefficient rows ``c`` (..., 6) at times ``t``."""
    powers = np.arange(c.shape[-1])
    factor = np.ones_like(powers, dtype=float)
    for k in range(order):
        factor = factor * np.maximum(powers - k, 0)
    exponent = np.maximum(powers - order, 0)
    basis = factor[:, None] * np.asarray(t, dtype=float)[None, :] ** exponent[:, None]  # (6, m)
    return c @ basis


@dataclass(frozen=True)
class Polynomial:
    """``x(t) = sum_i coefficients[..., i] t^i``; the leading axes index the polynomials."""

    coefficients: np.ndarray

    def evaluate(self, t_s: np.ndarray, order: int = 0) -> np.ndarray:
        """Value (order 0) or derivative (orders 1-3) at times ``t_s`` [s]."""
        if order not in (0, 1, 2, 3):
            raise ValueError("order must be 0, 1, 2 or 3")
        return _coefficient_rows(self.coefficients, np.atleast_1d(t_s), order)

    def states(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration and jerk at times ``t_s``."""
        return tuple(self.evaluate(t_s, k) for k in range(4))  # type: ignore[return-value]


def quintic(x0: ArrayLike, v0: ArrayLike, a0: ArrayLike, x1: ArrayLike, v1: ArrayLike, a1: ArrayLike, duration_s: ArrayLike) -> Polynomial:
    """Quintic with ``x(0), x'(0), x''(0) = x0, v0, a0`` and ``x(T), x'(T), x''(T) = x1, v1, a1``."""
    x0, v0, a0, x1, v1, a1, T = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x0, v0, a0, x1, v1, a1, duration_s)))
    if np.any(T <= 0):
        raise ValueError("polynomial duration must be positive")
    # Closed-form solution of the 3x3 system for c3, c4, c5.
    dx = x1 - x0 - v0 * T - 0.5 * a0 * T**2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10 * dx - 4 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15 * dx + 7 * dv * T - da * T**2) / T**4
    c5 = (6 * dx - 3 * dv * T + 0.5 * da * T**2) / T**5
    return Polynomial(np.stack([x0, v0, 0.5 * a0, c3, c4, c5], axis=-1))
