"""The singular (cruise) arc: the speed that solves the cruise condition (eqs. 19, 26, 28).

On the singular arc ``v^2 dR/dv (x, v) = lambda``: the speed depends on ``x``
only through the drag coefficient, the wind and a speed-dependent rolling
resistance, never through the slope (corollary 2).
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.errors import NotAdmissibleError
from optivelo.model import dynamics
from optivelo.model.fields import Field
from optivelo.model.problem import CourseInputs, Problem

__all__ = ["cruise_speed", "cruise_speed_at", "cruise_speed_slope"]


_MAX_ITERATIONS = 100
_SPEED_STEP = 1e-7
"""Relative step of the central difference in speed for Newton's derivative [-]."""
_GUESS_WIDTH = 1e-4
"""Half-width of the bracket tried around a guess, relative to the guess [-]."""
_INPUT_STEP = 1e-6
"""Step of the central differences in the inputs ``d``, ``w_t``, ``w_c``, ``F_1``, relative to their scale [-]."""


def _condition(problem: Problem, inputs: CourseInputs, speed: FloatArray, multiplier: float) -> FloatArray:
    return speed**2 * problem.resistance_speed_derivative(inputs, speed) - multiplier


def _take(inputs: CourseInputs, index: NDArray[np.intp]) -> CourseInputs:
    """The inputs at some of their points (scalar entries are kept)."""
    shape = inputs.distance_m.shape
    taken = {}
    for item in fields(inputs):
        value = getattr(inputs, item.name)
        taken[item.name] = value[index] if np.shape(value) == shape else value
    return CourseInputs(**taken)


def cruise_speed(
    problem: Problem, inputs: CourseInputs, multiplier_w: float, guess_mps: FloatArray | None = None
) -> FloatArray:
    r"""Solve the cruise condition :math:`v^2 \partial R/\partial v = \lambda` for the speed [m/s].

    The root is sought above ``max(w_t, 0)`` -- the rider faster than the
    air along the route -- where the left side grows monotonically with ``v``.
    A safeguarded Newton iteration runs on all points at once, each point until
    its step falls to rounding.

    Parameters
    ----------
    problem : Problem
        The model.
    inputs : CourseInputs
        Inputs at the points [SI].
    multiplier_w : float
        The Lagrange multiplier ``lambda`` [W], positive.
    guess_mps : ndarray, optional
        Close guesses of the roots [m/s]; where a narrow bracket around a guess
        holds the root, Newton's iteration starts there.

    Raises
    ------
    NotAdmissibleError
        Where a tail wind faster than the rider leaves no such root.
    """
    lo = np.maximum(inputs.wind_tail_mps, 0.0) * np.ones(inputs.distance_m.shape)
    beyond = _condition(problem, inputs, lo, multiplier_w) > 0.0
    if np.any(beyond):
        i = int(np.argmax(beyond))
        raise NotAdmissibleError(
            "no cruise speed faster than the tail wind solves the cruise condition at "
            f"{inputs.distance_m[i]:.0f} m (multiplier {multiplier_w:g} W)",
            float(inputs.distance_m[i]),
        )
    lo, hi, start = _bracket(problem, inputs, multiplier_w, lo, guess_mps)
    return _newton(problem, inputs, multiplier_w, lo, hi, start)


def cruise_speed_at(problem: Problem, distance_m: float, multiplier_w: float, guess_mps: float | None = None) -> float:
    r"""The root of the cruise condition :math:`v^2 \partial R/\partial v = \lambda` at one point [m/s], on floats.

    As :func:`cruise_speed` (the root above ``max(w_t, 0)``, where the left side grows
    with ``v``), by Brent's method to rounding; for uniform problems, where one root
    holds everywhere. Where a narrow bracket around ``guess_mps`` holds the root
    (:data:`_GUESS_WIDTH`), Brent's method starts from it. The bracket is found on
    floats here, the root in it by :func:`~optivelo.engines.exact.root_kernel.cruise_root`
    (scipy's steps compiled, the same root to the bit; scipy's own where that does not converge).
    """
    resistance = problem.resistance
    tail, cross = (wind.at(distance_m) for wind in problem.wind_fields)
    d = resistance.drag_coefficient_kg_per_m.at(distance_m)
    slope = resistance.rolling_force_speed_slope_n_s_per_m.at(distance_m) if resistance.has_speed_dependent_rolling \
        else 0.0

    def condition(v: float) -> float:  # Problem.point_resistance_speed_derivative, the inputs looked up once
        return v * v * (dynamics.drag_force_speed_derivative(d, v, tail, cross) + slope) - multiplier_w

    def root(lo: float, hi: float) -> float:
        from optivelo.engines.exact.root_kernel import CONVERGED, cruise_root

        speed, status = cruise_root(d, tail, cross, slope, multiplier_w, 0.5, lo, hi, *_BRENT)
        if status == CONVERGED:
            return float(speed)
        from optivelo.engines.exact.roots import brentq

        return float(brentq(condition, lo, hi, xtol=_BRENT[0], rtol=_BRENT[1], maxiter=_BRENT[2]))

    lo = max(tail, 0.0)
    if guess_mps is not None:
        below, above = guess_mps * (1.0 - _GUESS_WIDTH), guess_mps * (1.0 + _GUESS_WIDTH)
        if below > lo and condition(below) < 0.0 < condition(above):
            return root(below, above)
    if condition(lo) > 0.0:
        inputs = problem.inputs(np.array([distance_m]))
        return float(cruise_speed(problem, inputs, multiplier_w)[0])  # raises, naming the point
    hi = lo + 1.0
    for _ in range(_MAX_ITERATIONS):
        if condition(hi) >= 0.0:
            break
        lo, hi = hi, 2.0 * hi
    return root(lo, hi)


