r"""The verification's integrator: classical Runge-Kutta (RK4) steps with step doubling, cell by cell.

The state equation (8) with the rates of eqs. 10 and 11 and the work against drag
and rolling resistance, ``d(v, t, E, W_D, W_F)/dx``, is integrated over cells
``[a, a + h]`` whose inputs have been evaluated beforehand at the five points
``a + h (0, 1/4, 1/2, 3/4, 1)``: one RK4 step over the cell and two over its
halves, the difference (divided by 15, Richardson) estimating the local error of
the two half steps, which are kept. Only the speed couples the equations, so the
four quadratures follow the speed's stages.

From a standing start the state equation in distance is singular (``1/v`` at
``v = 0``): :func:`launch` rides the first metres with the speed as the variable
of integration instead,

.. math:: \frac{d}{dv}(x, t, E, W_D, W_F) = \frac{m}{P - R v}\,\bigl(v^2,\ v,\ P v,\ D v^2,\ F v^2\bigr),

regular at ``v = 0`` wherever the rider accelerates (``P > R v``; from standing
``t = m v^2 / 2P + O(v^3)``): classical RK4 steps of a fixed width in ``v``, cut
where ``x`` reaches a node. The position of each stage is
only known once the step is taken, so the inputs at the stages are given by the
caller, and each stage's position is handed back: the caller evaluates the inputs
there and rides again until the positions it evaluated are the positions ridden.

Compiled by numba as :mod:`optivelo.model.kernels` is; :data:`python_ride_cells`
and :data:`python_launch` are the plain loops, the references the compiled ones
are tested against. Import this module only where it is used: numba takes a
while to load. A stage's ``N(v)`` is :func:`~optivelo.model.kernels.max_power`'s (a constant
one off the chain of dependent stages), taken into this module's compiled code: its on-disk
cache is this file's, so a change there is seen here once this file changes too.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_inlined, compile_kernel, max_power, speed_rate

__all__ = [
    "LAUNCHED",
    "MORE_ROWS",
    "NODE",
    "POINTS",
    "SLOW",
    "cell_points",
    "fill_rows",
    "launch",
    "launch_rates",
    "program_cells",
    "python_launch",
    "python_ride_cells",
    "ride_cells",
    "split_cells",
]

POINTS = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Where in a cell the inputs (``model.kernels.INPUT_COLUMNS``) are evaluated, as fractions of its width [-]."""
LAUNCHED, NODE, SLOW, MORE_ROWS = 0, 1, 2, 3
"""Why :func:`launch` stopped: at its end speed, at the last node, where the rider stops accelerating, or
short of rows of inputs."""
_BISECTIONS = 200
"""Most narrowings of the bracket of the step that is cut at a node (they stop once it is one float wide)."""
_CUT_ULPS = 4.0
"""A cut step ends this many units in the last place of the node's distance past it, at most [-]."""
_EPSILON = 2.220446049250313e-16
"""The unit in the last place of 1.0 (``numpy.finfo(float).eps``) [-]."""


@compile_inlined
def first_stage(
    v: float, row: FloatArray, inverse_mass: float, knots: FloatArray, coefficients: FloatArray
) -> tuple[float, float, float, float]:
    """The rate ``dv/dx`` [1/s], the power [W], the drag and the rolling resistance [N] at a step's first stage."""
    power = row[6] * max_power(v, knots, coefficients)
    k, drag, rolling = stage_rate(v, 1.0 / v, row, inverse_mass, power)
    return k, power, drag, rolling


@compile_inlined
def stage_rate(
    v: float, inverse: float, row: FloatArray, inverse_mass: float, power_w: float
) -> tuple[float, float, float]:
    """:func:`~optivelo.model.kernels.speed_rate` with ``1/v`` [s/m] and ``1/m`` [1/kg] given: no division of its own.

    The caller's ``1/v`` is the one division on the chain of dependent stages.

    Without a cross wind the drag's ``sqrt(u^2 + w^2) u`` is ``|u| u``.
    """
    relative = v - row[1]
    cross = row[2]
    norm = abs(relative) if cross == 0.0 else math.sqrt(relative * relative + cross * cross)
    drag = row[0] * norm * relative
    rolling = row[3] + row[4] * v
    return (power_w * inverse - drag - rolling - row[5] - row[7]) * (inverse * inverse_mass), drag, rolling


