"""The state equation (8) at one point, compiled: what the compiled integrators (engines, verification) share.

Each integrator evaluates the model's inputs along the course beforehand (on arrays,
one row of :data:`INPUT_COLUMNS` per point) and calls :func:`speed_rate` and
:func:`max_power` at its stages. The functions are compiled by numba
(``@njit(cache=True)``: compiled once, then loaded from the cache) when numba is
installed, and run as plain Python without it. Import this module only where it
is used: numba takes a while to load.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any, TypeVar

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.budget import timer_armed, timer_held
from optivelo.errors import BudgetExceededError
from optivelo.model.problem import Problem
from optivelo.model.rider import PowerTable, Rider

__all__ = [
    "INPUT_COLUMNS",
    "compile_inlined",
    "compile_kernel",
    "input_rows",
    "max_power",
    "max_power_slope",
    "power_table",
    "speed_rate",
]

_F = TypeVar("_F", bound=Callable[..., Any])

INPUT_COLUMNS = ("drag_kg_per_m", "tail_mps", "cross_mps", "rolling_n", "rolling_slope_n_s_per_m", "weight_n",
                 "power_setting", "brake_n")
"""The inputs at each point: ``d``, the wind's tail and cross components, ``F_0``, ``F_1``,
``m g h'``, the power setting ``eta`` and the brake force ``B`` [SI units]."""


def compile_kernel(function: _F) -> _F:
    """``numba.njit(cache=True)`` when numba is installed, else the function itself.

    A call from Python is held from the time budget's timer
    (:func:`~optivelo.budget.timer_held`): a budget spent during it ends the work as
    the call returns. Calls from other kernels are compiled calls, untouched.
    """
    return _compiled(function, {})


def compile_inlined(function: _F) -> _F:
    """:func:`compile_kernel` with ``inline="always"``: the kernels that call it take its body into their own.

    For the small functions of an integrator's stages: numba then optimises the
    caller's loop over them as one (the re-simulation's RK4 cell is 15 % faster so).
    """
    return _compiled(function, {"inline": "always"})


def _compiled(function: _F, options: dict[str, Any]) -> _F:
    """``function`` compiled by numba's held dispatcher with the target options ``options``, cached on disk."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a core dependency
        return function
    if getattr(numba.config, "DISABLE_JIT", False):  # as njit does
        return function
    targetoptions = {"nopython": True, "boundscheck": None, **options}
    compiled = _held_dispatcher()(py_func=function, locals={}, targetoptions=targetoptions)
    compiled.enable_caching()  # what njit(cache=True) builds, but for the dispatcher's class
    return compiled


@cache
def _held_dispatcher() -> type:
    """Numba's dispatcher of ``njit``, its calls from Python held from the budget's timer."""
    from numba.core.registry import CPUDispatcher

    class HeldDispatcher(CPUDispatcher):
        def __call__(self, *args: Any, **kwargs: Any) -> Any:
            if not timer_armed():
                return super().__call__(*args, **kwargs)
            try:
                with timer_held():
                    return super().__call__(*args, **kwargs)
            except SystemError as error:  # the timer's signal taken by another thread: its handler ran in the call
                budget = _budget_error(error)
                if budget is None:
                    raise
                raise budget from None

    return HeldDispatcher


def _budget_error(error: SystemError) -> BudgetExceededError | None:
    """The budget's error that ``error`` wraps, if it wraps one.

    The timer's signal is blocked in the calling thread only: where another thread of
    the process takes it, Python runs the handler at its next chance in the main
    thread, which may be inside numba's own Python code during the call, and numba
    then wraps the budget's error in a :class:`SystemError`.
    """
    cause: BaseException | None = error
    while cause is not None:
        if isinstance(cause, BudgetExceededError):
            return cause
        cause = cause.__cause__
    return None


def input_rows(problem: Problem, distance_m: FloatArray, power_setting: float = 1.0) -> FloatArray:
    """The inputs of :data:`INPUT_COLUMNS` at distances [m] (``Problem.inputs``' fields), shape ``(n, 8)``, no brake.

    Parameters
    ----------
    problem : Problem
        The model.
    distance_m : ndarray
        Where [m], one-dimensional.
    power_setting : float
        ``eta`` [-] in every row.
    """
    x = np.asarray(distance_m, dtype=float)
    resistance = problem.resistance
    tail, cross = problem.wind_fields
    slope = resistance.rolling_force_speed_slope_n_s_per_m if resistance.has_speed_dependent_rolling else None
    rows = np.zeros((x.size, len(INPUT_COLUMNS)))
    fields = (resistance.drag_coefficient_kg_per_m, tail, cross, resistance.rolling_force_n, slope)
    for column, field in enumerate(fields):
        if field is not None:  # each field once, a constant one without evaluating it on the array
            rows[:, column] = field.constant_value if field.constant_value is not None else field(x)
    rows[:, 5] = problem.rider.mass_kg * problem.gravity_mps2 * problem.course.grade(x)
    rows[:, 6] = power_setting
    return rows


def power_table(rider: Rider) -> tuple[FloatArray, FloatArray] | None:
    """``N(v)`` as knots [m/s] and cubic coefficients, highest power first (see :func:`max_power`).

    ``None`` when ``N`` is a Python function of the speed rather than a number or a
    :class:`~optivelo.model.rider.PowerTable`: the kernels cannot call it.
    """
    most = rider.max_power_w
    if isinstance(most, PowerTable):
        from scipy.interpolate import PchipInterpolator  # here: scipy.interpolate takes a while to load

        interpolant = PchipInterpolator(most.speed_mps, most.power_w)
        return np.asarray(most.speed_mps, dtype=float), np.ascontiguousarray(interpolant.c.T, dtype=float)
    if callable(most):
        return None
    return np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0, float(most)]])


@compile_kernel
def max_power(speed_mps: float, knots: FloatArray, coefficients: FloatArray) -> float:
    """``N(v)`` [W] from a piecewise cubic in ``v`` (PCHIP's coefficients, highest first), held beyond its ends."""
    v = min(max(speed_mps, knots[0]), knots[-1])
    i = 0
    hi = knots.size - 2
    while i < hi and v >= knots[i + 1]:  # tables are short: a linear scan
        i += 1
    t = v - knots[i]
    c = coefficients[i]
    return ((c[0] * t + c[1]) * t + c[2]) * t + c[3]


@compile_kernel
def max_power_slope(speed_mps: float, knots: FloatArray, coefficients: FloatArray) -> float:
    """``dN/dv`` [W s/m] of :func:`max_power`'s piecewise cubic; zero beyond its ends, where ``N`` is held."""
    if speed_mps < knots[0] or speed_mps > knots[-1]:
        return 0.0
    i = 0
    hi = knots.size - 2
    while i < hi and speed_mps >= knots[i + 1]:
        i += 1
    t = speed_mps - knots[i]
    c = coefficients[i]
    return (3.0 * c[0] * t + 2.0 * c[1]) * t + c[2]


@compile_kernel
def speed_rate(v: float, row: FloatArray, mass_kg: float, power_w: float) -> tuple[float, float, float]:
    """``dv/dx`` [1/s] (eq. 8), with the drag [N] (eq. 5a, projected) and the rolling resistance [N] at one point."""
    relative = v - row[1]
    drag = row[0] * math.sqrt(relative * relative + row[2] * row[2]) * relative
    rolling = row[3] + row[4] * v
    return (power_w / v - drag - rolling - row[5] - row[7]) / (mass_kg * v), drag, rolling
