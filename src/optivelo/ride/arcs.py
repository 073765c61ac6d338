"""Boundary arcs: the state equation integrated at full power or coasting from A or from B.

These are the borders of the admissible domain (paper, Fig. 3 and Appendix) and the
first and last arcs of the optimal ride. They are integrated by Dormand-Prince
steps over cells of the course grid (:mod:`~optivelo.ride.dopri_kernel`, compiled),
split until each step meets the tolerance; for a rider whose ``N(v)`` is a Python
function, by scipy's DOP853 (:func:`~optivelo.ride.simulate.integrate_state`).
From standing (below :data:`~optivelo.ride.simulate.LAUNCH_SPEED_MPS`) the state
equation in distance is singular: the first centimetres, up to that speed, are
integrated in time (:class:`_ArcLaunch`: :func:`~optivelo.ride.dopri_kernel.launch`,
compiled, or where it does not reach the speed in the first cell, scipy), the rest
by the compiled cells.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optivelo.arrays import FloatArray
from optivelo.model.problem import Problem
from optivelo.ride.simulate import (
    ABSOLUTE_TOLERANCE,
    LAUNCH_SPEED_MPS,
    RELATIVE_TOLERANCE,
    DenseState,
    integrate_state,
)

if TYPE_CHECKING:  # scipy.integrate and scipy.optimize take a while to load: imported where they are used
    from scipy.integrate import OdeSolution

    from optivelo.ride.crossing_kernel import Cells

__all__ = ["SPEED_CAP_MPS", "BoundaryArc", "boundary_arc"]


SPEED_CAP_MPS = 50.0
"""Arcs stop at this speed [m/s] (180 km/h): above it the domain is of no interest."""


class BoundaryArc:
    """The state along an arc at a constant power setting, from A forward or from B backward.

    The arc is integrated lazily, in pieces of doubling length, as far as it is
    asked for (:meth:`reach`); :meth:`complete` integrates it to its end.

    Parameters
    ----------
    problem : Problem
        The model and the boundary speeds.
    forward : bool
        From A at ``v_A`` towards B, or from B at ``v_B`` towards A.
    power_setting : float
        ``eta`` [-]: 1 (full power) or 0 (coasting).

    Attributes
    ----------
    origin_m : float
        Where the arc starts: A (forward) or B (backward) [m].
    stop_m : float
        How far it has been integrated [m].
    stop_reason : {"open", "end", "floor", "cap"}
        ``"open"`` while it can be integrated further; else why it ends: the other
        end of the course, the floor ``v_min``, or :data:`SPEED_CAP_MPS`.
    """

    FIRST_PIECE_M = 64.0
    """Length of the first piece of integration [m]."""

    def __init__(self, problem: Problem, forward: bool, power_setting: float, compiled: bool = True) -> None:
        from optivelo.model.kernels import power_table

        course = problem.course
        self.problem = problem
        self.forward = forward
        self.power_setting = power_setting
        self.origin_m, self._far_m = (course.start_m, course.end_m) if forward else (course.end_m, course.start_m)
        speed = problem.boundary.start_speed_mps if forward else problem.boundary.end_speed_mps
        self.stop_m = self.origin_m
        self.stop_reason = "open"
        self._state = np.array([speed, 0.0, 0.0, 0.0, 0.0])
        self._pieces: list[tuple[float, float, OdeSolution]] = []
        self._steps: list[FloatArray] = []
        self._piece_m = self.FIRST_PIECE_M
        self._table = power_table(problem.rider) if compiled else None
        self._launch: _ArcLaunch | None = None
        self._cells: _CellTable | None = None
        # launched from standing below the floor: until the arc reaches the floor it stops where the speed falls
        # back to the stall speed (as integrate_state), not at the floor
        self._rising = False
        if self._table is None:
            return
        if forward and speed < LAUNCH_SPEED_MPS:  # the state equation in distance is singular at v = 0
            self._launch = _ArcLaunch(problem, power_setting, self._state, self._table, self._floor_mps())
            self.stop_m, self.stop_reason = self._launch.stop_m, self._launch.reason
            self._cells = _CellTable(self.stop_m, self._launch.end_state)
            self._rising = bool(self._launch.end_state[0] < self._floor_mps())
        else:
            self._cells = _CellTable(self.origin_m, self._state)

    def _floor_mps(self) -> float:
        """Where a fall of the speed stops the arc [m/s]: just below the floor, so that an arc on it is kept."""
        return self.problem.boundary.floor_mps * (1.0 - 1e-9)

    @property
    def steps_m(self) -> FloatArray:
        """The integrator's step points so far [m], ordered from the origin."""
        if self._cells is not None:
            ends = self._cells.ends_m()
            return ends if self._launch is None else np.concatenate((self._launch.steps_m[:-1], ends))
        return np.concatenate(self._steps) if self._steps else np.array([self.origin_m])

    def _extend(self) -> None:
        direction = 1.0 if self.forward else -1.0
        target = self.stop_m + direction * self._piece_m
        target = min(target, self._far_m) if self.forward else max(target, self._far_m)
        if self._cells is not None:
            self._extend_compiled(target)
            return
        problem, setting = self.problem, self.power_setting

        def power(x: float, v: float) -> float:
            return setting * problem.rider.max_power_at(v)

        solution, stop, reason, steps, _ = integrate_state(
            problem, self.stop_m, target, self._state, power, floor_mps=self._floor_mps(), cap_mps=SPEED_CAP_MPS
        )
        lo, hi = sorted((self.stop_m, stop))
        self._pieces.append((lo, hi, solution))
        self._steps.append(steps)
        self._state = np.asarray(solution(stop), dtype=float)
        self.stop_m = stop
        self._piece_m *= 2.0
        if reason != "end":
            self.stop_reason = reason
        elif stop == self._far_m:
            self.stop_reason = "end"

    def _extend_compiled(self, target: float) -> None:
        """Integrate from the stop to ``target`` [m] by Dormand-Prince cells on the course grid.

        Below the floor after a launch, the cells stop where the speed falls to the stall
        speed or rises to the floor; from the floor on, where it falls through it.
        """
        assert self._cells is not None
        assert self._table is not None
        grid = self.problem.course.distance_m
        stop = self.stop_m
        while True:
            lo, hi = sorted((stop, target))
            inner = grid[grid.searchsorted(lo, side="right") : grid.searchsorted(hi, side="left")]  # strictly inside
            nodes = np.concatenate(([stop], inner if self.forward else inner[::-1], [target]))
            floor, cap = self._floor_mps(), SPEED_CAP_MPS
            if self._rising:
                floor, cap = min(floor, 0.5 * LAUNCH_SPEED_MPS), floor
            cells = _integrate_cells(self.problem, self.power_setting, nodes, self._cells.last_state(), self._table,
                                     floor, cap)
            reason, stop = self._cells.append(cells, self.problem, self.power_setting, self._table, floor, cap)
            if not (self._rising and reason == "cap"):
                break
            self._rising = False  # on the floor: a fall through it stops the arc from here
            if stop >= target:
                reason = "end"
                break
        self._piece_m *= 2.0
        self.stop_m = stop
        if reason != "end":
            self.stop_reason = reason
        elif stop == self._far_m:
            self.stop_reason = "end"

    def reach(self, distance_m: float) -> None:
        """Integrate at least as far as ``distance_m`` [m], unless the arc ends before."""
        while self.stop_reason == "open" and (
            (self.forward and self.stop_m < distance_m) or (not self.forward and self.stop_m > distance_m)
        ):
            self._extend()

    def extend(self) -> bool:
        """Integrate one more piece; ``False`` if the arc has already ended."""
        if self.stop_reason != "open":
            return False
        self._extend()
        return True

    def complete(self) -> BoundaryArc:
        """Integrate to the end of the arc; returns the arc."""
        while self.extend():
            pass
        return self

    def covers(self, distance_m: ArrayLike) -> NDArray[np.bool_]:
        """Whether the arc has been integrated to each distance [m]."""
        x = np.asarray(distance_m, dtype=float)
        lo, hi = sorted((self.origin_m, self.stop_m))
        return (x >= lo) & (x <= hi)

    def state(self, distance_m: ArrayLike) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances within the arc, shape ``(5, n)``.

        ``t``, ``E``, ``W_D``, ``W_F`` count from the origin; backwards from B they
        are negative (they grow with distance).
        """
        x = np.asarray(distance_m, dtype=float)
        if x.ndim == 0:
            x = x.reshape(1)
        lo, hi = (self.origin_m, self.stop_m) if self.origin_m <= self.stop_m else (self.stop_m, self.origin_m)
        x = np.minimum(np.maximum(x, lo), hi)  # np.clip's result, without its Python wrapper
        if self._launch is None and self._cells is not None:  # the usual case first
            return self._cells.state(x)
        if self._launch is not None:
            assert self._cells is not None
            early = x <= self._launch.stop_m
            result = np.empty((5, x.size))
            result[:, early] = self._launch.state(x[early])
            result[:, ~early] = self._cells.state(x[~early])
            return result
        if self._cells is not None:
            return self._cells.state(x)
        result = np.empty((5, x.size))
        for a, b, solution in self._pieces:
            inside = (x >= a) & (x <= b)
            if np.any(inside):
                result[:, inside] = np.asarray(solution(x[inside]), dtype=float).reshape(5, -1)
        if not self._pieces:
            result[:] = self._state[:, None]
        return result

    def first_grid_crossing(self, grid: FloatArray, reference_mps: FloatArray) -> tuple[int | None, float] | None:
        """The first node of ``grid`` [m] from the origin where the arc has crossed ``reference_mps`` there.

        Among the nodes the arc has reached, the first whose gap between the arc's speed
        and the reference [m/s] differs in sign from the gap at the origin's node (``None``:
        none), and that gap [m/s]: one compiled pass (:func:`~optivelo.ride.crossing_kernel.first_crossing`).
        ``None`` altogether for an arc not integrated by the compiled cells alone (a launch, or scipy's).
        """
        if not self.compiled_cells_only:
            return None
        assert self._cells is not None
        lo, hi = self._reach_m
        first = int(grid.searchsorted(lo, side="left"))
        last = int(grid.searchsorted(hi, side="right")) - 1
        node, origin_gap = self._cells.first_crossing(grid, first, last, self.forward, reference_mps)
        return (None if node < 0 else node), origin_gap

    def level_bracket(self, a: float, b: float, steps_m: FloatArray, level_mps: float) -> tuple[float, float,
                                                                                                 FloatArray | None]:
        """``[a, b]`` [m], where the arc's speed crosses ``level_mps``, narrowed to one of its steps, and samples there.

        Where the arc's steps ``steps_m`` (increasing) lie strictly inside, the part between two
        consecutive ones (or an end) where the speed minus the level changes sign, if it changes
        once; else ``a, b``. Then the speed [m/s] at the
        :data:`~optivelo.ride.crossing_kernel.QUARTIC_POINTS` of the result where no step lies strictly
        inside it (else ``None``). For an arc of the compiled cells alone (see :meth:`first_grid_crossing`).
        """
        assert self._cells is not None
        assert self._launch is None
        return self._cells.level_bracket(a, b, steps_m, level_mps, self._reach_m, self.forward)

    @property
    def _reach_m(self) -> tuple[float, float]:
        """The stretch the arc has been integrated over, ``(lo, hi)`` [m]."""
        return (self.origin_m, self.stop_m) if self.origin_m <= self.stop_m else (self.stop_m, self.origin_m)

    @property
    def compiled_cells_only(self) -> bool:
        """Whether the arc is integrated by the compiled cells alone (no launch, not scipy's)."""
        return self._launch is None and self._cells is not None

    def speed(self, distance_m: ArrayLike) -> FloatArray:
        """Speed [m/s] at distances within the arc; NaN outside it."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        return np.where(self.covers(x), self.state(x)[0], np.nan)


_REASONS = {1: "floor", 2: "cap"}
_LAUNCH_CELL_M = 10.0
"""The compiled launch takes the inputs of at most this much of the first grid interval [m] (Lagrange's
polynomial through its stage points: the narrower, the closer to the course's own fields)."""
_LAUNCH_CAP_MPS = LAUNCH_SPEED_MPS * (1.0 + 1e-6)
"""Where scipy's launch (in time, then a hair in distance) hands over to the compiled cells [m/s]."""


class _ArcLaunch:
    """A forward arc from below :data:`~optivelo.ride.simulate.LAUNCH_SPEED_MPS` up to that speed, in time.

    From standing by the compiled launch (:func:`~optivelo.ride.dopri_kernel.launch`,
    its time at 1 m/s within 1e-11 s of scipy's), else -- from a slow rolling start,
    or where the compiled launch does not reach the speed within the first grid
    interval -- by :func:`~optivelo.ride.simulate.integrate_state` (in time) to just
    above it. The state inside the launch (centimetres, between no grid nodes on
    any real grid) is scipy's, integrated when first asked for.

    Attributes
    ----------
    stop_m : float
        Where the launch ends [m]: where the compiled cells take over, unless the arc ends there.
    reason : {"open", "end", "floor"}
        ``"open"``: the arc goes on in the cells; else it ends in the launch, at B or stalled.
    end_state : ndarray
        ``(v, t, E, W_D, W_F)`` at ``stop_m``.
    steps_m : ndarray
        The launch's own step points [m], from the origin to ``stop_m``.
    """

    def __init__(
        self, problem: Problem, setting: float, state: FloatArray, table: tuple[FloatArray, FloatArray], floor: float
    ) -> None:
        self._problem, self._setting, self._floor = problem, setting, floor
        self.origin_m, self.origin_state = problem.course.start_m, state.copy()
        self._solution: DenseState | None = None
        launched = self._compiled(table) if state[0] == 0.0 and setting > 0.0 else None
        if launched is not None:
            self.stop_m, self.end_state = launched
            self.reason = "open"
            self.steps_m = np.array([self.origin_m, self.stop_m])
            return
        solution, stop, reason, steps, _ = integrate_state(
            problem, self.origin_m, problem.course.end_m, state, self._power, floor_mps=floor, cap_mps=_LAUNCH_CAP_MPS
        )
        self._solution, self.stop_m, self.steps_m = solution, stop, steps
        self.end_state = np.asarray(solution(stop), dtype=float)
        self.reason = "open" if reason == "cap" else reason

    def _power(self, x: float, v: float) -> float:
        return self._setting * self._problem.rider.max_power_at(v)

    def _compiled(self, table: tuple[FloatArray, FloatArray]) -> tuple[float, FloatArray] | None:
        """Where [m] and in what state the compiled launch reaches the launch speed; ``None`` if it does not."""
        from optivelo.ride.dopri_kernel import LAUNCH_STEPS, LAW_SETTING, launch

        grid = self._problem.course.distance_m
        width = min(float(grid[1] - grid[0]), _LAUNCH_CELL_M)
        rows = _stage_inputs(self._problem, self._setting, np.array([self.origin_m]), np.array([width]))[0]
        end, reached = launch(
            rows, width, self._problem.rider.mass_kg, *table, LAW_SETTING, 0.0, LAUNCH_SPEED_MPS, LAUNCH_STEPS
        )
        if not reached:
            return None
        return self.origin_m + float(end[0]), np.array(end[1:], dtype=float)

    def state(self, x: FloatArray) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances within the launch, shape ``(5, n)``: exact at its ends."""
        result = np.empty((5, x.size))
        at_origin, at_stop = x <= self.origin_m, x >= self.stop_m
        result[:, at_origin] = self.origin_state[:, None]
        result[:, at_stop] = self.end_state[:, None]
        inside = ~(at_origin | at_stop)
        if np.any(inside):
            if self._solution is None:
                self._solution, *_ = integrate_state(
                    self._problem, self.origin_m, self.stop_m, self.origin_state, self._power, floor_mps=self._floor
                )
            result[:, inside] = np.asarray(self._solution(x[inside]), dtype=float).reshape(5, -1)
        return result


class _Cells:
    """Cells of one integration: start, signed width, the state at the end of each, and where it stopped."""

    def __init__(
        self, start_m: FloatArray, width_m: FloatArray, states: FloatArray, rates: FloatArray, stop: int, reason: int
    ) -> None:
        self.start_m = start_m
        self.width_m = width_m
        self.states = states
        self.rates = rates
        self.stop = stop
        self.reason = reason


def _stage_inputs(problem: Problem, setting: float, start_m: FloatArray, width_m: FloatArray) -> FloatArray:
    """The kernel's inputs at the Dormand-Prince stage points of cells, shape ``(n, 6, 8)`` (``kernels.input_rows``)."""
    from optivelo.model.kernels import input_rows

    fractions = _stage_fractions()
    x = (start_m[:, None] + width_m[:, None] * fractions).ravel()
    return input_rows(problem, x, setting).reshape(start_m.size, fractions.size, 8)


@cache
def _stage_fractions() -> FloatArray:
    """The Dormand-Prince stage points as fractions of a cell's width [-], a row (``dopri_kernel.STAGES``)."""
    from optivelo.ride.dopri_kernel import STAGES

    fractions = np.asarray(STAGES)[None, :]
    fractions.flags.writeable = False
    return fractions


def _stage_inputs_at(problem: Problem, setting: float, start_m: float, width_m: float) -> FloatArray:
    """:func:`_stage_inputs` of one cell, from the fields on floats (``Field.at``), shape ``(1, 6, 8)``."""
    from optivelo.ride.dopri_kernel import STAGES

    tail, cross = problem.wind_fields
    resistance = problem.resistance
    weight = problem.rider.mass_kg * problem.gravity_mps2
    rows = []
    for c in STAGES:
        x = start_m + c * width_m
        rows.append(
            (
                resistance.drag_coefficient_kg_per_m.at(x),
                tail.at(x),
                cross.at(x),
                resistance.rolling_force_n.at(x),
                resistance.rolling_force_speed_slope_n_s_per_m.at(x),
                weight * problem.course.elevation_m.derivative_at(x),
                setting,
                0.0,
            )
        )
    return np.array([rows])


def _integrate_cells(
    problem: Problem,
    setting: float,
    nodes: FloatArray,
    start: FloatArray,
    table: tuple[FloatArray, FloatArray],
    floor_mps: float,
    cap_mps: float = SPEED_CAP_MPS,
) -> _Cells:
    """Ride cells between ``nodes`` (in the direction of travel) from ``start``, splitting them to the tolerance.

    They stop where the speed falls through ``floor_mps`` or passes ``cap_mps`` [m/s]; a start
    below the floor rises through it (only a fall stops the arc).
    """
    from optivelo.ride.dopri_kernel import LAW_SETTING, law_cells, split_coarse

    start_m, width_m = nodes[:-1], np.diff(nodes)
    inputs = _stage_inputs(problem, setting, start_m, width_m)
    mass = problem.rider.mass_kg
    knots, coefficients = table
    while True:
        rates = np.zeros((width_m.size, 7, 5))
        states, errors, stop, reason = law_cells(
            width_m, inputs, mass, start, knots, coefficients, LAW_SETTING, 0.0, floor_mps, cap_mps,
            RELATIVE_TOLERANCE, ABSOLUTE_TOLERANCE, rates
        )
        new_start, new_width, new_inputs, fresh = split_coarse(start_m, width_m, inputs, errors, stop, reason == 3)
        if new_start.size == 0:  # no cell split (refined_parts all ones)
            if reason == 3:  # too narrow to split: the speed collapses here, as below the floor
                reason = 1
            return _Cells(start_m, width_m, states, rates, stop, reason)
        start_m, width_m, inputs = new_start, new_width, new_inputs
        inputs[fresh] = _stage_inputs(problem, setting, start_m[fresh], width_m[fresh])


class _CellTable:
    """An arc's accepted cells from its origin: the state at their ends, and in between by each step's dense output.

    The last cell of an arc that stops at the floor or the cap ends where the speed
    crosses it, inside the step that crossed; its dense output is that whole step's.
    """

    def __init__(self, origin_m: float, state: FloatArray) -> None:
        from optivelo.ride.dopri_kernel import cell_states

        self._cell_states = cell_states  # the compiled dense output, imported once per arc: :meth:`state` is hot
        self.origin_m = origin_m
        self.origin_state = np.asarray(state, dtype=float).copy()
        self.starts_m = np.empty(0)
        self.ends = np.empty(0)
        self.step_widths_m = np.empty(0)
        self.start_states = np.empty((0, 5))
        self.end_states = np.empty((0, 5))
        self.step_ends = np.empty((0, 5))
        self.rates = np.empty((0, 7, 5))

    def last_state(self) -> FloatArray:
        """The state at the far end of the last cell."""
        return self.end_states[-1].copy() if self.end_states.size else self.origin_state.copy()

    def ends_m(self) -> FloatArray:
        """The origin and the cells' ends [m], from the origin."""
        return np.concatenate(([self.origin_m], self.ends))

    def _take(self, start_m: FloatArray, end_m: FloatArray, width_m: FloatArray, states: FloatArray,
              step_ends: FloatArray, rates: FloatArray) -> None:
        first = self.last_state()
        starts = np.vstack([first[None, :], states[:-1]]) if start_m.size else np.empty((0, 5))
        if self.starts_m.size == 0:  # the first cells: the table is theirs, copied (nothing to join them to)
            self.starts_m, self.ends, self.step_widths_m = start_m.copy(), end_m.copy(), width_m.copy()
            self.start_states, self.end_states = starts, states.copy()
            self.step_ends, self.rates = step_ends.copy(), rates.copy()
            return
        self.starts_m = np.concatenate((self.starts_m, start_m))
        self.ends = np.concatenate((self.ends, end_m))
        self.step_widths_m = np.concatenate((self.step_widths_m, width_m))
        self.start_states = np.vstack([self.start_states, starts])
        self.end_states = np.vstack([self.end_states, states])
        self.step_ends = np.vstack([self.step_ends, step_ends])
        self.rates = np.concatenate((self.rates, rates))

    def append(
        self,
        cells: _Cells,
        problem: Problem,
        setting: float,
        table: tuple[FloatArray, FloatArray],
        floor_mps: float,
        cap_mps: float = SPEED_CAP_MPS,
    ) -> tuple[str, float]:
        """Take the cells up to their stop; ``(reason, stop [m])``: "end", or "floor"/"cap" where the speed crosses."""
        count = cells.width_m.size if cells.stop < 0 else cells.stop
        start_m, width_m, states = cells.start_m[:count], cells.width_m[:count], cells.states[:count]
        self._take(start_m, start_m + width_m, width_m, states, states, cells.rates[:count])
        if cells.stop < 0:
            return "end", float(self.ends[-1])
        a, h = float(cells.start_m[cells.stop]), float(cells.width_m[cells.stop])
        state = self.last_state()
        level = floor_mps if cells.reason == 1 else cap_mps

        def excess(s: float) -> float:
            return float(_steps(problem, setting, table, state[None, :], np.array([a]), np.array([s]))[0, 0]) - level

        width = h if excess(h) * excess(0.0) < 0.0 else 0.0
        if width != 0.0:
            from scipy.optimize import brentq

            width = float(brentq(excess, 0.0, h, xtol=1e-13, rtol=4 * np.finfo(float).eps))
            end = _steps(problem, setting, table, state[None, :], np.array([a]), np.array([width]))
            step = cells.states[cells.stop][None, :]
            self._take(np.array([a]), np.array([a + width]), np.array([h]), end, step, cells.rates[cells.stop][None])
        return _REASONS[cells.reason], a + width

    def first_crossing(
        self, grid: FloatArray, first: int, last: int, forward: bool, reference_mps: FloatArray
    ) -> tuple[int, float]:
        """:meth:`BoundaryArc.first_grid_crossing` on the nodes ``first`` to ``last`` of ``grid`` (-1: none)."""
        from optivelo.ride.crossing_kernel import first_crossing

        node, origin_gap = first_crossing(grid, first, last, forward, reference_mps, *self._tables())
        return int(node), float(origin_gap)

    def level_bracket(
        self, a: float, b: float, steps_m: FloatArray, level_mps: float, reach_m: tuple[float, float], forward: bool
    ) -> tuple[float, float, FloatArray | None]:
        """:meth:`BoundaryArc.level_bracket` with the arc's reach ``(lo, hi)`` [m]."""
        from optivelo.ride.crossing_kernel import QUARTIC_POINTS, level_bracket

        samples = np.empty(QUARTIC_POINTS.size)
        a, b, sampled = level_bracket(a, b, steps_m, level_mps, reach_m, forward, *self._tables(), samples)
        return float(a), float(b), samples if sampled else None

    def _tables(self) -> Cells:
        """The origin and the cells' arrays, as the compiled dense output takes them."""
        return (self.origin_m, self.origin_state, self.ends, self.starts_m, self.step_widths_m, self.start_states,
                self.step_ends, self.rates, self.end_states)

    def state(self, x: FloatArray) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances within the cells, shape ``(5, n)``."""
        forward = bool(self.ends.size) and bool(self.ends[-1] > self.origin_m)
        return self._cell_states(
            np.ascontiguousarray(x, dtype=float), forward, self.origin_m, self.origin_state, self.ends, self.starts_m,
            self.step_widths_m, self.start_states, self.step_ends, self.rates, self.end_states,
        )  # fmt: skip


def _steps(
    problem: Problem,
    setting: float,
    table: tuple[FloatArray, FloatArray],
    starts: FloatArray,
    start_m: FloatArray,
    width_m: FloatArray,
) -> FloatArray:
    """The states one Dormand-Prince step of ``width_m`` from ``starts`` at ``start_m`` reaches, shape ``(q, 5)``."""
    from optivelo.ride.dopri_kernel import dopri_steps

    if width_m.size == 1:  # one point, as a root-finder asks: the fields on floats, without array overhead
        inputs = _stage_inputs_at(problem, setting, float(start_m[0]), float(width_m[0]))
    else:
        inputs = _stage_inputs(problem, setting, start_m, width_m)
    return np.asarray(dopri_steps(starts, width_m, inputs, problem.rider.mass_kg, *table))


def boundary_arc(problem: Problem, forward: bool, power_setting: float) -> BoundaryArc:
    """The whole arc of the state equation (8) from A forward or from B backward at constant ``eta``.

    Parameters
    ----------
    problem : Problem
        The model and the boundary speeds.
    forward : bool
        From A at ``v_A`` towards B, or from B at ``v_B`` towards A.
    power_setting : float
        ``eta`` [-], 0 or 1 for the borders of the admissible domain.

    The arc stops at the floor ``v_min`` or at :data:`SPEED_CAP_MPS`.
    """
    return BoundaryArc(problem, forward, power_setting).complete()
