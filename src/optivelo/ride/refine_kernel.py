"""The re-simulation's refinement of its cells after each ride, compiled: what to ride next, and on which cells.

:func:`~optivelo.ride.resimulate.resimulate` rides its cells by RK4 with step doubling
(:func:`~optivelo.ride.rk4_kernel.ride_cells`), splits the cells whose local error
misses the tolerance, rides the new cells alone for their errors, and once every
cell is fine, rides all of them again from the first one that changed, for the
state. :func:`after_ride` is the bookkeeping between two rides, in one compiled
call: the errors and the speeds of the cells gathered, the cells to split
(:func:`parts`), the cells split, the rows of the inputs and the states of the cells
left as they were carried over, and the start speeds of the next ride. The inputs
of the new cells are the caller's to evaluate (they are the course's fields).

Compiled by numba as :mod:`optivelo.model.kernels` is; :data:`python_after_ride` is the
plain loop. Import this module only where it is used: numba takes a while to load.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_kernel
from optivelo.ride.rk4_kernel import split_cells

__all__ = ["DONE", "RIDE_ALL", "RIDE_NEW", "Refined", "after_ride", "node_columns", "parts", "python_after_ride"]

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

DONE, RIDE_ALL, RIDE_NEW = 0, 1, 2
"""What :func:`after_ride` asks for next: nothing (every cell is fine), a ride over all the cells from
``kept`` on, or a ride of the new cells alone (once their inputs are evaluated)."""
MAX_SPLIT = 64
"""A cell is split into at most this many in one pass [-]."""
SMALLEST_CELL_M = 1e-4
"""A cell where the ride stalls is split until it is this narrow [m]."""
STALL_SPLIT = 8
"""Into how many cells a cell where the ride stalls is split [-]."""


Fields = tuple[
    int, FloatArray, FloatArray, IntArray, BoolArray, IntArray, int, FloatArray, FloatArray, FloatArray, IntArray, int,
    FloatArray, FloatArray, int,
]  # fmt: skip
"""The fields of :class:`Refined`, as the kernels return them."""


class Refined(NamedTuple):
    """What :func:`after_ride` returns: the next action and the cells, their rows and rides as they now are.

    Attributes
    ----------
    action : int
        :data:`DONE`, :data:`RIDE_ALL` or :data:`RIDE_NEW`.
    start_m, end_m : ndarray
        Where each cell starts and ends [m].
    segment : ndarray of int
        Each cell's program segment.
    node : ndarray of bool
        Whether a program node ends the cell.
    point_rows : ndarray of int
        The rows of the inputs at the points of the cells from ``base`` on, shape ``(n - base, 5)``
        (after a split, those of the new cells are the caller's to write).
    base : int
        The first cell whose rows ``point_rows`` holds.
    errors : ndarray
        Each cell's error estimate over its tolerance, from the last ride over it [-].
    speeds : ndarray
        The speed at the start of each cell from the last ride over it [m/s] (``nan``: not known).
    ridden : ndarray
        ``(v, t, E, W_D, W_F)`` at the end of the first cells, from the last ride over all of them,
        shape ``(k, 5)``: those cells are kept as ridden.
    fresh : ndarray of int
        :data:`RIDE_NEW`: the new cells, to ride alone.
    kept : int
        :data:`RIDE_ALL`: the ride starts at this cell.
    first_mps : ndarray
        The start speeds [m/s] of the next ride (:data:`RIDE_ALL`: of the cells from ``kept`` on;
        :data:`RIDE_NEW`: of the new cells), ``nan`` where a cell starts where the one before ends.
    states : ndarray
        :data:`DONE`: ``(v, t, E, W_D, W_F)`` at the end of every cell, shape ``(n, 5)``.
    stalled : int
        :data:`DONE`: the cell where the ride stalled, or -1.
    """

    action: int
    start_m: FloatArray
    end_m: FloatArray
    segment: IntArray
    node: BoolArray
    point_rows: IntArray
    base: int
    errors: FloatArray
    speeds: FloatArray
    ridden: FloatArray
    fresh: IntArray
    kept: int
    first_mps: FloatArray
    states: FloatArray
    stalled: int


@compile_kernel
def parts(errors: FloatArray, width_m: FloatArray, stalled: int) -> tuple[IntArray, bool]:
    """Into how many cells to split each (RK4's local error goes as ``h^5``), and whether all are left whole.

    A cell whose error over the tolerance is ``e > 1`` is split into ``ceil(1.5 e^(1/5))``
    (2 to :data:`MAX_SPLIT`). A stall at cell ``stalled`` (a stage below the stall speed:
    a stall, or a cell too wide for the speed's change) splits that cell alone into
    :data:`STALL_SPLIT`, until it is :data:`SMALLEST_CELL_M` narrow, and none after it.
    """
    n = errors.size
    split = np.ones(n, dtype=np.int64)
    whole = True
    end = n if stalled < 0 else stalled
    for i in range(end):
        if errors[i] > 1.0:
            split[i] = int(min(max(math.ceil(1.5 * errors[i] ** 0.2), 2.0), float(MAX_SPLIT)))
            whole = False
    if stalled >= 0 and width_m[stalled] > SMALLEST_CELL_M:
        split[stalled] = STALL_SPLIT
        whole = False
    return split, whole


@compile_kernel
def after_ride(
    full: bool,
    states: FloatArray,
    errors_ridden: FloatArray,
    stalled: int,
    cells: tuple[FloatArray, FloatArray, IntArray, BoolArray],
    rows: tuple[IntArray, int],
    errors: FloatArray,
    speeds: FloatArray,
    ridden: FloatArray,
    ride: tuple[int, IntArray, FloatArray],
    start_speed_mps: float,
) -> Fields:
    """After a ride: the cells' errors and speeds gathered, and the next ride, its cells split where they must be.

    Parameters
    ----------
    full : bool
        Whether the ride was over all the cells from ``kept`` on (else over ``fresh`` alone).
    states, errors_ridden, stalled : ndarray, ndarray, int
        What :func:`~optivelo.ride.rk4_kernel.ride_cells` returned for the ride.
    cells : tuple
        ``(start_m, end_m, segment, node)`` of the cells (:class:`Refined`).
    rows : tuple
        ``(index, base)``: the rows of the inputs of the cells from ``base`` on.
    errors, speeds : ndarray
        Each cell's error and start speed before the ride (:class:`Refined`; updated in place).
    ridden : ndarray
        The cells kept as ridden (:class:`Refined`).
    ride : tuple
        ``(kept, fresh, first_mps)`` of the ride: where a full ride started, or the cells
        ridden alone and their start speeds.
    start_speed_mps : float
        The speed where the first cell starts [m/s].

    Returns
    -------
    tuple
        The fields of :class:`Refined`.
    """
    start_m, end_m, segment, node = cells
    index, base = rows
    kept, fresh, first = ride
    n = start_m.size
    width = end_m - start_m
    empty_int = np.empty(0, dtype=np.int64)
    empty = np.empty(0)
    if full:  # the states of the cells kept and of the ride after them, as one ride from the first cell
        if kept == 0:
            every = states
            errors = errors_ridden
        else:
            every = np.empty((n, 5))
            every[:kept] = ridden[:kept]
            every[kept:] = states
            for i in range(kept, n):
                for c in range(1, 5):
                    every[i, c] += ridden[kept - 1, c]
            if stalled >= 0:
                stalled += kept
            errors = np.concatenate((errors[:kept], errors_ridden))
        speeds = np.empty(n)
        speeds[0] = start_speed_mps
        speeds[1:] = every[:-1, 0]
        split, whole = parts(errors, width, stalled)
        if whole:
            return (DONE, start_m, end_m, segment, node, index, base, errors, speeds, ridden, empty_int, 0, empty,
                    every, stalled)  # fmt: skip
        ridden = every
    else:  # the new cells alone: their errors and speeds
        if stalled >= 0:  # a stall: the ride over all the cells finds where
            return _ride_all(start_m, end_m, segment, node, index, base, errors, speeds, ridden, start_speed_mps)
        for j in range(fresh.size):
            errors[fresh[j]] = errors_ridden[j]
            speeds[fresh[j]] = first[j] if not math.isnan(first[j]) else (math.nan if j == 0 else states[j - 1, 0])
        split, whole = parts(errors, width, -1)
        if whole:
            return _ride_all(start_m, end_m, segment, node, index, base, errors, speeds, ridden, start_speed_mps)
    return _split(split, start_m, end_m, width, segment, node, index, base, errors, speeds, ridden)


@compile_kernel
def _ride_all(
    start_m: FloatArray,
    end_m: FloatArray,
    segment: IntArray,
    node: BoolArray,
    index: IntArray,
    base: int,
    errors: FloatArray,
    speeds: FloatArray,
    ridden: FloatArray,
    start_speed_mps: float,
) -> Fields:
    """:data:`RIDE_ALL` from the last cell kept as ridden (its state carried), but the last cell."""
    kept = min(ridden.shape[0], start_m.size - 1)
    first = np.full(start_m.size - kept, math.nan)
    first[0] = start_speed_mps if kept == 0 else ridden[kept - 1, 0]
    return (RIDE_ALL, start_m, end_m, segment, node, index, base, errors, speeds, ridden, np.empty(0, dtype=np.int64),
            kept, first, np.empty((0, 5)), -1)  # fmt: skip


@compile_kernel
def _split(
    split: IntArray,
    start_m: FloatArray,
    end_m: FloatArray,
    width_m: FloatArray,
    segment: IntArray,
    node: BoolArray,
    index: IntArray,
    base: int,
    errors: FloatArray,
    speeds: FloatArray,
    ridden: FloatArray,
) -> Fields:
    """:data:`RIDE_NEW`: each cell split into ``split`` equal cells (:func:`~optivelo.ride.rk4_kernel.split_cells`).

    The cells before the first new one keep their states in ``ridden``; the others
    their rows of inputs (the new cells' rows are left for the caller), their errors,
    and the first part of each cell its start speed.
    """
    new_start, new_end, owner, last = split_cells(start_m, end_m, width_m, split)
    total = owner.size
    new_segment, new_node = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.bool_)
    new_errors, new_speeds = np.empty(total), np.empty(total)
    fresh_count = 0
    for i in range(split.size):
        if split[i] > 1:
            fresh_count += split[i]
    fresh = np.empty(fresh_count, dtype=np.int64)
    f = 0
    for j in range(total):
        i = owner[j]
        new_segment[j] = segment[i]
        new_node[j] = node[i] and last[j]
        new_errors[j] = errors[i]
        new_speeds[j] = speeds[i] if j == 0 or owner[j - 1] != i else math.nan  # the first part: the cell's speed
        if split[i] > 1:
            fresh[f] = j
            f += 1
    kept = min(fresh[0], ridden.shape[0])
    new_index = np.empty((total - kept, 5), dtype=np.int64)
    for j in range(kept, total):
        if split[owner[j]] == 1:
            new_index[j - kept] = index[owner[j] - base]
    first = np.full(fresh.size, math.nan)
    for j in range(fresh.size):  # where a run of consecutive new cells starts: its speed
        if j == 0 or fresh[j] != fresh[j - 1] + 1:
            first[j] = new_speeds[fresh[j]]
    return (RIDE_NEW, new_start, new_end, new_segment, new_node, new_index, kept, new_errors, new_speeds,
            ridden[:kept], fresh, 0, first, np.empty((0, 5)), -1)  # fmt: skip


@compile_kernel
def node_columns(
    head: FloatArray, states: FloatArray, stalled: int, end_m: FloatArray, node: BoolArray, offset: FloatArray
) -> FloatArray:
    """The state ``(x, v, t, E, W_D, W_F)`` at the program's nodes, up to a stall, after ``head``'s rows, by column.

    ``states`` are the cells' ``(v, t, E, W_D, W_F)`` ridden from ``t = E = W_D = W_F = 0``;
    ``offset`` (the state where the cells start) is added to the last four where it is not
    zero. Returns shape ``(6, len(head) + nodes)``, one column of the state a row.
    """
    end = node.size if stalled < 0 else stalled
    count = 0
    for i in range(end):
        if node[i]:
            count += 1
    shift = False
    for c in range(4):
        if offset[c] != 0.0:
            shift = True
    h = head.shape[0]
    out = np.empty((6, h + count))
    for r in range(h):
        for c in range(6):
            out[c, r] = head[r, c]
    r = h
    for i in range(end):
        if node[i]:
            out[0, r] = end_m[i]
            out[1, r] = states[i, 0]
            for c in range(1, 5):
                out[c + 1, r] = states[i, c] + offset[c - 1] if shift else states[i, c]
            r += 1
    return out


python_after_ride: Callable[..., Fields] = getattr(after_ride, "py_func", after_ride)
""":func:`after_ride`'s loops in plain Python (its helpers compiled when numba is installed)."""