@compile_inlined
def rk4_step(
    v: float,
    h: float,
    rows: FloatArray,
    where: NDArray[np.int_],
    first: int,
    stride: int,
    inverse_mass: float,
    knots: FloatArray,
    coefficients: FloatArray,
    stall_mps: float,
    start: tuple[float, float, float, float],
) -> tuple[float, float, float, float, float, bool]:
    """One RK4 step of width ``h`` [m] from the cell's point ``first``, its middle and end ``stride`` points further on.

    The cell's points are the rows ``where`` (five indices) of the table ``rows``.

    ``start`` is :func:`first_stage` at ``v`` and the point ``first`` (shared by the
    step over a cell and the first of its half steps). Returns the speed at the end
    [m/s], the increments of ``t`` [s], ``E``, ``W_D``, ``W_F`` [J], and whether a
    stage fell below ``stall_mps``.
    """
    dt = de = dd = df = 0.0
    k_prev = 0.0
    dv = 0.0
    for stage in range(4):
        point = first + stride * (0 if stage == 0 else (1 if stage < 3 else 2))
        speed = v if stage == 0 else v + (0.5 if stage < 3 else 1.0) * h * k_prev
        if not speed >= stall_mps:
            return v, 0.0, 0.0, 0.0, 0.0, True
        inverse = 1.0 / speed
        if stage == 0:
            k, power, drag, rolling = start
        else:
            row = rows[where[point]]
            power = row[6] * max_power(speed, knots, coefficients)
            k, drag, rolling = stage_rate(speed, inverse, row, inverse_mass, power)
        weight = 1.0 if stage in (0, 3) else 2.0
        dv += weight * k
        dt += weight * inverse
        de += weight * power * inverse
        dd += weight * drag
        df += weight * rolling
        k_prev = k
    s = h / 6.0
    return v + s * dv, s * dt, s * de, s * dd, s * df, False


@compile_inlined
def rk4_step_and_half(
    v: float,
    h: float,
    rows: FloatArray,
    where: NDArray[np.int_],
    inverse_mass: float,
    knots: FloatArray,
    coefficients: FloatArray,
    stall_mps: float,
    start: tuple[float, float, float, float],
) -> tuple[float, float, float, float, float, float, float, float, float, float, bool]:
    """:func:`rk4_step` over the whole cell and over its first half, side by side, to the bit as one after the other.

    The two steps start from the same stage and do not depend on each other: taken
    in one loop, the processor overlaps their chains of dependent stages. Returns
    the whole step's speed and increments, the half step's, and whether a stage of
    either fell below ``stall_mps``.
    """
    half = 0.5 * h
    whole_t = whole_e = whole_d = whole_f = whole_v = 0.0
    half_t = half_e = half_d = half_f = half_v = 0.0
    whole_k = half_k = 0.0
    for stage in range(4):
        fraction = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
        whole_speed = v if stage == 0 else v + fraction * h * whole_k
        half_speed = v if stage == 0 else v + fraction * half * half_k
        if not (whole_speed >= stall_mps and half_speed >= stall_mps):
            return v, 0.0, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 0.0, True
        whole_inverse = 1.0 / whole_speed
        half_inverse = 1.0 / half_speed
        if stage == 0:
            k, power, drag, rolling = start
            k2, power2, drag2, rolling2 = start
        else:
            row = rows[where[2 if stage < 3 else 4]]
            power = row[6] * max_power(whole_speed, knots, coefficients)
            k, drag, rolling = stage_rate(whole_speed, whole_inverse, row, inverse_mass, power)
            row2 = rows[where[1 if stage < 3 else 2]]
            power2 = row2[6] * max_power(half_speed, knots, coefficients)
            k2, drag2, rolling2 = stage_rate(half_speed, half_inverse, row2, inverse_mass, power2)
        weight = 1.0 if stage in (0, 3) else 2.0
        whole_v += weight * k
        whole_t += weight * whole_inverse
        whole_e += weight * power * whole_inverse
        whole_d += weight * drag
        whole_f += weight * rolling
        whole_k = k
        half_v += weight * k2
        half_t += weight * half_inverse
        half_e += weight * power2 * half_inverse
        half_d += weight * drag2
        half_f += weight * rolling2
        half_k = k2
    s = h / 6.0
    r = half / 6.0
    return (v + s * whole_v, s * whole_t, s * whole_e, s * whole_d, s * whole_f,
            v + r * half_v, r * half_t, r * half_e, r * half_d, r * half_f, False)  # fmt: skip


