"""Quintic polynomials: boundary conditions, vectorisation, derivatives."""

import numpy as np
import pytest

from emato_sumo.planning.polynomials import quintic


def test_quintic_meets_all_six_boundary_conditions() -> None:
    poly = quintic(10.0, 15.0, 0.5, 120.0, 19.0, -0.3, 5.0)
    start = [poly.evaluate(0.0, k)[0] for k in range(3)]
    end = [poly.evaluate(5.0, k)[0] for k in range(3)]
    np.testing.assert_allclose(start, [10.0, 15.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(end, [120.0, 19.0, -0.3], atol=1e-9)


def test_quintic_is_vectorised_over_candidates() -> None:
    durations = np.array([4.0, 5.0, 6.0])
    ends = np.array([80.0, 100.0, 120.0])
    poly = quintic(0.0, 20.0, 0.0, ends, 20.0, 0.0, durations)
    t = np.linspace(0, 6, 61)
    s, v, a, j = poly.states(t)
    assert s.shape == (3, 61) and j.shape == (3, 61)
    for i, T in enumerate(durations):
        np.testing.assert_allclose(poly.evaluate(np.array([T]), 0)[i], ends[i], atol=1e-9)
    # Derivatives agree with finite differences of the position.
    np.testing.assert_allclose(np.gradient(s[1], t)[5:-5], v[1][5:-5], atol=1e-2)


def test_constant_speed_quintic_is_linear() -> None:
    poly = quintic(0.0, 20.0, 0.0, 150.0, 20.0, 0.0, 7.5)
    t = np.linspace(0, 7.5, 76)
    s, v, a, j = poly.states(t)
    np.testing.assert_allclose(s, 20.0 * t, atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    np.testing.assert_allclose(j, 0.0, atol=1e-12)


def test_bad_duration_and_order_are_errors() -> None:
    with pytest.raises(ValueError, match="positive"):
        quintic(0, 0, 0, 1, 0, 0, 0.0)
    with pytest.raises(ValueError, match="order"):
        quintic(0, 0, 0, 1, 0, 0, 1.0).evaluate(np.array([0.5]), 4)
