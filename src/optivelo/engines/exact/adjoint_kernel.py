r"""State and adjoint on a bang arc, compiled: Dormand-Prince 5(4) cells with the arc's events.

The excursions around steep sections (:mod:`~optivelo.engines.exact.steep`) ride
``(v, t, E, W_D, W_F, p)`` at a constant power setting ``eta`` (state equation (8),
its quadratures and the adjoint ``p' = -dH/dv`` of
:func:`~optivelo.engines.exact.steep.state_adjoint_rates`). :func:`adjoint_cells`
advances them over consecutive cells whose inputs
(:data:`~optivelo.model.kernels.INPUT_COLUMNS`) were evaluated beforehand at the
stage points :data:`~optivelo.ride.dopri_kernel.STAGES`, and stops after the first
cell in which an event function changes sign (the tests of ``scipy.integrate.solve_ivp``):
the stall ``v - v_stall``, the switching function ``sigma = 1 + p / (m v)`` (or, for the
brakes, the adjoint ``p``) and the exit onto the cruise arc ``v - V(x)`` with its direction.
A brake force in the inputs' last column brakes the arc (:mod:`~optivelo.engines.exact.brakes`).
The caller splits the cells whose error exceeds the tolerance and finds the event
inside its cell on the dense output. Import this module only where it is used: numba takes a while to load.
A stage's ``N(v)`` is :func:`~optivelo.model.kernels.max_power`'s, taken into this module's compiled code:
its on-disk cache is this file's, so a change there is seen here once this file changes too.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_kernel, max_power, max_power_slope, table_rows
from optivelo.ride.dopri_kernel import STAGES, TABLEAU, split_parts

__all__ = ["BAD_STAGE", "EXIT", "STALL", "SWITCH", "adjoint_cells", "arc_cells", "bang_passes", "split_coarse"]

IntArray = NDArray[np.int64]

STALL, SWITCH, EXIT, BAD_STAGE = 1, 2, 4, 8
"""Flags of the events found in the stopping cell; ``BAD_STAGE``: a stage's speed not positive (split the cell)."""

_A, _B, _E = TABLEAU
_STAGE_POINTS = np.array(STAGES)


@compile_kernel
def _rates(y: FloatArray, row: FloatArray, mass_kg: float, eta: float, multiplier_w: float, power_w: float,
           power_slope: float, out: FloatArray) -> None:
    """``d(v, t, E, W_D, W_F, p)/dx`` at one stage into ``out``.

    The formulas of ``state_adjoint_rates``; with the brake force ``row[7]`` those of
    ``brakes.braked_rates`` (it adds to the resistance, which the speed does not change).
    """
    v, p = y[0], y[5]
    relative = v - row[1]
    air = math.sqrt(relative * relative + row[2] * row[2])
    drag = row[0] * air * relative
    rolling = row[3] + row[4] * v
    resistance = drag + rolling + row[5] + row[7]
    slope = row[4] + (row[0] * (2.0 * relative * relative + row[2] * row[2]) / air if air > 0.0 else 0.0)
    q = power_w / v
    q_slope = (power_slope * v - power_w) / (v * v)
    sigma = 1.0 + p / (mass_kg * v)
    out[0] = (eta * q - resistance) / (mass_kg * v)
    out[1] = 1.0 / v
    out[2] = eta * q
    out[3] = drag
    out[4] = rolling
    out[5] = (
        -eta * q_slope * sigma
        + eta * q * p / (mass_kg * v * v)
        + multiplier_w / (v * v)
        + (p / mass_kg) * (slope * v - resistance) / (v * v)
    )


@compile_kernel
def _crossed(old: float, new: float, direction: float, strict: bool) -> bool:
    """Whether an event function changed sign from ``old`` to ``new`` in ``direction`` (solve_ivp's test).

    ``strict``: a function exactly zero at the start (``old``) has not crossed.
    """
    if strict and old == 0.0:
        return False
    up = old <= 0.0 and new >= 0.0
    down = old >= 0.0 and new <= 0.0
    if direction > 0.0:
        return up
    if direction < 0.0:
        return down
    return up or down


