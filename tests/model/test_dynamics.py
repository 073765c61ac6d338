"""The equations of motion as functions on arrays (``optivelo.model.dynamics``, Maroński 1994 eqs. 5-19)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from optivelo.model import dynamics

D = 0.189  # kg/m, the paper's d (text before Fig. 3)


def test_drag_in_still_air_is_d_v_squared() -> None:
    """Eq. 5a with V_w = 0: D = d v^2."""
    v = np.array([1.0, 5.0, 11.1, 20.0])
    assert_allclose(dynamics.drag_force_n(D, v, 0.0), D * v**2, rtol=1e-15)


@pytest.mark.parametrize("wind_mps", [-6.0, -2.0, 2.0, 6.0])
def test_drag_along_the_route_is_the_papers_d_v_minus_vw_squared(wind_mps: float) -> None:
    """Eq. 5a for a rider faster than the tail wind: D = d (v - V_w)^2; a head wind (V_w < 0) adds drag."""
    v = np.linspace(8.0, 16.0, 9)
    drag = dynamics.drag_force_n(D, v, wind_mps)
    assert_allclose(drag, D * (v - wind_mps) ** 2, rtol=1e-14)
    still = dynamics.drag_force_n(D, v, 0.0)
    assert np.all(drag > still) if wind_mps < 0.0 else np.all(drag < still)


def test_a_tail_wind_faster_than_the_rider_pushes() -> None:
    """The drag lies along the relative air velocity: negative (pushing) when V_w > v, zero when equal."""
    assert dynamics.drag_force_n(D, 3.0, 5.0) == pytest.approx(-D * 4.0, rel=1e-15)
    assert dynamics.drag_force_n(D, 5.0, 5.0) == 0.0


def test_cross_wind_drag_is_the_tangential_projection() -> None:
    """D = d |u| (v - w_t) with |u| = sqrt((v - w_t)^2 + w_n^2), by hand for a 3-4-5 triangle."""
    # v - w_t = 3, w_n = 4: |u| = 5, D = d * 5 * 3.
    assert dynamics.airspeed_mps(10.0, 7.0, 4.0) == pytest.approx(5.0, rel=1e-15)
    assert dynamics.drag_force_n(D, 10.0, 7.0, 4.0) == pytest.approx(15.0 * D, rel=1e-15)
    assert dynamics.drag_force_n(D, 10.0, 7.0, -4.0) == pytest.approx(15.0 * D, rel=1e-15)


@pytest.mark.parametrize(("tail", "cross"), [(0.0, 0.0), (-3.0, 0.0), (2.0, 4.0), (12.0, 1.0)])
def test_drag_speed_derivative_is_the_derivative(tail: float, cross: float) -> None:
    """The analytic dD/dv against a central difference (step 1e-5 m/s)."""
    v = np.linspace(4.0, 18.0, 15)
    h = 1e-5
    numeric = (dynamics.drag_force_n(D, v + h, tail, cross) - dynamics.drag_force_n(D, v - h, tail, cross)) / (2 * h)
    assert_allclose(dynamics.drag_force_speed_derivative(D, v, tail, cross), numeric, rtol=1e-8, atol=1e-10)


def test_drag_speed_derivative_without_cross_wind_is_two_d_v_minus_vw() -> None:
    """Eq. 19's ∂R/∂v = 2 d (v - V_w) for a rider faster than the wind; zero moving with the air."""
    v = np.array([6.0, 10.0, 14.0])
    assert_allclose(dynamics.drag_force_speed_derivative(D, v, -3.0), 2 * D * (v + 3.0), rtol=1e-14)
    assert dynamics.drag_force_speed_derivative(D, 4.0, 4.0) == 0.0


def test_resistance_is_drag_plus_rolling_plus_weight() -> None:
    """Eq. 13: R = d (v - V_w)^2 + F + m g h'(x), term by term."""
    v, grade, mass, g = np.array([8.0, 12.0]), np.array([0.05, -0.02]), 80.0, 9.81
    expected = D * (v + 2.0) ** 2 + 5.0 + mass * g * grade
    assert_allclose(dynamics.resistance_n(v, D, -2.0, 0.0, 5.0, grade, mass, g), expected, rtol=1e-14)


def test_speed_slope_vanishes_at_the_balance_of_power_and_resistance() -> None:
    """Eq. 8: dv/dx = (P/v - R)/(m v); zero where P = R v, positive above, negative below."""
    v, resistance, mass = 11.0, 30.0, 76.0
    assert dynamics.speed_slope(v, resistance * v, resistance, mass) == pytest.approx(0.0, abs=1e-15)
    assert dynamics.speed_slope(v, resistance * v + 110.0, resistance, mass) == pytest.approx(110.0 / v / (mass * v))
    assert dynamics.speed_slope(v, 0.0, resistance, mass) == pytest.approx(-resistance / (mass * v))


def test_cruise_function_is_eq_19() -> None:
    """With R = d (v - V_w)^2 + F the cruise condition is eq. 19: 2 d v^2 (v - V_w) - λ."""
    v, wind, lam = np.array([9.0, 11.1, 13.0]), -1.5, 300.0
    slope = dynamics.drag_force_speed_derivative(D, v, wind)
    assert_allclose(dynamics.cruise_function(v, slope, 0.0, lam), 2 * D * v**2 * (v - wind) - lam, rtol=1e-13)


def test_cruise_function_with_speed_dependent_rolling_is_eq_28() -> None:
    """Eq. 28: F = F_0 + F_1 v adds F_1 v^2 to the cruise condition."""
    v, f1 = np.array([9.0, 12.0]), 0.5
    slope = dynamics.drag_force_speed_derivative(D, v, 0.0)
    assert_allclose(dynamics.cruise_function(v, slope, f1, 0.0), 2 * D * v**3 + f1 * v**2, rtol=1e-14)


def test_functions_broadcast_over_arrays() -> None:
    """Any input may be an array: a field of d against a grid of speeds."""
    d = np.array([[0.15], [0.2]])
    v = np.array([8.0, 10.0, 12.0])
    assert dynamics.drag_force_n(d, v, 0.0).shape == (2, 3)
    assert_allclose(dynamics.drag_force_n(d, v, 0.0)[1], 0.2 * v**2)
