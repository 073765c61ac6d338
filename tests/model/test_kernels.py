"""The compiled ``N(v)`` of model.kernels and its slope against scipy's PCHIP, an independent evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

import optivelo as ov
from optivelo.model.kernels import load_compiler, max_power, max_power_slope, power_table
from optivelo.model.rider import PowerTable

SPEEDS = np.array([2.0, 6.0, 10.0, 15.0, 22.0])
POWERS = np.array([950.0, 1100.0, 1000.0, 860.0, 700.0])


def test_slope_is_the_derivative_of_the_pchip_inside_and_zero_where_n_is_held() -> None:
    rider = ov.Rider(75.0, PowerTable.from_samples(SPEEDS, POWERS))
    table = power_table(rider)
    assert table is not None
    derivative = PchipInterpolator(SPEEDS, POWERS).derivative()
    for v in np.linspace(2.01, 21.99, 37):
        assert max_power(float(v), *table) == approx(float(PchipInterpolator(SPEEDS, POWERS)(v)))
        assert max_power_slope(float(v), *table) == approx(float(derivative(v)))
    assert max_power_slope(1.0, *table) == 0.0
    assert max_power_slope(30.0, *table) == 0.0


def test_a_constant_power_has_no_slope() -> None:
    table = power_table(ov.Rider(75.0, 906.0))
    assert table is not None
    assert max_power(12.0, *table) == 906.0
    assert max_power_slope(12.0, *table) == 0.0


def test_a_constant_power_is_the_cubics_value_to_the_bit_and_nan_where_the_speed_is() -> None:
    """The constant's shortcut returns what the piecewise cubic evaluates to (Horner's rule, clamped)."""
    knots, coefficients = power_table(ov.Rider(75.0, 906.0)) or (np.empty(0), np.empty((0, 4)))
    c0, c1, c2, c3 = coefficients[0].tolist()
    for speed in (-3.0, -0.0, 0.0, 0.5, 1.0, 12.0, 50.0, float("inf"), -float("inf")):
        t = min(max(speed, knots[0]), knots[-1]) - knots[0]
        assert max_power(speed, knots, coefficients).hex() == (((c0 * t + c1) * t + c2) * t + c3).hex()
    assert np.isnan(max_power(float("nan"), knots, coefficients))


def approx(value: float) -> object:
    return pytest.approx(value, rel=1e-12, abs=1e-9)


def test_the_compiled_grid_positions_are_numpys_searchsorted_clipped_to_the_last_node() -> None:
    from optivelo.model.kernels import sorted_positions

    rng = np.random.default_rng(0)
    for trial in range(200):
        grid = np.sort(rng.uniform(0.0, 100.0, int(rng.integers(1, 300))))
        if trial % 3 == 0:
            grid = np.unique(np.round(grid))  # points on the nodes, and repeated
        x = np.sort(np.concatenate((rng.uniform(-10.0, 110.0, int(rng.integers(0, 100))), rng.choice(grid, 5))))
        if trial % 5 == 0:
            x = rng.permutation(x)  # out of order: each searched on its own
        if trial % 7 == 0:
            x[int(rng.integers(0, x.size))] = np.nan
        expected = np.minimum(np.searchsorted(grid, x), grid.size - 1)
        np.testing.assert_array_equal(sorted_positions(grid, x), expected)


def test_loading_the_compiler_first_leaves_the_kernels_as_they_were() -> None:
    load_compiler()
    load_compiler()  # a second call finds it loaded
    table = power_table(ov.Rider(75.0, PowerTable.from_samples(SPEEDS, POWERS)))
    assert table is not None
    assert max_power(6.0, *table) == 1100.0
