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


def test_states_are_the_derivatives_for_any_number_of_leading_axes() -> None:
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 5.0, 51)
    for ends in (rng.uniform(50, 150), rng.uniform(50, 150, 7), rng.uniform(50, 150, (2, 3))):
        poly = quintic(0.0, 20.0, 0.5, ends, 18.0, -0.2, 5.0)
        states = poly.states(t)
        for order, state in enumerate(states):
            reference = np.array([np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c, order))
                                  for c in poly.coefficients.reshape(-1, 6)]).reshape(np.shape(ends) + t.shape)
            np.testing.assert_allclose(state, reference, rtol=0, atol=1e-10)
            np.testing.assert_array_equal(poly.evaluate(t, order), state)
        np.testing.assert_allclose(np.stack(poly.states_on_grid(51, 0.1)), np.stack(states), rtol=0, atol=1e-10)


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
