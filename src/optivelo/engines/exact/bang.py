"""One bang arc of state and adjoint on the compiled kernel: cells on the course grid, split to the tolerance.

The compiled counterpart of :func:`~optivelo.engines.exact.steep.integrate_until`
for the excursions' arcs: the cells are the course grid's intervals between the
arc's ends, their inputs evaluated on arrays at the Dormand-Prince stage points
(:func:`stage_inputs`), ridden by :func:`~optivelo.engines.exact.adjoint_kernel.adjoint_cells`
and split where a step's error exceeds the tolerance; the event is then located in
its cell on the step's continuous extension by Brent's method, to the precision
``solve_ivp`` locates its events. Riders whose ``N(v)`` is a Python function keep
the scipy path (the kernel cannot call it).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.engines.exact.roots import brentq
from optivelo.model.problem import Problem
from optivelo.ride.cells import SMALLEST_CELL_M

if TYPE_CHECKING:
    from optivelo.model.kernels import InputTables

__all__ = ["BangEvents", "CellSolution", "bang_arc", "stage_inputs"]

_FEW = 16
"""Up to this many points ``V`` is taken one by one rather than on an array [-]."""
_EVENT_TOLERANCE = 4 * np.finfo(float).eps
"""Brent's tolerance on an event's place in its cell [-] (solve_ivp's)."""


@dataclass(frozen=True)
class BangEvents:
    """What ends a bang arc, and its brake force.

    Attributes
    ----------
    stall_mps : float
        The stall speed [m/s].
    switching : bool
        Whether ``sigma = 1 + p / (m v)`` changing sign ends it (the excursions' switch).
    exit_direction : float
        +1 (the speed rises through ``V``), -1 (falls through it) or 0 (no exit);
        ``cruise`` and ``cruise_array`` give ``V(x)`` on a float and on an array.
    brake_n : float
        The brake force [N] (:mod:`~optivelo.engines.exact.brakes`); then ``brake_switch``
        is the direction in which ``p`` crossing zero ends the arc (0: no such switch).
    after_start : bool
        Ignore event functions exactly zero at the start.
    """

    stall_mps: float
    switching: bool
    exit_direction: float = 0.0
    cruise: Callable[[float], float] | None = None
    cruise_array: Callable[[FloatArray], FloatArray] | None = None
    brake_n: float = 0.0
    brake_switch: float = 0.0
    after_start: bool = False

    def settings(self) -> FloatArray:
        """The kernel's ``events`` (:func:`~optivelo.engines.exact.adjoint_kernel.adjoint_cells`)."""
        kind, direction = (2.0, self.brake_switch) if self.brake_switch else (0.0, 0.0)
        if self.switching:
            kind, direction = 1.0, 0.0
        return np.array([self.stall_mps, kind, direction, self.exit_direction, 1.0 if self.after_start else 0.0])


class CellSolution:
    """The dense output of a bang arc over its cells: ``x -> (v, t, E, W_D, W_F, p)``, shape ``(6, n)``."""

    def __init__(self, start_m: FloatArray, width_m: FloatArray, starts: FloatArray, ends: FloatArray,
                 rates: FloatArray) -> None:
        self.start_m = start_m
        self.width_m = width_m
        self.starts = starts
        self.ends = ends
        self.rates = rates

    @property
    def ends_m(self) -> FloatArray:
        """The first cell's start and the cells' ends [m]."""
        return np.concatenate((self.start_m[:1], self.start_m + self.width_m))

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        """The state and adjoint at distances within the cells, shape ``(6, n)``; ``(6,)`` at one (as OdeSolution)."""
        from optivelo.ride.dopri_kernel import dense

        if np.ndim(distance_m) == 0:
            return self._at(float(distance_m))  # type: ignore[arg-type]
        x = np.asarray(distance_m, dtype=float)
        i = np.clip(np.searchsorted(self.start_m, x, side="right") - 1, 0, self.start_m.size - 1)
        fraction = np.clip((x - self.start_m[i]) / self.width_m[i], 0.0, 1.0)
        state = dense(self.starts[i], self.ends[i], self.rates[i], self.width_m[i], fraction)
        at_start = fraction == 0.0
        state[at_start] = self.starts[i[at_start]]
        at_end = fraction == 1.0
        state[at_end] = self.ends[i[at_end]]
        return state.T

    def _at(self, distance_m: float) -> FloatArray:
        """The state and adjoint at one distance [m], shape ``(6,)``: :meth:`__call__`'s arithmetic on floats."""
        from optivelo.ride.dopri_kernel import dense

        i = min(max(int(np.searchsorted(self.start_m, distance_m, side="right")) - 1, 0), self.start_m.size - 1)
        fraction = min(max((distance_m - float(self.start_m[i])) / float(self.width_m[i]), 0.0), 1.0)
        if fraction == 0.0:
            return self.starts[i].copy()
        if fraction == 1.0:
            return self.ends[i].copy()
        cell = slice(i, i + 1)
        return dense(self.starts[cell], self.ends[cell], self.rates[cell], self.width_m[cell], np.array([fraction]))[0]


def stage_inputs(problem: Problem, start_m: FloatArray, width_m: FloatArray) -> FloatArray:
    """The kernel's inputs at the Dormand-Prince stage points of cells, shape ``(n, 6, 8)`` (no setting, no brake).

    :func:`~optivelo.model.kernels.input_rows` (each field once, a constant one not
    evaluated), or the same compiled from the fields' tables where they have them
    (:func:`~optivelo.model.kernels.table_rows`).
    """
    from optivelo.model.kernels import input_rows, table_rows
    from optivelo.ride.dopri_kernel import STAGES

    x = (start_m[:, None] + width_m[:, None] * np.asarray(STAGES)[None, :]).ravel()
    tables, compiled = _tables(problem)
    if not compiled:
        return input_rows(problem, x, 0.0).reshape(start_m.size, len(STAGES), 8)
    rows = np.zeros((x.size, 8))
    table_rows(x, *tables, rows)
    return rows.reshape(start_m.size, len(STAGES), 8)


class _GridStages:
    """The kernel's inputs at the stage points of the course grid's intervals, evaluated once each, when first asked."""

    def __init__(self, grid: FloatArray) -> None:
        self.grid = grid
        self.rows = np.zeros((max(grid.size - 1, 0), 6, 8))  # the pages are touched only where filled
        self.done = np.zeros(self.rows.shape[0], dtype=bool)
        self.tables: tuple[InputTables, bool] | None = None

    def rows_of(self, problem: Problem, first: int, last: int) -> FloatArray:
        """The inputs of intervals ``first`` to ``last - 1``, shape ``(last - first, 6, 8)``."""
        missing = first + np.flatnonzero(~self.done[first:last])
        if missing.size:
            self.rows[missing] = stage_inputs(problem, self.grid[missing], self.grid[missing + 1] - self.grid[missing])
            self.done[missing] = True
        return self.rows[first:last]


_STAGES: dict[int, _GridStages] = {}
"""The stage inputs of each live problem's grid, by ``id`` (dropped with the problem)."""


def _grid_stages(problem: Problem) -> _GridStages:
    key = id(problem)
    table = _STAGES.get(key)
    if table is None or table.grid is not problem.course.distance_m:
        table = _STAGES[key] = _GridStages(problem.course.distance_m)
        weakref.finalize(problem, _STAGES.pop, key, None)
    return table


def _tables(problem: Problem) -> tuple[InputTables, bool]:
    """The problem's :class:`~optivelo.model.kernels.InputTables`, and whether it has any."""
    from optivelo.model.kernels import input_tables

    grid = _grid_stages(problem)
    if grid.tables is None:
        tables = input_tables(problem)
        grid.tables = (tables, True) if tables is not None else (_no_tables(), False)
    return grid.tables


def _no_tables() -> InputTables:
    """What :func:`~optivelo.engines.exact.adjoint_kernel.bang_passes` is handed where the fields have no tables."""
    from optivelo.model.kernels import InputTables

    offsets = np.zeros(7, dtype=np.int64)
    return InputTables(np.zeros(6), np.zeros(1), np.zeros((1, 4)), offsets, offsets, 0.0)


def _cell_inputs(problem: Problem, start_m: float, end_m: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cells from ``start_m`` to ``end_m`` [m] on the grid's nodes between: starts, widths and stage inputs."""
    grid = problem.course.distance_m
    first = int(np.searchsorted(grid, start_m, side="right"))
    last = int(np.searchsorted(grid, end_m, side="left"))  # grid[first:last] lie strictly between
    nodes = np.concatenate(([start_m], grid[first:last], [end_m]))
    cell_m, width_m = nodes[:-1], np.diff(nodes)
    if last <= first:
        return cell_m, width_m, stage_inputs(problem, cell_m, width_m)
    inputs = np.empty((width_m.size, 6, 8))
    inputs[1:-1] = _grid_stages(problem).rows_of(problem, first, last - 1)
    ends = np.array([0, width_m.size - 1])
    inputs[ends] = stage_inputs(problem, cell_m[ends], width_m[ends])
    return cell_m, width_m, inputs


def bang_arc(
    problem: Problem,
    table: tuple[FloatArray, FloatArray],
    multiplier: float,
    eta: float,
    start_m: float,
    end_m: float,
    y: FloatArray,
    events: BangEvents,
    rtol: float,
    atol: FloatArray,
) -> tuple[CellSolution, float, str, FloatArray, int]:
    """Integrate state and adjoint at ``eta`` from ``start_m`` to ``end_m`` [m] (forward) until the first event.

    Returns what :func:`~optivelo.engines.exact.steep.integrate_until` does: the dense
    output, where it stopped [m], the event (``"end"``, ``"stall"``, ``"switch"`` or
    ``"exit"``), the cells' ends [m] and the cells taken (counted against the excursions'
    budget of rate evaluations: a cell's seven compiled stages cost less than one
    evaluation of the rates in Python).
    """
    from optivelo.engines.exact.adjoint_kernel import BAD_STAGE, arc_cells, bang_passes

    tables, use_tables = _tables(problem)
    if use_tables:
        grid = _grid_stages(problem)
        cell_m, width_m, inputs = arc_cells(
            grid.grid, start_m, end_m, grid.rows, grid.done, tables.constants, tables.knots, tables.coefficients,
            tables.knot_offsets, tables.piece_offsets, tables.weight_n,
        )
    else:
        cell_m, width_m, inputs = _cell_inputs(problem, start_m, end_m)
    inputs[:, :, 7] = events.brake_n  # the arc's own copy of the inputs (never the cache's rows)
    settings = events.settings()
    start = np.asarray(y, dtype=float).reshape(6)
    cruise = _cruise_at(events, np.concatenate((cell_m[:1], cell_m + width_m)))
    arc = np.array([problem.rider.mass_kg, eta, multiplier, rtol, events.brake_n])
    while True:
        cell_m, width_m, inputs, cruise, states, _, stop, flags, rates, fresh, fresh_ends = bang_passes(
            cell_m, width_m, inputs, cruise, arc, start, *table, settings, atol, tables.constants, tables.knots,
            tables.coefficients, tables.knot_offsets, tables.piece_offsets, tables.weight_n, use_tables,
        )
        if not fresh.size and not fresh_ends.size:
            break
        if fresh.size:
            inputs[fresh] = stage_inputs(problem, cell_m[fresh], width_m[fresh])
            inputs[fresh, :, 7] = events.brake_n
        cruise[fresh_ends] = _cruise_at(events, cell_m[fresh_ends - 1] + width_m[fresh_ends - 1], end_m)
    count = width_m.size if stop < 0 else stop + 1
    evaluations = count  # a cell's seven compiled stages cost less than one rate evaluation in Python
    if flags == BAD_STAGE:  # too narrow to split: the speed collapses here, a stall
        count, flags = stop, 0
    starts = np.vstack([start[None, :], states[: count - 1]]) if count else np.empty((0, 6))
    solution = CellSolution(cell_m[:count], width_m[:count], starts, states[:count], rates[:count])
    if stop < 0:
        return solution, float(end_m), "end", solution.ends_m, evaluations
    if count == stop:
        return _stalled_at_start(start, cell_m, stop, solution, evaluations)
    place, event = _first_event(problem, solution, flags, events)
    return solution, place, event, solution.ends_m, evaluations


def _stalled_at_start(
    start: FloatArray, cell_m: FloatArray, stop: int, solution: CellSolution, evaluations: int
) -> tuple[CellSolution, float, str, FloatArray, int]:
    """The arc that collapses in a cell too narrow to split: it stalls at the cell's start."""
    if stop == 0:  # no cell taken: the arc is its starting point
        solution = CellSolution(cell_m[:1], np.array([SMALLEST_CELL_M]), start[None, :], start[None, :],
                                np.zeros((1, 7, 6)))
    return solution, float(cell_m[stop]), "stall", solution.ends_m, evaluations


def _first_event(
    problem: Problem, solution: CellSolution, flags: int, events: BangEvents
) -> tuple[float, str]:
    """The first event in the last cell of ``solution``: where [m] and its name."""
    from optivelo.engines.exact.adjoint_kernel import EXIT, STALL, SWITCH

    a, h = float(solution.start_m[-1]), float(solution.width_m[-1])
    mass = problem.rider.mass_kg
    speed, adjoint = _cell_polynomial(solution, 0), _cell_polynomial(solution, 5)

    functions: dict[str, Callable[[float], float]] = {}
    if flags & STALL:
        functions["stall"] = lambda theta: speed(theta) - events.stall_mps
    if flags & SWITCH and events.switching:
        functions["switch"] = lambda theta: 1.0 + adjoint(theta) / (mass * speed(theta))
    elif flags & SWITCH:
        functions["switch"] = adjoint
    if flags & EXIT:
        assert events.cruise is not None
        cruise = events.cruise
        functions["exit"] = lambda theta: speed(theta) - cruise(a + theta * h)
    found = []
    for name, function in functions.items():
        low, high = function(0.0), function(1.0)
        theta = 0.0 if low == 0.0 else 1.0 if high == 0.0 or low * high > 0.0 else float(
            brentq(function, 0.0, 1.0, xtol=_EVENT_TOLERANCE, rtol=_EVENT_TOLERANCE)
        )
        found.append((theta, name))
    theta, name = min(found)
    return a + theta * h, name


def _cell_polynomial(solution: CellSolution, component: int) -> Callable[[float], float]:
    """One component of the last cell's continuous extension, ``theta -> y``, on floats.

    :func:`~optivelo.ride.dopri_kernel.dense` written out for one component, without array overhead.
    """
    from optivelo.ride.dopri_kernel import DENSE_WEIGHTS

    y0, y1 = float(solution.starts[-1, component]), float(solution.ends[-1, component])
    rates, h = solution.rates[-1, :, component], float(solution.width_m[-1])
    difference = y1 - y0
    first = h * float(rates[0]) - difference
    second = difference - h * float(rates[6]) - first
    third = h * float(np.dot(DENSE_WEIGHTS, rates))

    def value(theta: float) -> float:
        return y0 + theta * (difference + (1.0 - theta) * (first + theta * (second + (1.0 - theta) * third)))

    return value


def _cruise_at(events: BangEvents, distance_m: FloatArray, end_m: float | None = None) -> FloatArray:
    """``V`` at distances [m/s] (zeros without an exit event).

    A few points short of ``end_m`` [m] (the arc's end, within the course) are taken
    one by one on ``cruise``, which gives there what ``cruise_array`` does without its
    overhead on arrays.
    """
    if events.exit_direction == 0.0:
        return np.zeros(distance_m.size)
    if end_m is not None and events.cruise is not None and distance_m.size <= _FEW and np.all(distance_m < end_m):
        cruise = events.cruise
        return np.array([cruise(x) for x in distance_m.tolist()])
    assert events.cruise_array is not None
    return np.asarray(events.cruise_array(distance_m), dtype=float)