@compile_kernel
def ride_cells(
    widths_m: FloatArray,
    table: FloatArray,
    index: NDArray[np.int_],
    mass_kg: float,
    start_speeds_mps: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    stall_mps: float,
    rtol: float,
) -> tuple[FloatArray, FloatArray, int]:
    """Integrate the state over consecutive cells from ``(v_A, 0, 0, 0, 0)``.

    A cell with a start speed of its own starts from it instead of where the cell
    before ends: a ride of some cells only, for their error estimates.

    Parameters
    ----------
    widths_m : ndarray
        Cell widths ``h`` [m], shape ``(n,)``.
    table : ndarray
        Rows of the inputs of ``model.kernels.INPUT_COLUMNS``, shape ``(r, 8)``.
    index : ndarray
        The rows of ``table`` at the :data:`POINTS` of each cell, shape ``(n, 5)``: cells end to
        end share the rows where one ends and the next starts, so the inputs are evaluated
        and held once per point, not spread over the cells.
    mass_kg : float
        ``m`` [kg].
    start_speeds_mps : ndarray
        The speed at the start of each cell [m/s], shape ``(n,)``: ``v_A`` first,
        ``nan`` where the cell starts where the one before ends.
    knots, coefficients : ndarray
        ``N(v)`` as for :func:`max_power`.
    stall_mps : float
        A stage below this speed [m/s] stops the ride.
    rtol : float
        Relative tolerance of each cell's local error [-].

    Returns
    -------
    states : ndarray
        ``(v, t, E, W_D, W_F)`` at the end of each cell, shape ``(n, 5)`` (rows from the stall on undefined).
    errors : ndarray
        Each cell's local error estimate over its tolerance [-]: at most 1 is accurate enough.
    stalled : int
        The cell where the ride stalled, or -1.
    """
    n = widths_m.size
    inverse_mass = 1.0 / mass_kg
    states = np.zeros((n, 5))
    errors = np.zeros(n)
    v, t, e, d, f = start_speeds_mps[0], 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        if not math.isnan(start_speeds_mps[i]):
            v = start_speeds_mps[i]
        h = widths_m[i]
        where = index[i]
        if not v >= stall_mps:
            return states, errors, i
        start = first_stage(v, table[where[0]], inverse_mass, knots, coefficients)
        vc, tc, ec, dc, fc, vm, t1, e1, d1, f1, low = rk4_step_and_half(
            v, h, table, where, inverse_mass, knots, coefficients, stall_mps, start
        )
        if low or not vm >= stall_mps:
            return states, errors, i
        middle = first_stage(vm, table[where[2]], inverse_mass, knots, coefficients)
        vf, t2, e2, d2, f2, low2 = rk4_step(
            vm, 0.5 * h, table, where, 2, 1, inverse_mass, knots, coefficients, stall_mps, middle
        )
        if low2:
            return states, errors, i
        tf, ef, df_, ff = t1 + t2, e1 + e2, d1 + d2, f1 + f2
        errors[i] = max(
            abs(vf - vc) / (rtol * abs(vf) + 1e-14),
            abs(tf - tc) / (rtol * abs(tf) + 1e-14),
            abs(ef - ec) / (rtol * abs(ef) + 1e-9),
            abs(df_ - dc) / (rtol * abs(df_) + 1e-9),
            abs(ff - fc) / (rtol * abs(ff) + 1e-9),
        ) / 15.0
        v, t, e, d, f = vf, t + tf, e + ef, d + df_, f + ff
        states[i, 0] = v
        states[i, 1] = t
        states[i, 2] = e
        states[i, 3] = d
        states[i, 4] = f
    return states, errors, -1


