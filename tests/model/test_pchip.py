"""model.pchip against scipy's PchipInterpolator, bit for bit: coefficients, values and slopes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

import optivelo as ov
from optivelo.model.fields import Field
from optivelo.model.pchip import PiecewiseCubic, pchip_coefficients
from optivelo.model.rider import PowerTable


def _samples() -> list[tuple[np.ndarray, np.ndarray]]:
    """Knots and samples of every kind the slopes treat apart: flat runs, turns, steep ends, two knots."""
    rng = np.random.default_rng(13)
    cases = [(np.array([0.0, 10.0]), np.array([3.0, -1.0])), (np.array([0.0, 1.0, 3.0]), np.array([0.0, 5.0, 5.5]))]
    for size in (3, 4, 17, 400, 2_000):
        x = np.cumsum(rng.uniform(0.05, 25.0, size)) - 300.0
        cases.append((x, np.cumsum(rng.normal(size=size))))  # a random walk: turns everywhere
        cases.append((x, np.round(rng.normal(size=size))))  # flat runs and zero secants
        cases.append((x, 40.0 * np.sin(x / 35.0) + 0.01 * x))  # a smooth profile
    cases.append((np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 10.0, 10.1, -5.0])))  # an end slope held to 3 m
    return cases


@pytest.mark.parametrize(("x", "y"), _samples())
def test_the_coefficients_values_and_slopes_are_scipys_to_the_bit(x: np.ndarray, y: np.ndarray) -> None:
    scipy_cubic = PchipInterpolator(x, y, extrapolate=False)
    coefficients = pchip_coefficients(x, y)
    assert coefficients.flags.c_contiguous
    np.testing.assert_array_equal(coefficients, scipy_cubic.c.T)
    where = np.concatenate([np.random.default_rng(1).uniform(x[0], x[-1], 3_000), x])
    cubic = PiecewiseCubic(x, coefficients)
    np.testing.assert_array_equal(cubic.value(where), scipy_cubic(where))
    np.testing.assert_array_equal(cubic.slope(where), scipy_cubic.derivative()(where))


def test_values_keep_the_shape_of_the_points() -> None:
    x, y = np.array([0.0, 1.0, 2.0, 4.0]), np.array([1.0, 2.0, 0.5, 0.0])
    cubic = PiecewiseCubic(x, pchip_coefficients(x, y))
    assert cubic.value(1.5).shape == ()
    assert cubic.slope(np.ones((2, 3))).shape == (2, 3)
    assert cubic.value(np.array([2.0]))[0] == 0.5  # a knot is its own interval's start


def test_a_sampled_field_and_a_power_table_are_scipys_pchip() -> None:
    x = np.linspace(0.0, 1_000.0, 51)
    y = 30.0 * np.cos(x / 90.0)
    field = Field.from_samples(x, y)
    where = np.linspace(-50.0, 1_050.0, 777)
    reference = PchipInterpolator(x, y, extrapolate=False)
    np.testing.assert_array_equal(field(where), reference(np.clip(where, 0.0, 1_000.0)))
    inside = (where >= 0.0) & (where <= 1_000.0)
    np.testing.assert_array_equal(field.derivative(where)[inside], reference.derivative()(where[inside]))
    assert not np.any(field.derivative(where)[~inside])
    table = PowerTable.from_samples([2.0, 6.0, 10.0, 15.0], [950.0, 1_100.0, 1_000.0, 860.0])
    speeds = np.linspace(0.0, 20.0, 401)
    np.testing.assert_array_equal(
        table(speeds), PchipInterpolator(table.speed_mps, table.power_w)(np.clip(speeds, 2.0, 15.0))
    )
    assert ov.Rider(80.0, table).max_power(np.array([6.0]))[0] == 1_100.0


@pytest.mark.parametrize(
    ("x", "y"),
    [([0.0], [1.0]), ([0.0, 1.0], [1.0]), ([0.0, 1.0, 1.0], [1.0, 2.0, 3.0]), ([0.0, 1.0], [1.0, np.nan])],
)
def test_what_scipy_refuses_is_refused(x: list[float], y: list[float]) -> None:
    with pytest.raises(ValueError, match="`"):
        PchipInterpolator(x, y)
    with pytest.raises(ValueError, match="`"):
        pchip_coefficients(x, y)
