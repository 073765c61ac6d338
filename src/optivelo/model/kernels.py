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
from typing import Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.budget import timer_armed, timer_held
from optivelo.errors import BudgetExceededError
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.model.rider import PowerTable, Rider

__all__ = [
    "INPUT_COLUMNS",
    "InputTables",
    "compile_inlined",
    "compile_kernel",
    "input_rows",
    "input_tables",
    "load_compiler",
    "max_power",
    "max_power_slope",
    "power_table",
    "sorted_positions",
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


def load_compiler() -> None:
    """Set numba's compiler up now, as loading the first compiled kernel from the cache would.

    The first kernel a process loads from numba's cache sets up numba's target
    context (its typing and lowering registries, and scipy.linalg for its BLAS):
    0.17 s of processor time on the 41 km Edge 810 plan, where each later kernel
    loads in 3-20 ms. Called where the process would otherwise wait (``optivelo
    plan`` while its child reads the course file), that time is spent in the
    wait, off the command's path. Loads one trivial kernel; nothing without numba.
    """
    _identity(0.0)


@compile_kernel
def _identity(value: float) -> float:
    """``value``: a kernel of no work, for :func:`load_compiler`."""
    return value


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
    row = [0.0] * len(INPUT_COLUMNS)  # the constants, and the power setting: written in one pass
    row[6] = power_setting
    varying = []
    fields = (resistance.drag_coefficient_kg_per_m, tail, cross, resistance.rolling_force_n, slope)
    for column, field in enumerate(fields):
        if field is not None:  # each field once, a constant one without evaluating it on the array
            if field.constant_value is not None:
                row[column] = field.constant_value
            else:
                varying.append((column, field))
    rows = np.empty((x.size, len(INPUT_COLUMNS)))
    rows[:] = row
    for column, field in varying:
        rows[:, column] = field(x)
    rows[:, 5] = problem.rider.mass_kg * problem.gravity_mps2 * problem.course.grade(x)
    return rows


class InputTables(NamedTuple):
    """The inputs' fields as data for the kernels (:func:`input_tables`, :func:`table_rows`).

    Column ``c`` of :data:`INPUT_COLUMNS` (``c < 6``) is ``constants[c]`` where it has no
    pieces, else the piecewise cubic on ``knots[knot_offsets[c]:knot_offsets[c + 1]]`` [m]
    with the coefficients ``coefficients[piece_offsets[c]:piece_offsets[c + 1]]``
    (highest first); column 5 is ``weight_n`` times the elevation's slope.
    """

    constants: FloatArray
    knots: FloatArray
    coefficients: FloatArray
    knot_offsets: NDArray[np.int64]
    piece_offsets: NDArray[np.int64]
    weight_n: float


def input_tables(problem: Problem) -> InputTables | None:
    """The fields of :func:`input_rows` as :class:`InputTables`, or ``None`` if one is neither constant nor sampled.

    Sampled fields (:meth:`~optivelo.model.fields.Field.from_samples`) keep their
    PCHIP's pieces; the elevation's slope is the derivative's pieces, as scipy forms them.
    """
    resistance = problem.resistance
    tail, cross = problem.wind_fields
    slope = resistance.rolling_force_speed_slope_n_s_per_m if resistance.has_speed_dependent_rolling else None
    fields = (resistance.drag_coefficient_kg_per_m, tail, cross, resistance.rolling_force_n, slope,
              problem.course.elevation_m)
    constants = np.zeros(6)
    knots: list[FloatArray] = []
    pieces: list[FloatArray] = []
    for column, field in enumerate(fields):
        if field is None or field.constant_value is not None:
            constants[column] = 0.0 if field is None or column == 5 else field.constant_value
            knots.append(np.empty(0))
            pieces.append(np.empty((0, 4)))
            continue
        table = _cubic(field, derivative=column == 5)
        if table is None:
            return None
        knots.append(table[0])
        pieces.append(table[1])
    return InputTables(
        constants,
        np.concatenate(knots),
        np.ascontiguousarray(np.concatenate(pieces)),
        np.cumsum([0] + [k.size for k in knots]).astype(np.int64),
        np.cumsum([0] + [p.shape[0] for p in pieces]).astype(np.int64),
        problem.rider.mass_kg * problem.gravity_mps2,
    )


def _cubic(field: Field, derivative: bool) -> tuple[FloatArray, FloatArray] | None:
    """A sampled field's knots [m] and cubic pieces (highest first); its derivative's, padded with a zero, if asked."""
    if field.cubic is None:
        return None
    knots, coefficients = field.cubic
    if not derivative:
        return knots, coefficients
    slope = coefficients[:, :3] * np.array([3.0, 2.0, 1.0])  # scipy's PPoly.derivative
    return knots, np.hstack((np.zeros((slope.shape[0], 1)), slope))


@compile_kernel
def _table_value(x: float, column: int, tables_knots: FloatArray, coefficients: FloatArray,
                 knot_offsets: NDArray[np.int64], piece_offsets: NDArray[np.int64], held: bool) -> float:
    """Column ``column``'s piecewise cubic at ``x`` [m], as scipy's ``PPoly`` evaluates it.

    ``held``: the end values beyond the ends (a field); else zero there (the elevation's slope).
    """
    knots = tables_knots[knot_offsets[column]:knot_offsets[column + 1]]
    lo, hi = knots[0], knots[-1]
    if not (lo <= x <= hi):
        if not held:
            return 0.0
        x = min(max(x, lo), hi)
    n = knots.size
    i = n - 2 if x == hi else np.searchsorted(knots, x, side="right") - 1
    c = coefficients[piece_offsets[column] + i]
    s = x - knots[i]
    result, z = 0.0, 1.0
    for k in range(4):  # scipy's evaluate_poly1: the lowest power first
        result = result + c[3 - k] * z * 1.0
        if k < 3:
            z *= s
    return result


@compile_kernel
def table_rows(distance_m: FloatArray, constants: FloatArray, knots: FloatArray, coefficients: FloatArray,
               knot_offsets: NDArray[np.int64], piece_offsets: NDArray[np.int64], weight_n: float,
               out: FloatArray) -> None:
    """:func:`input_rows` at distances [m] from :class:`InputTables`' fields into ``out`` (columns 0 to 5 only)."""
    for j in range(distance_m.size):
        x = distance_m[j]
        for column in range(6):
            if knot_offsets[column + 1] == knot_offsets[column]:
                out[j, column] = constants[column]
            else:
                value = _table_value(x, column, knots, coefficients, knot_offsets, piece_offsets, column != 5)
                out[j, column] = weight_n * value if column == 5 else value


def power_table(rider: Rider) -> tuple[FloatArray, FloatArray] | None:
    """``N(v)`` as knots [m/s] and cubic coefficients, highest power first (see :func:`max_power`).

    ``None`` when ``N`` is a Python function of the speed rather than a number or a
    :class:`~optivelo.model.rider.PowerTable`: the kernels cannot call it.
    """
    most = rider.max_power_w
    if isinstance(most, PowerTable):
        return np.asarray(most.speed_mps, dtype=float), most.cubic.coefficients
    if callable(most):
        return None
    return np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0, float(most)]])


