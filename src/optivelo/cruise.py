"""The singular (cruise) arc: the speed that solves the cruise condition (eqs. 19, 26, 28).

On the singular arc ``v^2 dR/dv (x, v) = lambda``: the speed depends on ``x``
only through the drag coefficient, the wind and a speed-dependent rolling
resistance, never through the slope (corollary 2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import NotAdmissibleError
from .problem import CourseInputs, Problem

__all__ = ["cruise_speed", "cruise_speed_slope"]

FloatArray = NDArray[np.float64]

_MAX_ITERATIONS = 100
_SPEED_STEP = 1e-7
"""Relative step of the central difference in speed for Newton's derivative [-]."""
_DISTANCE_STEP_M = 1e-3
"""Step of the central difference in distance for the slope of the arc [m]."""


def _condition(problem: Problem, inputs: CourseInputs, speed: FloatArray, multiplier: float) -> FloatArray:
    return speed**2 * problem.resistance_speed_derivative(inputs, speed) - multiplier


def cruise_speed(problem: Problem, inputs: CourseInputs, multiplier_w: float) -> FloatArray:
    r"""Solve the cruise condition :math:`v^2 \partial R/\partial v = \lambda` for the speed [m/s].

    The root is sought above ``max(w_t, 0)`` -- the rider faster than the
    air along the route -- where the left side grows monotonically with ``v``.
    A safeguarded Newton iteration runs on all points at once.

    Parameters
    ----------
    problem : Problem
        The model.
    inputs : CourseInputs
        Inputs at the points [SI].
    multiplier_w : float
        The Lagrange multiplier ``lambda`` [W], positive.

    Raises
    ------
    NotAdmissibleError
        Where a tail wind faster than the rider leaves no such root.
    """
    lo = np.maximum(inputs.wind_tail_mps, 0.0)
    if np.any(_condition(problem, inputs, lo, multiplier_w) > 0.0):
        i = int(np.argmax(_condition(problem, inputs, lo, multiplier_w) > 0.0))
        raise NotAdmissibleError(
            "no cruise speed faster than the tail wind solves the cruise condition at "
            f"{inputs.distance_m[i]:.0f} m (multiplier {multiplier_w:g} W)",
            float(inputs.distance_m[i]),
        )
    hi = lo + 1.0
    for _ in range(_MAX_ITERATIONS):
        short = _condition(problem, inputs, hi, multiplier_w) < 0.0
        if not np.any(short):
            break
        hi = np.where(short, 2.0 * hi, hi)
    speed = 0.5 * (lo + hi)
    for _ in range(_MAX_ITERATIONS):
        value = _condition(problem, inputs, speed, multiplier_w)
        lo = np.where(value < 0.0, speed, lo)
        hi = np.where(value > 0.0, speed, hi)
        h = _SPEED_STEP * speed
        slope = (
            _condition(problem, inputs, speed + h, multiplier_w) - _condition(problem, inputs, speed - h, multiplier_w)
        ) / (2.0 * h)
        newton = speed - value / np.where(slope > 0.0, slope, np.inf)
        inside = (newton > lo) & (newton < hi)
        update = np.where(inside, newton, 0.5 * (lo + hi))
        step = np.abs(update - speed)
        speed = update
        if np.all(step <= 4e-16 * speed) or np.all(value == 0.0):
            break
    return speed


def cruise_speed_slope(
    problem: Problem, distance_m: FloatArray, speed_mps: FloatArray, multiplier_w: float
) -> FloatArray:
    r"""Slope ``dv/dx`` of the cruise arc [1/s] by implicit differentiation of the cruise condition.

    .. math:: \frac{dv}{dx} = -\frac{\partial G/\partial x}{\partial G/\partial v},
              \qquad G = v^2 \frac{\partial R}{\partial v} - \lambda

    Zero wherever ``d`` and the wind are locally constant.
    """
    x = np.asarray(distance_m, dtype=float)
    if problem.is_uniform:
        return np.zeros_like(x)
    v = np.asarray(speed_mps, dtype=float)
    course = problem.course
    forward = np.minimum(x + _DISTANCE_STEP_M, course.end_m)
    backward = np.maximum(x - _DISTANCE_STEP_M, course.start_m)
    here, ahead, behind = problem.inputs(x), problem.inputs(forward), problem.inputs(backward)
    g_x = (_condition(problem, ahead, v, multiplier_w) - _condition(problem, behind, v, multiplier_w)) / (
        forward - backward
    )
    h = _SPEED_STEP * v
    g_v = (_condition(problem, here, v + h, multiplier_w) - _condition(problem, here, v - h, multiplier_w)) / (2.0 * h)
    return -g_x / g_v
