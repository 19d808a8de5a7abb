"""Linear interpolation in tables on a uniform grid, by index arithmetic.

``np.interp`` finds every query point's interval by a binary search, which on the long
tables of a road (200 001 points for 50 km every 0.25 m) costs about 80 ns per point; on a
uniform grid the interval is ``floor(x / step)``. The road's profile integrals and the
reference line's frame are such tables, evaluated at thousands of points per planning step
by the Frenet candidate planner.
"""

from __future__ import annotations

import numpy as np


class UniformTable:
    """Rows of values tabulated at ``x = 0, step, ..., (n - 1) step`` [units of x], linearly
    interpolated between the samples and held at the end values outside ``[0, (n - 1) step]``
    (the result of ``np.interp`` on the same samples, to rounding)."""

    def __init__(self, step: float, values: np.ndarray):
        values = np.asarray(values, dtype=float)
        samples = values.shape[-1] if values.ndim else 0
        if samples < 2 or not step > 0.0:
            raise ValueError(f"a uniform table needs at least 2 samples and a positive step; got {samples} samples, step {step!r}")
        self.step = float(step)
        self._values = values
        self._rises = np.diff(values, axis=-1)  # change over each interval

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        """The rows at ``x`` (finite: a NaN has no interval, an ``IndexError``): shape
        ``rows + x.shape`` (``x.shape`` for a one-row table)."""
        intervals = self._rises.shape[-1]
        position = np.clip(np.asarray(x, dtype=float) / self.step, 0.0, intervals)
        index = np.minimum(position.astype(np.intp), intervals - 1)
        position -= index  # the weight of the interval's upper end
        result = self._rises.take(index, axis=-1)
        result *= position
        result += self._values.take(index, axis=-1)
        return result