@compile_kernel
def max_power(speed_mps: float, knots: FloatArray, coefficients: FloatArray) -> float:
    """``N(v)`` [W] from a piecewise cubic in ``v`` (PCHIP's coefficients, highest first), held beyond its ends.

    A constant ``N`` (one piece whose cubic is its constant term: a rider's ``max_power_w``
    a number) is that term, the cubic's value to the bit, without waiting for the speed:
    the chains of dependent stages of the integrators that call this are the shorter by it
    (the verification's RK4 ride of Fig. 3, 4,695 cells, 0.74 -> 0.61 ms).
    """
    constant = coefficients[0, 0] == 0.0 and coefficients[0, 1] == 0.0 and coefficients[0, 2] == 0.0
    if knots.size == 2 and constant and not math.isnan(speed_mps):
        return coefficients[0, 3]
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


_WALK = 16
"""Nodes :func:`sorted_positions` steps over one by one before it bisects the rest [-]."""


@compile_kernel
def sorted_positions(grid: FloatArray, x: FloatArray) -> NDArray[np.int64]:
    """``numpy.minimum(numpy.searchsorted(grid, x), grid.size - 1)`` for sorted ``x``, walking the grid once.

    The first node at or after each point, clipped to the last; each search starts where the
    one before ended, stepping over :data:`_WALK` nodes before it bisects. Points out of
    order (or NaN) are searched on their own, as numpy does.
    """
    n = grid.size
    last = n - 1
    out = np.empty(x.size, dtype=np.int64)
    j = 0
    for i in range(x.size):
        value = x[i]
        if math.isnan(value):  # NaN sorts last
            out[i] = last
            continue
        if j > 0 and grid[j - 1] >= value:  # out of order: from scratch
            j = np.searchsorted(grid, value)
        steps = 0
        while j < n and grid[j] < value and steps < _WALK:
            j += 1
            steps += 1
        if j < n and grid[j] < value:
            j += np.searchsorted(grid[j:], value)
        out[i] = min(j, last)
    return out
