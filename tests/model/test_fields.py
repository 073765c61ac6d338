"""Quantities along the course (``optivelo.model.fields.Field``): constants, samples, functions."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from optivelo.model.fields import Field, as_field

X = np.array([0.0, 150.0, 400.0, 420.0, 1000.0])  # an uneven grid [m]


def test_constant_field_value_and_zero_derivative() -> None:
    field = Field.constant(3.5)
    x = np.linspace(-10.0, 10.0, 5)
    assert field.is_constant
    assert field.constant_value == 3.5
    assert_allclose(field(x), 3.5)
    assert_allclose(field.derivative(x), 0.0)
    assert field.at(7.0) == 3.5
    assert field.derivative_at(7.0) == 0.0


def test_samples_that_do_not_change_give_a_constant_field() -> None:
    assert Field.from_samples(X, np.full(X.size, 2.0)).is_constant


def test_interpolation_is_exact_on_linear_data() -> None:
    """PCHIP reproduces a straight line: value and slope exact between the samples, on arrays and floats."""
    slope, offset = 0.037, -12.0
    field = Field.from_samples(X, slope * X + offset)
    x = np.linspace(0.0, 1000.0, 1001)
    assert_allclose(field(x), slope * x + offset, rtol=0, atol=1e-12)
    assert_allclose(field.derivative(x), slope, rtol=1e-12)
    for s in (0.0, 1.0, 149.9, 150.0, 410.0, 999.5, 1000.0):
        assert field.at(s) == pytest.approx(slope * s + offset, abs=1e-12)
        assert field.derivative_at(s) == pytest.approx(slope, rel=1e-12)
        assert float(field(s)) == pytest.approx(slope * s + offset, abs=1e-12)
        assert float(field.derivative(s)) == pytest.approx(slope, rel=1e-12)


def test_interpolation_passes_through_the_samples_without_overshoot() -> None:
    """Monotone cubic: the samples are hit and the values stay within their neighbours' range."""
    y = np.array([0.0, 10.0, 10.0, 4.0, 4.5])
    field = Field.from_samples(X, y)
    assert_allclose(field(X), y, atol=1e-12)
    x = np.linspace(0.0, 1000.0, 2001)
    values = field(x)
    for (a, b), (ya, yb) in zip(itertools.pairwise(X), itertools.pairwise(y), strict=True):
        inside = (x >= a) & (x <= b)
        assert np.all(values[inside] >= min(ya, yb) - 1e-12)
        assert np.all(values[inside] <= max(ya, yb) + 1e-12)


def test_scalar_and_array_paths_agree_on_curved_data() -> None:
    """The integrators' float path and the arrays' path give the same values and slopes."""
    field = Field.from_samples(X, np.array([0.0, 3.0, -1.0, 2.0, 8.0]))
    x = np.linspace(0.0, 1000.0, 97)
    assert_allclose([field.at(float(s)) for s in x], field(x), rtol=1e-12, atol=1e-12)
    assert_allclose([field.derivative_at(float(s)) for s in x], field.derivative(x), rtol=1e-10, atol=1e-12)


def test_the_slope_is_the_derivative_of_the_value() -> None:
    field = Field.from_samples(X, np.array([0.0, 3.0, -1.0, 2.0, 8.0]))
    x = np.linspace(1.0, 999.0, 50)
    h = 1e-4
    assert_allclose(field.derivative(x), (field(x + h) - field(x - h)) / (2 * h), rtol=1e-5, atol=1e-9)


def test_beyond_the_ends_the_end_values_are_held() -> None:
    field = Field.from_samples(X, 2.0 * X)
    assert_allclose(field(np.array([-50.0, 1200.0])), [0.0, 2000.0])
    assert_allclose(field.derivative(np.array([-50.0, 1200.0])), 0.0)
    assert field.at(-50.0) == 0.0
    assert field.at(1200.0) == pytest.approx(2000.0)
    assert field.derivative_at(-50.0) == 0.0
    assert field.derivative_at(1200.0) == 0.0


def test_function_with_central_difference_derivative_is_exact_on_a_quadratic() -> None:
    """A central difference is exact for a quadratic (up to round-off)."""
    field = Field.from_function(lambda x: 0.5 * x**2 - 3.0 * x)
    x = np.array([-2.0, 0.0, 5.0, 40.0])
    assert_allclose(field(x), 0.5 * x**2 - 3.0 * x)
    assert_allclose(field.derivative(x), x - 3.0, rtol=1e-9, atol=1e-9)
    assert field.derivative_at(5.0) == pytest.approx(2.0, rel=1e-9)
    assert not field.is_constant


def test_function_with_its_derivative_uses_it() -> None:
    field = Field.from_function(np.sin, np.cos)
    x = np.linspace(0.0, 3.0, 7)
    assert_allclose(field.derivative(x), np.cos(x), rtol=1e-15)
    assert field.at(1.0) == pytest.approx(np.sin(1.0), rel=1e-15)


def test_function_returning_a_scalar_broadcasts_to_the_grid() -> None:
    field = Field.from_function(lambda x: 4.0)
    assert field(np.zeros(3)).shape == (3,)


def test_as_field() -> None:
    field = Field.constant(1.0)
    assert as_field(field) is field
    assert as_field(2.5).constant_value == 2.5
    assert as_field(lambda x: 2.0 * x).at(3.0) == pytest.approx(6.0)