@compile_inlined
def launch_rates(
    v: float, row: FloatArray, mass_kg: float, knots: FloatArray, coefficients: FloatArray
) -> tuple[float, float, float, float, float]:
    """``d(x, t, E, W_D, W_F)/dv`` at the speed ``v`` [m/s]; ``dx/dv = 1 / (dv/dx)`` of eq. (8).

    All ``nan`` where the rider does not accelerate (``P <= R v``), zero at ``v = 0`` where the push is positive.
    """
    power = row[6] * max_power(v, knots, coefficients)
    if v > 0.0:
        k, drag, rolling = speed_rate(v, row, mass_kg, power)
        if k > 0.0:
            dx = 1.0 / k
            return dx, dx / v, power * dx / v, drag * dx, rolling * dx
    elif power > 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    return math.nan, math.nan, math.nan, math.nan, math.nan


@compile_inlined
def launch_step(
    v: float,
    h: float,
    state: tuple[float, float, float, float, float],
    rows: FloatArray,
    positions: FloatArray,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
) -> tuple[float, float, float, float, float]:
    """One RK4 step of width ``h`` [m/s] from the speed ``v`` of ``(x, t, E, W_D, W_F)``, stage inputs ``rows``.

    Writes the position [m] of each of the four stages into ``positions``; ``nan``
    where a stage does not accelerate.
    """
    x = state[0]
    s0 = s1 = s2 = s3 = s4 = 0.0  # the weighted sums of the five rates (no array: this is the launch's inner loop)
    dx = 0.0
    for stage in range(4):
        fraction = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
        positions[stage] = x + fraction * h * dx
        rates = launch_rates(v + fraction * h, rows[stage], mass_kg, knots, coefficients)
        if not rates[0] >= 0.0:
            positions[stage:] = x
            return math.nan, math.nan, math.nan, math.nan, math.nan
        weight = 1.0 if stage in (0, 3) else 2.0
        s0 += weight * rates[0]
        s1 += weight * rates[1]
        s2 += weight * rates[2]
        s3 += weight * rates[3]
        s4 += weight * rates[4]
        dx = rates[0]
    c = h / 6.0
    t, e, d, f = state[1:]
    return x + c * s0, t + c * s1, e + c * s2, d + c * s3, f + c * s4


@compile_kernel
def cut_width(
    v: float,
    width: float,
    reached_m: float,
    state: tuple[float, float, float, float, float],
    rows: FloatArray,
    positions: FloatArray,
    node_m: float,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
) -> float:
    """The width [m/s] of the step from ``v`` that ends at the node ``node_m`` [m], or a hair past it.

    The step of the whole ``width`` reaches ``reached_m >= node_m``. The bracket
    ``[0, width]`` of the width is narrowed by the Illinois method (regula falsi whose
    stale end has its value halved) on ``x(w) - node``, falling back on halving where a
    stage does not accelerate, until the step ends within :data:`_CUT_ULPS` units in the
    last place past the node or the bracket is one float wide. Its upper end, whose step
    reaches the node, is returned.
    """
    node = node_m
    tolerance = _CUT_ULPS * _EPSILON * abs(node)
    low, high = 0.0, width
    f_low, f_high = state[0] - node, reached_m - node  # f_low < 0 <= f_high
    excess = f_high
    side = 0
    for _ in range(_BISECTIONS):
        if excess <= tolerance:
            break
        middle = high - f_high * (high - low) / (f_high - f_low)
        if not low < middle < high:
            middle = 0.5 * (low + high)
            if not low < middle < high:
                break
        gap = launch_step(v, middle, state, rows, positions, mass_kg, knots, coefficients)[0] - node
        if gap >= 0.0:
            high, f_high, excess = middle, gap, gap
            if side == 1:
                f_low *= 0.5
            side = 1
        elif gap < 0.0:
            low, f_low = middle, gap
            if side == -1:
                f_high *= 0.5
            side = -1
        else:  # a stage does not accelerate: the lower end moves, its value unknown, and the next try halves
            low, f_low, f_high = middle, -math.inf, math.inf
            side = 0
    return high