@compile_kernel
def adjoint_cells(
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    eta: float,
    multiplier_w: float,
    start: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    events: FloatArray,
    cruise_mps: FloatArray,
    rtol: float,
    atol: FloatArray,
    rates: FloatArray,
) -> tuple[FloatArray, FloatArray, int, int]:
    """Ride state and adjoint over consecutive cells from ``start`` until an event.

    Parameters
    ----------
    widths_m : ndarray
        Cell widths [m], shape ``(n,)``.
    inputs : ndarray
        The inputs at the stages of each cell, shape ``(n, 6, 8)``.
    mass_kg, eta, multiplier_w : float
        ``m`` [kg], the power setting [-] and ``lambda`` [W].
    start : ndarray
        ``(v, t, E, W_D, W_F, p)`` at the first cell's start.
    knots, coefficients : ndarray
        ``N(v)`` (see :func:`~optivelo.model.kernels.max_power`).
    events : ndarray
        ``(stall speed [m/s], switch: 0 none, 1 on sigma, 2 on p; the switch's direction: +1, -1 or 0 for either;
        exit direction: +1, -1, or 0 for none; 1 to ignore functions exactly zero at the start, else 0)``.
    cruise_mps : ndarray
        ``V`` at the start of the first cell and at each cell's end, shape ``(n + 1,)`` (read only with an exit).
    rtol : float
        Relative tolerance of each step [-].
    atol : ndarray
        Absolute tolerances of the six components.
    rates : ndarray
        Filled with the rates at the stages of each cell, shape ``(n, 7, 6)``, for the dense output.

    Returns
    -------
    states : ndarray
        The state at each cell's end, shape ``(n, 6)``.
    errors : ndarray
        Each step's error over its tolerance (the largest component; at most 1 is accurate enough).
    stop : int
        The cell in which an event happened, or -1.
    flags : int
        The events in that cell (:data:`STALL`, :data:`SWITCH`, :data:`EXIT`, :data:`BAD_STAGE`).
    """
    n = widths_m.size
    states = np.zeros((n, 6))
    errors = np.zeros(n)
    state = start.copy()
    stage = np.empty(6)
    stall, switching, turning, direction, after_start = events[0], events[1], events[2], events[3], events[4] > 0.0
    for i in range(n):
        h = widths_m[i]
        k = rates[i]
        for s in range(7):
            for c in range(6):
                stage[c] = state[c]
                for j in range(s if s < 6 else 6):
                    stage[c] += h * (_A[s, j] if s < 6 else _B[j]) * k[j, c]
            if not stage[0] > 0.0:
                return states, errors, i, BAD_STAGE
            v = stage[0]
            _rates(stage, inputs[i, s if s < 6 else 5], mass_kg, eta, multiplier_w,
                   max_power(v, knots, coefficients), max_power_slope(v, knots, coefficients), k[s])
        worst = 0.0
        for c in range(6):
            increment, error = 0.0, 0.0
            for s in range(7):
                increment += h * _B[s] * k[s, c]
                error += h * _E[s] * k[s, c]
            new = state[c] + increment
            worst = max(worst, abs(error) / (atol[c] + rtol * max(abs(state[c]), abs(new))))
            states[i, c] = new
        errors[i] = worst
        flags = 0
        first = after_start and i == 0
        if _crossed(state[0] - stall, states[i, 0] - stall, 0.0, first):
            flags |= STALL
        if switching == 1.0 and _crossed(1.0 + state[5] / (mass_kg * state[0]),
                                         1.0 + states[i, 5] / (mass_kg * states[i, 0]), turning, first):
            flags |= SWITCH
        if switching == 2.0 and _crossed(state[5], states[i, 5], turning, first):
            flags |= SWITCH
        if direction != 0.0 and _crossed(state[0] - cruise_mps[i], states[i, 0] - cruise_mps[i + 1], direction,
                                         first):
            flags |= EXIT
        state[:] = states[i]
        if flags:
            return states, errors, i, flags
    return states, errors, -1, 0


