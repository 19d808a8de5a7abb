"""Uniform-grid tables: the same values as np.interp, found without a search."""

import numpy as np
import pytest

from emato_sumo.world.uniform_table import UniformTable


def test_one_row_matches_np_interp_inside_at_the_samples_and_beyond_the_ends() -> None:
    rng = np.random.default_rng(3)
    grid = np.linspace(0.0, 50.0, 201)  # step 0.25
    values = np.cumsum(rng.normal(size=grid.size))
    table = UniformTable(grid[1] - grid[0], values)
    x = np.concatenate([rng.uniform(-5.0, 55.0, 5000), grid, [0.0, 50.0, -1e-12, 50.0 + 1e-12]])
    np.testing.assert_allclose(table(x), np.interp(x, grid, values), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(table(grid[:-1]), values[:-1])  # the samples exactly (the last as a + (b - a), to rounding)


def test_rows_are_interpolated_together_and_keep_the_query_shape() -> None:
    grid = np.linspace(0.0, 10.0, 11)
    rows = np.stack([grid**2, np.sin(grid), -grid])
    table = UniformTable(1.0, rows)
    x = np.array([[0.5, 9.99], [3.25, 12.0]])
    got = table(x)
    assert got.shape == (3, 2, 2)
    for row, values in zip(got, rows, strict=True):
        np.testing.assert_allclose(row, np.interp(x, grid, values), rtol=0, atol=1e-13)
    assert float(UniformTable(1.0, grid**2)(2.5)) == pytest.approx(6.5)  # a scalar in, a scalar out


def test_bad_tables_are_errors() -> None:
    with pytest.raises(ValueError, match="at least 2 samples"):
        UniformTable(1.0, np.array([1.0]))
    with pytest.raises(ValueError, match="got 0 samples"):
        UniformTable(1.0, 3.0)
    with pytest.raises(ValueError, match="positive step"):
        UniformTable(0.0, np.array([1.0, 2.0]))