@compile_kernel
def launch(
    steps: int,
    inputs: FloatArray,
    positions: FloatArray,
    row_cells: NDArray[np.int_],
    node_states: FloatArray,
    ends_m: FloatArray,
    mass_kg: float,
    start: tuple[float, float],
    end_speed_mps: float,
    knots: FloatArray,
    coefficients: FloatArray,
) -> tuple[tuple[float, float, float, float, float, float], int, int, int]:
    """Ride from ``start = (x_A [m], v_A [m/s])`` in ``steps`` equal steps of the speed up to ``end_speed_mps``.

    A step that would pass a node is cut there (:func:`cut_width`) and the
    rest of it taken as a step of its own: each row of ``inputs`` is one step taken.

    Parameters
    ----------
    steps : int
        The number of steps of the speed.
    inputs : ndarray
        The inputs of ``INPUT_COLUMNS`` at the four stages of each step taken, shape ``(r, 4, 8)``.
    positions : ndarray
        Filled with where each stage was [m], shape ``(r, 4)``.
    row_cells : ndarray
        Filled with the cell of each step taken, shape ``(r,)``.
    node_states : ndarray
        Filled with ``(x, v, t, E, W_D, W_F)`` at each node passed, shape ``(c, 6)``.
    ends_m : ndarray
        The cells' ends, the nodes [m], shape ``(c,)``.
    mass_kg : float
        ``m`` [kg].
    start : (float, float)
        ``x_A`` [m] and ``v_A`` [m/s].
    end_speed_mps : float
        The speed at which the launch ends [m/s].
    knots, coefficients : ndarray
        ``N(v)`` as for :func:`~optivelo.model.kernels.max_power`.

    Returns
    -------
    state : tuple
        ``(x, v, t, E, W_D, W_F)`` where it stopped.
    rows : int
        How many rows of ``inputs`` it rode (a last one that failed included).
    nodes : int
        How many nodes it passed.
    reason : int
        :data:`LAUNCHED` (at ``end_speed_mps``), :data:`SLOW` (the step to the next
        speed does not accelerate: ``state`` is where it starts), :data:`NODE` (the
        last node passed) or :data:`MORE_ROWS`.
    """
    x0, v0 = start
    h = (end_speed_mps - v0) / steps
    v = v0
    state = (x0, 0.0, 0.0, 0.0, 0.0)
    cell = 0
    row = 0
    j = 0
    while j < steps:
        if row == inputs.shape[0]:
            return (state[0], v, state[1], state[2], state[3], state[4]), row, cell, MORE_ROWS
        target = end_speed_mps if j == steps - 1 else v0 + (j + 1) * h
        width = target - v
        row_cells[row] = cell
        step = launch_step(v, width, state, inputs[row], positions[row], mass_kg, knots, coefficients)
        if not step[0] >= state[0]:
            return (state[0], v, state[1], state[2], state[3], state[4]), row + 1, cell, SLOW
        if step[0] >= ends_m[cell]:
            high = cut_width(v, width, step[0], state, inputs[row], positions[row], ends_m[cell], mass_kg, knots,
                             coefficients)  # fmt: skip
            step = launch_step(v, high, state, inputs[row], positions[row], mass_kg, knots, coefficients)
            v += high
            state = (ends_m[cell], step[1], step[2], step[3], step[4])
            node_states[cell, 0] = ends_m[cell]
            node_states[cell, 1] = v
            for i in range(1, 5):
                node_states[cell, i + 1] = state[i]
            cell += 1
            row += 1
            if cell == ends_m.size:
                return (state[0], v, state[1], state[2], state[3], state[4]), row, cell, NODE
            if high == width:
                j += 1
            continue
        state = step
        v = target
        j += 1
        row += 1
    return (state[0], v, state[1], state[2], state[3], state[4]), row, cell, LAUNCHED