@compile_kernel
def split_coarse(
    start_m: FloatArray,
    width_m: FloatArray,
    inputs: FloatArray,
    cruise_mps: FloatArray,
    errors: FloatArray,
    stop: int,
    bad_stage: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray]:
    """The cells after a pass of :func:`adjoint_cells`, split where the error was too large; ``n = 0`` if none is.

    The arithmetic of :func:`~optivelo.ride.cells.refined_parts` and
    :func:`~optivelo.ride.cells.split_cells` in one compiled call, operation for
    operation. The inputs of the cells left whole and ``V`` at the ends that did not
    move are carried over; the caller evaluates the others.

    Parameters
    ----------
    start_m, width_m : ndarray
        The cells' starts and widths [m], shape ``(n,)``.
    inputs : ndarray
        Their inputs at the stages, shape ``(n, 6, 8)``.
    cruise_mps : ndarray
        ``V`` at the first cell's start and at each cell's end [m/s], shape ``(n + 1,)``.
    errors, stop, bad_stage
        The pass's errors over the tolerance [-], stopping cell and whether a stage's speed was not positive.

    Returns
    -------
    start_m, width_m, inputs, cruise_mps : ndarray
        The new cells, as the parameters (empty when no cell is split).
    fresh : ndarray of int
        The new cells whose inputs must be evaluated.
    fresh_ends : ndarray of int
        The indices into the new ``cruise_mps`` whose ``V`` must be evaluated.
    """
    n = width_m.size
    parts, split = split_parts(width_m, errors, stop, bad_stage)
    if not split:
        empty = np.empty(0, dtype=np.int64)
        return np.empty(0), np.empty(0), np.empty((0, inputs.shape[1], inputs.shape[2])), np.empty(0), empty, empty
    total = 0
    for i in range(n):
        total += parts[i]
    new_start, new_width = np.empty(total), np.empty(total)
    new_inputs = np.empty((total, inputs.shape[1], inputs.shape[2]))
    new_cruise = np.empty(total + 1)
    new_cruise[0] = cruise_mps[0]
    fresh, fresh_ends = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    fresh_count, ends_count, k = 0, 0, 0
    for i in range(n):
        count = parts[i]
        width = width_m[i] / count
        cell_end = start_m[i] + width_m[i]
        for offset in range(count):
            start = start_m[i] + offset * width
            last = offset == count - 1
            new_start[k] = start
            new_width[k] = (cell_end if last else start + width) - start
            if count == 1:
                for stage in range(inputs.shape[1]):  # element by element: a slice assignment compiles slowly
                    for column in range(inputs.shape[2]):
                        new_inputs[k, stage, column] = inputs[i, stage, column]
            else:
                fresh[fresh_count] = k
                fresh_count += 1
            if last and start + new_width[k] == start_m[i] + width_m[i]:
                new_cruise[k + 1] = cruise_mps[i + 1]  # the same end: the same V
            else:
                fresh_ends[ends_count] = k + 1
                ends_count += 1
            k += 1
    return new_start, new_width, new_inputs, new_cruise, fresh[:fresh_count], fresh_ends[:ends_count]


@compile_kernel
def bang_passes(
    start_m: FloatArray,
    width_m: FloatArray,
    inputs: FloatArray,
    cruise_mps: FloatArray,
    arc: FloatArray,
    start: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    events: FloatArray,
    atol: FloatArray,
    constants: FloatArray,
    table_knots: FloatArray,
    table_coefficients: FloatArray,
    knot_offsets: IntArray,
    piece_offsets: IntArray,
    weight_n: float,
    use_tables: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, int, int, FloatArray, IntArray,
           IntArray]:
    """Passes of :func:`adjoint_cells` over cells split by :func:`split_coarse` until every step is accurate.

    With ``use_tables`` the inputs of new cells come from the fields' tables
    (:func:`~optivelo.model.kernels.table_rows`, ``tables`` as
    :class:`~optivelo.model.kernels.InputTables`); ``V`` at new ends (an arc with an
    exit) and, without tables, the new cells' inputs are the caller's: the call then
    returns the split cells with those to evaluate, and the caller calls again.

    Parameters
    ----------
    start_m, width_m, inputs, cruise_mps
        The cells (as :func:`split_coarse`'s).
    arc : ndarray
        ``(m [kg], eta [-], lambda [W], rtol [-], brake force [N])``.
    start, knots, coefficients, events, atol
        As :func:`adjoint_cells`'.
    constants, table_knots, table_coefficients, knot_offsets, piece_offsets, weight_n
        The fields' tables (:class:`~optivelo.model.kernels.InputTables`), read only with ``use_tables``
        (arrays rather than their tuple: numba types arrays faster).
    use_tables : bool
        Whether the kernel evaluates the new cells' inputs itself.

    Returns
    -------
    tuple
        The cells (start, width, inputs, ``V`` at the ends), then the last pass's
        states, errors, stop, flags and rates (:func:`adjoint_cells`), then the new
        cells and ends the caller must evaluate (both empty when the pass is final).
    """
    mass_kg, eta, multiplier_w, rtol, brake_n = arc[0], arc[1], arc[2], arc[3], arc[4]
    exiting = events[3] != 0.0
    while True:
        rates = np.zeros((width_m.size, 7, 6))
        states, errors, stop, flags = adjoint_cells(width_m, inputs, mass_kg, eta, multiplier_w, start, knots,
                                                    coefficients, events, cruise_mps, rtol, atol, rates)
        new_start, new_width, new_inputs, new_cruise, fresh, fresh_ends = split_coarse(
            start_m, width_m, inputs, cruise_mps, errors, stop, flags == BAD_STAGE
        )
        if new_start.size == 0:
            return (start_m, width_m, inputs, cruise_mps, states, errors, stop, flags, rates, fresh, fresh_ends)
        start_m, width_m, inputs, cruise_mps = new_start, new_width, new_inputs, new_cruise
        if use_tables:
            for k in fresh:
                points = start_m[k] + width_m[k] * _STAGE_POINTS
                table_rows(points, constants, table_knots, table_coefficients, knot_offsets, piece_offsets, weight_n,
                           inputs[k])
                inputs[k, :, 6] = 0.0
                inputs[k, :, 7] = brake_n
            fresh = fresh[:0]
        if not exiting:
            for k in fresh_ends:
                cruise_mps[k] = 0.0
            fresh_ends = fresh_ends[:0]
        if fresh.size or fresh_ends.size:
            return (start_m, width_m, inputs, cruise_mps, states, errors, stop, flags, rates, fresh, fresh_ends)


