"""The paper's equations of motion, each in one place (Maroński 1994, eqs. 5-8, 13, 19, 28).

Distance ``x`` is the independent variable. All inputs are SI and broadcast
against each other; nothing here knows about courses, files or units. Each
function is written with plain arithmetic operators only, so the same code
evaluates floats (the integrators), NumPy arrays (profiles, verification) and
CasADi symbols (the collocation engine's transcription).

References
----------
.. [1] R. Maroński, "On optimal velocity during cycling", J. Biomechanics 27(2),
   205-213, 1994. https://doi.org/10.1016/0021-9290(94)90210-0
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "airspeed_mps",
    "cruise_function",
    "drag_force_n",
    "drag_force_speed_derivative",
    "resistance_n",
    "rolling_resistance_n",
    "speed_slope",
    "weight_component_n",
]

Number = Any
"""A float, a NumPy array or a CasADi symbol: whatever supports ``+ - * / **``."""

_TINY_SQUARED_MPS2 = 1e-300
"""Added under the square root of the airspeed [m^2/s^2]: no change in double precision
wherever the rider moves through the air, and a zero drag slope (not 0/0) where he moves with it."""



def airspeed_mps(speed_mps: Number, wind_tail_mps: Number, wind_cross_mps: Number = 0.0) -> Number:
    r"""Speed of the rider relative to the air [m/s].

    .. math:: |u| = \sqrt{(v - w_t)^2 + w_n^2}

    Parameters
    ----------
    speed_mps : float, array or symbol
        Ground speed along the route ``v`` [m/s].
    wind_tail_mps : float, array or symbol
        Wind component along the direction of travel ``w_t`` [m/s], positive
        when it assists (the paper's ``V_w``).
    wind_cross_mps : float, array or symbol
        Wind component across the route ``w_n`` [m/s].
    """
    relative = speed_mps - wind_tail_mps
    return (relative * relative + wind_cross_mps * wind_cross_mps + _TINY_SQUARED_MPS2) ** 0.5


def drag_force_n(
    drag_coefficient_kg_per_m: Number,
    speed_mps: Number,
    wind_tail_mps: Number,
    wind_cross_mps: Number = 0.0,
) -> Number:
    r"""Aerodynamic drag projected onto the direction of travel [N] (eq. 5a).

    The drag vector lies along the relative air velocity; its tangential
    component is

    .. math:: D = d\,|u|\,(v - w_t)

    which reduces to the paper's :math:`d (v - V_w)^2` for a rider faster than
    a pure tail wind, and keeps the right sign when the tail wind is faster than
    the rider (the drag then pushes). The paper's remark on Fig. 5 asks for
    exactly this projection.

    Parameters
    ----------
    drag_coefficient_kg_per_m : float, array or symbol
        ``d = rho C_D S / 2`` [kg/m] (eq. 5b).
    speed_mps, wind_tail_mps, wind_cross_mps : float, array or symbol
        See :func:`airspeed_mps` [m/s].
    """
    return drag_coefficient_kg_per_m * airspeed_mps(speed_mps, wind_tail_mps, wind_cross_mps) * (
        speed_mps - wind_tail_mps
    )


def drag_force_speed_derivative(
    drag_coefficient_kg_per_m: Number,
    speed_mps: Number,
    wind_tail_mps: Number,
    wind_cross_mps: Number = 0.0,
) -> Number:
    r"""Derivative of the tangential drag with respect to the speed [N s/m].

    .. math:: \partial D / \partial v = d \left(|u| + (v - w_t)^2 / |u|\right)
              = d\,\frac{2 (v - w_t)^2 + w_n^2}{|u|}

    (``2 d |v - w_t|`` without cross wind). Zero where the rider moves with the air.
    """
    relative = speed_mps - wind_tail_mps
    air = airspeed_mps(speed_mps, wind_tail_mps, wind_cross_mps)
    return drag_coefficient_kg_per_m * (2.0 * relative * relative + wind_cross_mps * wind_cross_mps) / air


def rolling_resistance_n(
    rolling_force_n: Number, rolling_force_speed_slope_n_s_per_m: Number, speed_mps: Number
) -> Number:
    r"""Rolling and bearing resistance [N]: :math:`F(x, v) = F_0(x) + F_1(x)\,v` (eq. 28).

    The paper's ``F(x)`` for ``F_1 = 0``.

    Parameters
    ----------
    rolling_force_n : float, array or symbol
        ``F_0`` [N].
    rolling_force_speed_slope_n_s_per_m : float, array or symbol
        ``F_1`` [N s/m].
    speed_mps : float, array or symbol
        ``v`` [m/s].
    """
    return rolling_force_n + rolling_force_speed_slope_n_s_per_m * speed_mps


def weight_component_n(mass_kg: Number, gravity_mps2: Number, grade: Number) -> Number:
    r"""The weight's component along the route [N]: :math:`m g h'(x)` (eq. 2a).

    ``x`` is the distance along the road, so ``h'(x)`` is the sine of the road's
    angle to the horizontal.
    """
    return mass_kg * gravity_mps2 * grade


def resistance_n(
    speed_mps: Number,
    drag_coefficient_kg_per_m: Number,
    wind_tail_mps: Number,
    wind_cross_mps: Number,
    rolling_force_n: Number,
    grade: Number,
    mass_kg: Number,
    gravity_mps2: Number,
    rolling_force_speed_slope_n_s_per_m: Number = 0.0,
) -> Number:
    r"""All resisting forces along the route [N]: the paper's :math:`\varphi(x, v)` (eq. 13).

    .. math:: R = D + F + m g h'(x)

    Parameters
    ----------
    speed_mps : float, array or symbol
        Ground speed ``v`` [m/s].
    drag_coefficient_kg_per_m : float, array or symbol
        ``d(x)`` [kg/m].
    wind_tail_mps, wind_cross_mps : float, array or symbol
        Wind components along and across the route [m/s].
    rolling_force_n : float, array or symbol
        Rolling and bearing resistance ``F_0(x)`` [N].
    grade : float, array or symbol
        Slope of the profile ``h'(x)`` [-] along the road (eq. 2a).
    mass_kg : float
        Mass of rider and bicycle ``m`` [kg].
    gravity_mps2 : float
        Gravitational acceleration ``g`` [m/s^2].
    rolling_force_speed_slope_n_s_per_m : float, array or symbol
        ``F_1`` of eq. 28 [N s/m].
    """
    drag = drag_force_n(drag_coefficient_kg_per_m, speed_mps, wind_tail_mps, wind_cross_mps)
    rolling = rolling_resistance_n(rolling_force_n, rolling_force_speed_slope_n_s_per_m, speed_mps)
    return drag + rolling + weight_component_n(mass_kg, gravity_mps2, grade)



def speed_slope(speed_mps: Number, power_w: Number, resistance_force_n: Number, mass_kg: Number) -> Number:
    r"""Rate of change of the speed with distance [1/s]: the state equation (8).

    .. math:: \frac{dv}{dx} = \frac{P / v - R(x, v)}{m v}, \qquad P = \eta N(v)

    Parameters
    ----------
    speed_mps : float, array or symbol
        Speed ``v`` [m/s], positive.
    power_w : float, array or symbol
        Propulsive power ``P = eta N(v)`` [W] (eq. 4 times ``v``).
    resistance_force_n : float, array or symbol
        ``R(x, v)`` from :func:`resistance_n` [N] (plus any brake force).
    mass_kg : float
        Mass ``m`` [kg].
    """
    return (power_w / speed_mps - resistance_force_n) / (mass_kg * speed_mps)


def cruise_function(
    speed_mps: Number,
    drag_speed_derivative: Number,
    rolling_speed_derivative: Number,
    lagrange_multiplier_w: Number,
) -> Number:
    r"""The augmented fundamental function whose zero is the singular (cruise) arc.

    .. math:: \omega^*(x, v, \lambda) = v^2 \frac{\partial R}{\partial v} - \lambda

    With ``R = d (v - V_w)^2 + F(x)`` this is the paper's eq. (19),
    :math:`2 d v^2 (v - V_w) - \lambda = 0`; with ``F(x, v)`` it is eq. (28).
    Gravity does not appear: hence corollary 2.

    Parameters
    ----------
    speed_mps : float, array or symbol
        Speed ``v`` [m/s].
    drag_speed_derivative : float, array or symbol
        :math:`\partial D / \partial v` [N s/m], see :func:`drag_force_speed_derivative`.
    rolling_speed_derivative : float, array or symbol
        :math:`\partial F / \partial v` [N s/m] (zero in the paper).
    lagrange_multiplier_w : float
        :math:`\lambda` [W]: the energy the optimal ride would spend to arrive one
        second earlier.
    """
    return speed_mps * speed_mps * (drag_speed_derivative + rolling_speed_derivative) - lagrange_multiplier_w