_BRENT = (1e-300, 4 * float(np.finfo(float).eps), 200)
"""Brent's ``xtol`` [m/s], ``rtol`` [-] and ``maxiter`` for :func:`cruise_speed_at`: to rounding."""


def _bracket(
    problem: Problem, inputs: CourseInputs, multiplier: float, lo: FloatArray, guess: FloatArray | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Speeds ``lo < hi`` around the root and a first iterate between them [m/s]."""
    hi = lo + 1.0
    held = np.zeros(lo.shape, dtype=bool)
    if guess is not None:
        below, above = guess * (1.0 - _GUESS_WIDTH), guess * (1.0 + _GUESS_WIDTH)
        held = (
            (below > lo)
            & (_condition(problem, inputs, below, multiplier) < 0.0)
            & (_condition(problem, inputs, above, multiplier) > 0.0)
        )
        lo, hi = np.where(held, below, lo), np.where(held, above, hi)
    for _ in range(_MAX_ITERATIONS):
        if np.all(held):
            break
        short = ~held & (_condition(problem, inputs, hi, multiplier) < 0.0)
        if not np.any(short):
            break
        hi = np.where(short, 2.0 * hi, hi)
    start = 0.5 * (lo + hi) if guess is None else np.where(held, guess, 0.5 * (lo + hi))
    return lo, hi, start


def _newton(
    problem: Problem, inputs: CourseInputs, multiplier: float, lo: FloatArray, hi: FloatArray, speed: FloatArray
) -> FloatArray:
    """Safeguarded Newton on the points not yet converged, bisecting where a step leaves the bracket [m/s]."""
    speed = speed.copy()
    active = np.arange(speed.size)
    here, lo, hi = inputs, lo.copy(), hi.copy()
    for _ in range(_MAX_ITERATIONS):
        v = speed[active]
        value = _condition(problem, here, v, multiplier)
        lo = np.where(value < 0.0, v, lo)
        hi = np.where(value > 0.0, v, hi)
        h = _SPEED_STEP * v
        slope = (_condition(problem, here, v + h, multiplier) - _condition(problem, here, v - h, multiplier)) / (
            2.0 * h
        )
        newton = v - value / np.where(slope > 0.0, slope, np.inf)
        update = np.where((newton >= lo) & (newton <= hi), newton, 0.5 * (lo + hi))
        speed[active] = update
        going = (np.abs(update - v) > 4e-16 * v) & (value != 0.0)
        if not np.any(going):
            break
        keep = np.flatnonzero(going)
        active, lo, hi = active[keep], lo[keep], hi[keep]
        here = _take(here, keep)
    return speed


def cruise_speed_slope(
    problem: Problem, distance_m: FloatArray, speed_mps: FloatArray, multiplier_w: float
) -> FloatArray:
    r"""Slope ``dV/dx`` of the cruise arc [1/s] by implicit differentiation of the cruise condition.

    .. math:: \frac{dV}{dx} = -\frac{\partial G/\partial x}{\partial G/\partial v},
              \qquad G = v^2 \frac{\partial R}{\partial v} - \lambda

    ``G`` depends on ``x`` only through the inputs ``d``, ``w_t``, ``w_c`` and
    ``F_1``, so :math:`\partial G/\partial x = \sum_k \partial G/\partial u_k \, u_k'(x)`
    with the fields' own derivatives ``u_k'`` (exact for interpolated samples,
    also at their knots) and :math:`\partial G/\partial u_k` by central
    differences in the input value, where ``G`` is smooth.
    Zero wherever ``d``, ``F_1`` and the wind are locally constant.
    """
    x = np.asarray(distance_m, dtype=float)
    if problem.is_uniform:
        return np.zeros_like(x)
    v = np.asarray(speed_mps, dtype=float)
    here = problem.inputs(x)
    g_x = np.zeros_like(x)
    for name, field, scale in _varying_inputs(problem, v):
        value = getattr(here, name) * np.ones_like(x)
        step = _INPUT_STEP * np.maximum(np.abs(value), scale)
        ahead = replace(here, **{name: value + step})
        behind = replace(here, **{name: value - step})
        g_u = _condition(problem, ahead, v, multiplier_w) - _condition(problem, behind, v, multiplier_w)
        g_x += g_u / (2.0 * step) * field.derivative(x)
    h = _SPEED_STEP * v
    g_v = (_condition(problem, here, v + h, multiplier_w) - _condition(problem, here, v - h, multiplier_w)) / (2.0 * h)
    return -g_x / g_v


def _varying_inputs(problem: Problem, speed: FloatArray) -> list[tuple[str, Field, FloatArray | float]]:
    """The inputs of the cruise condition that vary along the course: name, field and a scale for the step."""
    tail, cross = problem.wind_fields
    resistance = problem.resistance
    candidates: list[tuple[str, Field, FloatArray | float]] = [
        ("drag_coefficient_kg_per_m", resistance.drag_coefficient_kg_per_m, 0.0),
        ("wind_tail_mps", tail, np.maximum(np.abs(speed), 1.0)),
        ("wind_cross_mps", cross, np.maximum(np.abs(speed), 1.0)),
        ("rolling_force_speed_slope_n_s_per_m", resistance.rolling_force_speed_slope_n_s_per_m, 1e-3),
    ]
    return [(name, field, scale) for name, field, scale in candidates if not field.is_constant]