@compile_kernel
def _table_stages(start_m: float, width_m: float, constants: FloatArray, table_knots: FloatArray,
                  table_coefficients: FloatArray, knot_offsets: IntArray, piece_offsets: IntArray, weight_n: float,
                  out: FloatArray) -> None:
    """The inputs at the stages of one cell from the fields' tables into ``out``, shape ``(6, 8)``, no brake."""
    table_rows(start_m + width_m * _STAGE_POINTS, constants, table_knots, table_coefficients, knot_offsets,
               piece_offsets, weight_n, out)
    out[:, 6] = 0.0
    out[:, 7] = 0.0


@compile_kernel
def arc_cells(
    grid_m: FloatArray,
    start_m: float,
    end_m: float,
    grid_rows: FloatArray,
    done: NDArray[np.bool_],
    constants: FloatArray,
    table_knots: FloatArray,
    table_coefficients: FloatArray,
    knot_offsets: IntArray,
    piece_offsets: IntArray,
    weight_n: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """An arc's first cells: the grid's intervals from ``start_m`` to ``end_m`` [m], cut at both ends.

    Returns the cells' starts [m], widths [m] and inputs at their stages, shape ``(n, 6, 8)``.

    The inputs at the stages of a whole interval of the grid are kept in ``grid_rows``
    (shape ``(len(grid_m) - 1, 6, 8)``; ``done`` marks those filled), evaluated from the
    fields' tables the first time they are asked; the cut cells' are evaluated each time.
    """
    first = np.searchsorted(grid_m, start_m, side="right")
    last = np.searchsorted(grid_m, end_m, side="left")  # grid_m[first:last] lie strictly between
    inner = int(last - first) if last > first else 0
    nodes = np.empty(inner + 2)
    nodes[0], nodes[-1] = start_m, end_m
    nodes[1:-1] = grid_m[first:first + inner]
    n = nodes.size - 1
    start, width = nodes[:-1].copy(), nodes[1:] - nodes[:-1]
    inputs = np.empty((n, 6, 8))
    for j in range(n):
        if 0 < j < n - 1:
            i = first + j - 1
            if not done[i]:
                _table_stages(grid_m[i], grid_m[i + 1] - grid_m[i], constants, table_knots, table_coefficients,
                              knot_offsets, piece_offsets, weight_n, grid_rows[i])
                done[i] = True
            inputs[j] = grid_rows[i]
        else:
            _table_stages(start[j], width[j], constants, table_knots, table_coefficients, knot_offsets,
                          piece_offsets, weight_n, inputs[j])
    return start, width, inputs
