"""Where a boundary arc's speed crosses a reference, compiled: the arc's cells read point by point.

A boundary arc (:class:`~optivelo.ride.arcs.BoundaryArc`) integrated by the compiled
Dormand-Prince cells holds, for each cell, its end and the state there, and its step's
continuous extension inside (:func:`~optivelo.ride.dopri_kernel.cell_states`). The
engines look for where the arc meets another speed: :func:`first_crossing` finds the
first grid node past the meeting, :func:`level_bracket` narrows a bracket of it to one
step of the arc and samples the arc's speed there. Each speed is the one
:func:`~optivelo.ride.dopri_kernel.cell_states` gives at the same distance, to the bit.
"""

from __future__ import annotations

import math

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_inlined, compile_kernel
from optivelo.ride.dopri_kernel import dense_value

__all__ = ["QUARTIC_POINTS", "Cells", "first_crossing", "level_bracket"]

Cells = tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
"""An arc's origin and cells as the compiled dense output reads them: ``(origin_m, origin_state, ends_m,
starts_m, widths_m, start_states, step_ends, rates, end_states)``, :func:`~optivelo.ride.dopri_kernel.cell_states`'s
arguments after ``forward``."""

QUARTIC_POINTS = np.linspace(0.0, 1.0, 5)
"""The fractions of a bracket at which :func:`level_bracket` samples the speed [-]."""


@compile_inlined
def _sign(value: float) -> float:
    """``numpy.sign`` of a float: 1, -1 or 0, NaN for NaN."""
    if value > 0.0:
        return 1.0
    if value < 0.0:
        return -1.0
    return 0.0 if value == 0.0 else math.nan


@compile_inlined
def _cell_index(s: float, forward: bool, ends_m: FloatArray) -> int:
    """``numpy.searchsorted(ends_m, s)`` forwards, ``numpy.searchsorted(-ends_m, -s)`` backwards (ends decreasing)."""
    lo, hi = 0, ends_m.size
    while lo < hi:
        middle = (lo + hi) // 2
        if (ends_m[middle] < s) if forward else (-ends_m[middle] < -s):
            lo = middle + 1
        else:
            hi = middle
    return lo


@compile_inlined
def _speed(s: float, cell: int, cells: Cells) -> float:
    """The speed [m/s] at ``s`` [m] in the cell ``cell`` (its search's index) as :func:`cell_states` gives it."""
    origin_m, origin_state, ends_m, starts_m, widths_m, start_states, step_ends, rates, end_states = cells
    count = ends_m.size
    if count == 0 or s == origin_m:
        return origin_state[0]
    i = min(cell, count - 1)
    if ends_m[i] == s:
        return end_states[i, 0]
    return dense_value(s, i, 0, starts_m, widths_m, start_states, step_ends, rates)


@compile_inlined
def _speed_within(x: float, reach_m: tuple[float, float], forward: bool, cells: Cells) -> float:
    """The speed [m/s] at ``x`` [m] clipped to the arc's reach ``(lo, hi)`` [m] (:func:`_speed`)."""
    lowest, highest = reach_m
    s = min(max(x, lowest), highest)
    return _speed(s, _cell_index(s, forward, cells[2]), cells)


@compile_kernel
def first_crossing(
    grid: FloatArray,
    first_node: int,
    last_node: int,
    forward: bool,
    reference_mps: FloatArray,
    origin_m: float,
    origin_state: FloatArray,
    ends_m: FloatArray,
    starts_m: FloatArray,
    widths_m: FloatArray,
    start_states: FloatArray,
    step_ends: FloatArray,
    rates: FloatArray,
    end_states: FloatArray,
) -> tuple[int, float]:
    """The first grid node from the origin where the cells' speed has crossed ``reference_mps`` at the nodes.

    The nodes ``first_node`` to ``last_node`` (those the cells reach) are taken in
    order from the origin (from the last down when not ``forward``); the first whose
    gap between the speed and the reference differs in sign (``numpy.sign``) from the
    gap at the origin's node is returned (-1: none), with that gap [m/s]. The cells as
    for :func:`~optivelo.ride.dopri_kernel.cell_states` (separate arguments: a tuple of arrays costs
    more to pass into a compiled call).
    """
    cells = (origin_m, origin_state, ends_m, starts_m, widths_m, start_states, step_ends, rates, end_states)
    count = ends_m.size
    step = 1 if forward else -1
    origin_node = first_node if forward else last_node
    past = last_node + 1 if forward else first_node - 1
    i = 0
    origin_gap = origin_sign = math.nan
    j = origin_node
    while j != past:
        s = grid[j]
        if forward:  # the nodes in order: the search walks on from the last node's cell
            while i < count and ends_m[i] < s:
                i += 1
        else:
            while i < count and ends_m[i] > s:
                i += 1
        gap = _speed(s, i, cells) - reference_mps[j]
        sign = _sign(gap)
        if j == origin_node:
            origin_gap, origin_sign = gap, sign
        if sign != origin_sign:
            return j, origin_gap
        j += step
    return -1, origin_gap


@compile_kernel
def level_bracket(
    a: float,
    b: float,
    steps_m: FloatArray,
    level_mps: float,
    reach_m: tuple[float, float],
    forward: bool,
    origin_m: float,
    origin_state: FloatArray,
    ends_m: FloatArray,
    starts_m: FloatArray,
    widths_m: FloatArray,
    start_states: FloatArray,
    step_ends: FloatArray,
    rates: FloatArray,
    end_states: FloatArray,
    samples_mps: FloatArray,
) -> tuple[float, float, bool]:
    """Narrow ``[a, b]`` [m], where the speed crosses ``level_mps``, to one step of the arc, and sample it there.

    Where steps of the arc (``steps_m``, increasing) lie strictly inside, the part between
    two consecutive points of ``lo, steps inside, hi`` where the sign of the speed minus
    the level changes, if it changes once (else ``[a, b]`` as given); then, where no step
    lies strictly inside the result and it is not empty, the speed at its
    :data:`QUARTIC_POINTS` into ``samples_mps`` (the third value ``True``). Distances
    are clipped to the arc's reach ``(lo, hi)`` [m]; the cells as for :func:`first_crossing`.
    """
    cells = (origin_m, origin_state, ends_m, starts_m, widths_m, start_states, step_ends, rates, end_states)
    lo, hi = min(a, b), max(a, b)
    first = np.searchsorted(steps_m, lo, side="right")
    past = np.searchsorted(steps_m, hi, side="left")
    if past > first:
        point = lo
        gap = _speed_within(lo, reach_m, forward, cells) - level_mps
        changes = 0
        left = right = 0.0
        for k in range(first, past + 1):
            following = steps_m[k] if k < past else hi
            following_gap = _speed_within(following, reach_m, forward, cells) - level_mps
            if _sign(following_gap) != _sign(gap):
                changes += 1
                left, right = point, following
            point, gap = following, following_gap
        if changes == 1:
            a, b = left, right
    if b == a:
        return a, b, False
    lo, hi = min(a, b), max(a, b)
    if np.searchsorted(steps_m, hi, side="left") > np.searchsorted(steps_m, lo, side="right"):
        return a, b, False
    width = b - a
    for q in range(QUARTIC_POINTS.size):
        samples_mps[q] = _speed_within(a + width * QUARTIC_POINTS[q], reach_m, forward, cells)
    return a, b, True
