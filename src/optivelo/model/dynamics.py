"""The paper's equations of motion as pure functions on arrays (Maroński 1994, eqs. 1-19).

Distance ``x`` is the independent variable. All inputs are SI and broadcast
against each other; nothing here knows about courses, files or units.

References
----------
.. [1] R. Maroński, "On optimal velocity during cycling", J. Biomechanics 27(2),
   205-213, 1994. https://doi.org/10.1016/0021-9290(94)90210-0
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray

__all__ = [
    "airspeed_mps",
    "cruise_function",
    "drag_force_n",
    "drag_force_speed_derivative",
    "resistance_n",
    "speed_slope",
]



def airspeed_mps(speed_mps: ArrayLike, wind_tail_mps: ArrayLike, wind_cross_mps: ArrayLike = 0.0) -> FloatArray:
    r"""Speed of the rider relative to the air [m/s].

    .. math:: |u| = \sqrt{(v - w_t)^2 + w_n^2}

    Parameters
    ----------
    speed_mps : array_like
        Ground speed along the route ``v`` [m/s].
    wind_tail_mps : array_like
        Wind component along the direction of travel ``w_t`` [m/s], positive
        when it assists (the paper's ``V_w``).
    wind_cross_mps : array_like
        Wind component across the route ``w_n`` [m/s].
    """
    return np.hypot(np.subtract(speed_mps, wind_tail_mps), wind_cross_mps)


def drag_force_n(
    drag_coefficient_kg_per_m: ArrayLike,
    speed_mps: ArrayLike,
    wind_tail_mps: ArrayLike,
    wind_cross_mps: ArrayLike = 0.0,
) -> FloatArray:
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
    drag_coefficient_kg_per_m : array_like
        ``d = rho C_D S / 2`` [kg/m] (eq. 5b).
    speed_mps, wind_tail_mps, wind_cross_mps : array_like
        See :func:`airspeed_mps` [m/s].
    """
    relative = np.subtract(speed_mps, wind_tail_mps)
    return np.multiply(drag_coefficient_kg_per_m, np.hypot(relative, wind_cross_mps) * relative)


def drag_force_speed_derivative(
    drag_coefficient_kg_per_m: ArrayLike,
    speed_mps: ArrayLike,
    wind_tail_mps: ArrayLike,
    wind_cross_mps: ArrayLike = 0.0,
) -> FloatArray:
    r"""Derivative of the tangential drag with respect to the speed [N s/m].

    .. math:: \partial D / \partial v = d \left(|u| + (v - w_t)^2 / |u|\right)

    (``2 d |v - w_t|`` without cross wind). Zero where the rider moves with the air.
    """
    relative = np.subtract(speed_mps, wind_tail_mps)
    air = np.hypot(relative, wind_cross_mps)
    safe = np.where(air > 0.0, air, 1.0)
    return np.multiply(drag_coefficient_kg_per_m, np.where(air > 0.0, air + relative**2 / safe, 0.0))


def resistance_n(
    speed_mps: ArrayLike,
    drag_coefficient_kg_per_m: ArrayLike,
    wind_tail_mps: ArrayLike,
    wind_cross_mps: ArrayLike,
    rolling_force_n: ArrayLike,
    grade: ArrayLike,
    mass_kg: float,
    gravity_mps2: float,
) -> FloatArray:
    r"""All resisting forces along the route [N]: the paper's :math:`\varphi(x, v)` (eq. 13).

    .. math:: R = D + F + m g h'(x)

    Parameters
    ----------
    speed_mps : array_like
        Ground speed ``v`` [m/s].
    drag_coefficient_kg_per_m : array_like
        ``d(x)`` [kg/m].
    wind_tail_mps, wind_cross_mps : array_like
        Wind components along and across the route [m/s].
    rolling_force_n : array_like
        Rolling and bearing resistance ``F(x)`` [N].
    grade : array_like
        Slope of the profile ``h'(x)`` [-] (small-slope form of eq. 2a).
    mass_kg : float
        Mass of rider and bicycle ``m`` [kg].
    gravity_mps2 : float
        Gravitational acceleration ``g`` [m/s^2].
    """
    drag = drag_force_n(drag_coefficient_kg_per_m, speed_mps, wind_tail_mps, wind_cross_mps)
    return drag + np.asarray(rolling_force_n) + mass_kg * gravity_mps2 * np.asarray(grade)


def speed_slope(
    speed_mps: ArrayLike,
    power_w: ArrayLike,
    resistance_force_n: ArrayLike,
    mass_kg: float,
) -> FloatArray:
    r"""Rate of change of the speed with distance [1/s]: the state equation (8).

    .. math:: \frac{dv}{dx} = \frac{P / v - R(x, v)}{m v}, \qquad P = \eta N(v)

    Parameters
    ----------
    speed_mps : array_like
        Speed ``v`` [m/s], positive.
    power_w : array_like
        Propulsive power ``P = eta N(v)`` [W] (eq. 4 times ``v``).
    resistance_force_n : array_like
        ``R(x, v)`` from :func:`resistance_n` [N].
    mass_kg : float
        Mass ``m`` [kg].
    """
    v = np.asarray(speed_mps, dtype=float)
    return (np.asarray(power_w) / v - np.asarray(resistance_force_n)) / (mass_kg * v)


def cruise_function(
    speed_mps: ArrayLike,
    drag_speed_derivative: ArrayLike,
    rolling_speed_derivative: ArrayLike,
    lagrange_multiplier_w: float,
) -> FloatArray:
    r"""The augmented fundamental function whose zero is the singular (cruise) arc.

    .. math:: \omega^*(x, v, \lambda) = v^2 \frac{\partial R}{\partial v} - \lambda

    With ``R = d (v - V_w)^2 + F(x)`` this is the paper's eq. (19),
    :math:`2 d v^2 (v - V_w) - \lambda = 0`; with ``F(x, v)`` it is eq. (28).
    Gravity does not appear: hence corollary 2.

    Parameters
    ----------
    speed_mps : array_like
        Speed ``v`` [m/s].
    drag_speed_derivative : array_like
        :math:`\partial D / \partial v` [N s/m], see :func:`drag_force_speed_derivative`.
    rolling_speed_derivative : array_like
        :math:`\partial F / \partial v` [N s/m] (zero in the paper).
    lagrange_multiplier_w : float
        :math:`\lambda` [W]: the energy the optimal ride would spend to arrive one
        second earlier.
    """
    v = np.asarray(speed_mps, dtype=float)
    return v**2 * (np.asarray(drag_speed_derivative) + np.asarray(rolling_speed_derivative)) - lagrange_multiplier_w
