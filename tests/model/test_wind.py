"""The wind along and across the route (``optivelo.model.wind``)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from optivelo import InputError
from optivelo.model.fields import Field
from optivelo.model.wind import Wind, wind_components_mps


@pytest.mark.parametrize(
    ("from_deg", "heading_deg", "tail", "cross"),
    [
        (180.0, 0.0, 5.0, 0.0),  # a southerly behind a rider heading north
        (0.0, 0.0, -5.0, 0.0),  # a northerly in the face
        (270.0, 0.0, 0.0, 5.0),  # a westerly from the left: it blows towards the right
        (90.0, 0.0, 0.0, -5.0),  # an easterly from the right
        (225.0, 45.0, 5.0, 0.0),  # a south-westerly behind a rider heading north-east
    ],
)
def test_components_by_compass(from_deg: float, heading_deg: float, tail: float, cross: float) -> None:
    got_tail, got_cross = wind_components_mps(5.0, from_deg, np.array(heading_deg))
    assert float(got_tail) == pytest.approx(tail, abs=1e-12)
    assert float(got_cross) == pytest.approx(cross, abs=1e-12)


def test_components_keep_the_wind_speed() -> None:
    heading = np.linspace(0.0, 360.0, 37)
    tail, cross = wind_components_mps(7.0, 123.0, heading)
    assert_allclose(np.hypot(tail, cross), 7.0, rtol=1e-14)


def test_still_and_along() -> None:
    tail, cross = Wind.still().components(None)
    assert tail.constant_value == 0.0
    assert cross.constant_value == 0.0
    tail, cross = Wind.along(-3.0).components(None)
    assert tail.constant_value == -3.0
    assert cross.constant_value == 0.0
    varying = Field.from_samples([0.0, 100.0], [0.0, 2.0])
    tail, _ = Wind.along(varying).components(None)
    assert tail is varying
    assert not Wind.along(2.0).needs_heading


def test_a_vector_on_a_straight_route_is_constant() -> None:
    tail, cross = Wind.vector(4.0, 180.0).components(Field.constant(0.0))
    assert tail.constant_value == pytest.approx(4.0)
    assert cross.constant_value == pytest.approx(0.0, abs=1e-12)


def test_a_vector_on_a_circle_turns_with_the_heading() -> None:
    """On a circle heading psi = 360 x / L the tail component is W cos(a - psi); its slope the derivative."""
    lap_m = 4000.0
    heading = Field.from_function(lambda x: 360.0 * x / lap_m, lambda x: np.full(np.shape(x), 360.0 / lap_m))
    wind = Wind.vector(4.0, 270.0)
    assert wind.needs_heading
    tail, cross = wind.components(heading)
    x = np.linspace(0.0, lap_m, 41)
    expected_tail, expected_cross = wind_components_mps(4.0, 270.0, 360.0 * x / lap_m)
    assert_allclose(tail(x), expected_tail, atol=1e-12)
    assert_allclose(cross(x), expected_cross, atol=1e-12)
    h = 1e-3
    assert_allclose(tail.derivative(x), (tail(x + h) - tail(x - h)) / (2 * h), atol=1e-8)
    assert_allclose(cross.derivative(x), (cross(x + h) - cross(x - h)) / (2 * h), atol=1e-8)
    assert_allclose([tail.at(float(s)) for s in x], tail(x), atol=1e-12)
    assert_allclose([cross.derivative_at(float(s)) for s in x], cross.derivative(x), atol=1e-12)


def test_a_vector_without_a_heading_names_the_key() -> None:
    with pytest.raises(InputError, match="heading"):
        Wind.vector(3.0, 90.0).components(None)


@pytest.mark.parametrize(
    ("speed", "bearing", "key"), [(-1.0, 0.0, "speed"), (41.0, 0.0, "speed"), (3.0, np.nan, "from")]
)
def test_bad_vectors_name_the_key(speed: float, bearing: float, key: str) -> None:
    with pytest.raises(InputError, match=rf"wind\.{key}"):
        Wind.vector(speed, bearing)
