"""Each equation of the model has one home: floats, arrays and CasADi symbols go through the same function."""

from __future__ import annotations

import numpy as np
import pytest

from optivelo.model import dynamics

casadi = pytest.importorskip("casadi")

SPEED = np.array([0.5, 3.0, 9.0, 12.0, 16.0])
TAIL = np.array([-4.0, 0.0, 2.5, 12.0, 20.0])
CROSS = np.array([0.0, 3.0, 0.0, 1.0, 5.0])
D, F0, F1, GRADE, M, G = 0.189, 5.0, 0.3, np.array([0.0, 0.05, -0.1, 0.02, 0.12]), 76.45, 9.81


def forms(function, *arrays):
    """The function on arrays, on each float in turn, and through a CasADi SX symbol for the speed."""
    on_arrays = np.asarray(function(*arrays), dtype=float)
    on_floats = np.array([function(*(float(a[i]) for a in arrays)) for i in range(arrays[0].size)])
    v = casadi.SX.sym("v")
    through_casadi = []
    for i in range(arrays[0].size):
        expression = function(v, *(float(a[i]) for a in arrays[1:]))
        through_casadi.append(float(casadi.Function("f", [v], [expression])(float(arrays[0][i]))))
    return on_arrays, on_floats, np.array(through_casadi)


@pytest.mark.parametrize(
    ("function", "arrays"),
    [
        (lambda v, t, c: dynamics.airspeed_mps(v, t, c), (SPEED, TAIL, CROSS)),
        (lambda v, t, c: dynamics.drag_force_n(D, v, t, c), (SPEED, TAIL, CROSS)),
        (lambda v, t, c: dynamics.drag_force_speed_derivative(D, v, t, c), (SPEED, TAIL, CROSS)),
        (lambda v, g: dynamics.resistance_n(v, D, 1.0, 0.5, F0, g, M, G, F1), (SPEED, GRADE)),
        (lambda v, p: dynamics.speed_slope(v, p, 30.0, M), (SPEED, np.array([0.0, 100.0, 300.0, 906.0, 50.0]))),
        (lambda v, lam: dynamics.cruise_function(v, 2 * D * v, F1, lam), (SPEED, np.array([0.0, 50, 518, 900, 10]))),
    ],
)
def test_float_array_and_casadi_forms_agree(function, arrays) -> None:
    on_arrays, on_floats, through_casadi = forms(function, *arrays)
    np.testing.assert_allclose(on_floats, on_arrays, rtol=1e-15, atol=0.0)
    np.testing.assert_allclose(through_casadi, on_arrays, rtol=1e-14, atol=1e-300)


def test_drag_is_the_paper_s_square_law_without_cross_wind() -> None:
    """Eq. 5a: D = d (v - V_w)^2 for a rider faster than the tail wind; it pushes when the wind is faster."""
    v, tail = np.array([10.0, 10.0, 4.0]), np.array([0.0, -3.0, 6.0])
    np.testing.assert_allclose(dynamics.drag_force_n(D, v, tail), D * (v - tail) * np.abs(v - tail), rtol=1e-15)


def test_drag_slope_is_zero_where_the_rider_moves_with_the_air() -> None:
    assert dynamics.drag_force_speed_derivative(D, 5.0, 5.0, 0.0) == 0.0
    assert dynamics.drag_force_speed_derivative(D, 10.0, 0.0, 0.0) == pytest.approx(2 * D * 10.0, rel=1e-15)


def test_drag_slope_is_the_derivative_of_the_drag() -> None:
    """Central differences of eq. 5a with a cross wind."""
    v, h = np.linspace(1.0, 20.0, 7), 1e-6
    numeric = (dynamics.drag_force_n(D, v + h, 2.0, 3.0) - dynamics.drag_force_n(D, v - h, 2.0, 3.0)) / (2 * h)
    np.testing.assert_allclose(dynamics.drag_force_speed_derivative(D, v, 2.0, 3.0), numeric, rtol=1e-7)