@compile_kernel
def split_cells(
    start_m: FloatArray, end_m: FloatArray, width_m: FloatArray, parts: NDArray[np.int_]
) -> tuple[FloatArray, FloatArray, NDArray[np.int_], NDArray[np.bool_]]:
    """Each cell ``[a, b]``, ``h = b - a`` wide, split into ``n = parts`` equal cells, in order.

    The ``k``-th part ends at ``a + (k + 1) h / n`` [m], the last at ``b`` itself, and
    each starts where the one before ends, to the bit. Returns the new cells' starts and
    ends [m], each one's old cell, and whether it ends where its old cell ends.
    """
    total = 0
    for i in range(parts.size):
        total += parts[i]
    start = np.empty(total)
    end = np.empty(total)
    owner = np.empty(total, dtype=np.int64)
    last = np.empty(total, dtype=np.bool_)
    j = 0
    for i in range(parts.size):
        n = parts[i]
        for k in range(n):
            owner[j] = i
            last[j] = k == n - 1
            end[j] = end_m[i] if k == n - 1 else start_m[i] + (k + 1) * width_m[i] / n
            start[j] = start_m[i] if k == 0 else end[j - 1]
            j += 1
    return start, end, owner, last


@compile_inlined
def counted_at_or_below(sorted_values: FloatArray, x: float, guess: int) -> int:
    """How many of ``sorted_values`` are at or below ``x``: ``numpy.searchsorted(..., side="right")``.

    The search walks on from ``guess`` (for increasing ``x``), from the first value where
    ``guess`` is past the answer. One helper per side: a side given as an argument costs the
    walk a third of :func:`program_cells`' time.
    """
    k = guess
    if k > 0 and sorted_values[k - 1] > x:
        k = 0
    n = sorted_values.size
    while k < n and sorted_values[k] <= x:
        k += 1
    return k


@compile_inlined
def counted_below(sorted_values: FloatArray, x: float, guess: int) -> int:
    """How many of ``sorted_values`` are below ``x``: ``numpy.searchsorted(..., side="left")``.

    The search walks on from ``guess`` as :func:`counted_at_or_below`'s does.
    """
    k = guess
    if k > 0 and sorted_values[k - 1] >= x:
        k = 0
    n = sorted_values.size
    while k < n and sorted_values[k] < x:
        k += 1
    return k


@compile_inlined
def interpolated(x: float, xp: FloatArray, fp: FloatArray, guess: int) -> tuple[float, int]:
    """``numpy.interp(x, xp, fp)`` for one ``x``, as numpy computes it, searching from the interval ``guess`` on.

    Returns the value and the interval ``j`` (``xp[j] <= x < xp[j + 1]``) to start the next search from:
    increasing ``x`` walk the intervals once.
    """
    last = xp.size - 1
    if x < xp[0]:
        return fp[0], 0
    if x >= xp[last]:
        return (fp[last] if x == xp[last] or x > xp[last] else math.nan), guess
    j = guess if xp[guess] <= x else 0
    while xp[j + 1] <= x:
        j += 1
    if xp[j] == x:
        return fp[j], j
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if math.isnan(value):
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(value) and fp[j] == fp[j + 1]:
            value = fp[j]
    return value, j


@compile_kernel
def program_cells(
    start_m: FloatArray,
    end_m: FloatArray,
    knots_m: FloatArray,
    knot_margin_m: float,
    expected_m: FloatArray,
    expected_mps: FloatArray,
    speed_change: float,
    slowest_mps: float,
    max_split: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.int_], NDArray[np.bool_]]:
    """Each cell split at the knots inside it, then each part split as :func:`split_cells` by its speeds.

    A knot within ``knot_margin_m`` [m] of a cell's end does not split it. Each part
    ``[a, b]`` is then split into ``ceil(|v(b) - v(a)| / (speed_change max(min(v(a), v(b)),
    slowest_mps)))`` equal parts (1 to ``max_split``), ``v`` the expected speeds
    ``expected_mps`` [m/s] interpolated linearly between the distances ``expected_m`` [m]
    (none given: one part). In one pass what the two splits do one after the other, to the
    bit. Returns as :func:`split_cells` does, the old cell of each new one.
    """
    graded = expected_m.size > 0
    bound = start_m.size + knots_m.size
    piece_start, piece_end = np.empty(bound), np.empty(bound)
    piece_parts, piece_owner = np.empty(bound, dtype=np.int64), np.empty(bound, dtype=np.int64)
    piece_last = np.empty(bound, dtype=np.bool_)
    count = total = guess = first = past = 0
    vb = 0.0
    for i in range(start_m.size):  # the cells split at the knots inside, each part's number of equal parts
        first = counted_at_or_below(knots_m, start_m[i] + knot_margin_m, first)
        past = counted_below(knots_m, end_m[i] - knot_margin_m, max(past, first - 1))
        pieces = max(past - first, 0) + 1
        a = start_m[i]
        for k in range(pieces):
            b = end_m[i] if k == pieces - 1 else knots_m[first + k]
            n = 1
            if graded:
                if k == 0 and (i == 0 or a != end_m[i - 1]):
                    va, guess = interpolated(a, expected_m, expected_mps, guess)
                else:
                    va = vb  # where the part before ended: the same point, the same value
                vb, guess = interpolated(b, expected_m, expected_mps, guess)
                slowest = max(min(va, vb), slowest_mps)
                n = int(min(max(math.ceil(abs(vb - va) / (speed_change * slowest)), 1.0), max_split))
            piece_start[count], piece_end[count], piece_parts[count] = a, b, n
            piece_owner[count], piece_last[count] = i, k == pieces - 1
            count += 1
            total += n
            a = b
    start, end = np.empty(total), np.empty(total)
    owner, last = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.bool_)
    j = 0
    for c in range(count):  # each part split into its equal parts
        a, b, n = piece_start[c], piece_end[c], piece_parts[c]
        width = b - a
        for q in range(n):
            owner[j] = piece_owner[c]
            last[j] = piece_last[c] and q == n - 1
            end[j] = b if q == n - 1 else a + (q + 1) * width / n
            start[j] = a if q == 0 else end[j - 1]
            j += 1
    return start, end, owner, last


@compile_kernel
def cell_points(
    start_m: FloatArray, width_m: FloatArray, end_m: FloatArray
) -> tuple[FloatArray, NDArray[np.int_], bool]:
    """The distances [m] of the :data:`POINTS` of each cell, and each cell's rows of them, shape ``(n, 5)``.

    A point is ``a + h f`` for the fraction ``f``, the last the cell's end itself. Where
    each cell starts where the one before ends (the third value ``True``), the point
    they share is held once: ``4 n + 1`` points, cell ``i``'s from ``4 i`` on; else each
    cell's five points on their own.
    """
    n = start_m.size
    chained = n >= 2
    for i in range(n - 1):
        if end_m[i] != start_m[i + 1]:
            chained = False
            break
    stride = 4 if chained else 5
    points = np.empty(stride * n + (1 if chained else 0))
    index = np.empty((n, 5), dtype=np.int64)
    for i in range(n):
        for j in range(5):
            index[i, j] = stride * i + j
            if j < 4:
                points[stride * i + j] = start_m[i] + width_m[i] * (0.25 * j)
        if chained:
            if i == n - 1:
                points[4 * n] = end_m[i]
        else:
            points[5 * i + 4] = end_m[i]
    return points, index, chained


@compile_kernel
def fill_rows(
    out: FloatArray, constants: FloatArray, varying: NDArray[np.int_], values: FloatArray, controls: FloatArray
) -> None:
    """The first ``n`` rows of ``out`` (``model.kernels.INPUT_COLUMNS``), row by row, in one pass.

    Row ``r`` is ``constants`` but for the columns ``varying[k]``, ``values[k, r]``, and
    its power setting and brake force, ``controls[:, r]`` (``n = controls.shape[1]``).
    """
    for r in range(controls.shape[1]):
        row = out[r]
        for c in range(6):
            row[c] = constants[c]
        for k in range(varying.size):
            row[varying[k]] = values[k, r]
        row[6] = controls[0, r]
        row[7] = controls[1, r]


LaunchResult = tuple[tuple[float, float, float, float, float, float], int, int, int]
python_launch: Callable[..., LaunchResult] = getattr(launch, "py_func", launch)
""":func:`launch`'s loop in plain Python (its helpers compiled when numba is installed)."""
python_ride_cells: Callable[..., tuple[FloatArray, FloatArray, int]] = getattr(ride_cells, "py_func", ride_cells)
""":func:`ride_cells`'s loop in plain Python (its helpers compiled when numba is installed)."""
