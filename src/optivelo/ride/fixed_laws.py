"""Rides under a fixed law, compiled: full power, a constant power, the speed held with the brakes.

Beside every plan the planning path rides laws that need no optimisation: full
power from A, the bound of every target (:mod:`~optivelo.engines.bounds`,
:mod:`~optivelo.engines.fastest`), and the pacing baselines at a constant power
or a constant speed (:mod:`~optivelo.ride.baselines`). :func:`ride_fixed_law`
integrates the state equation (8) with ``(v, t, E, W_D, W_F)`` (eqs. 10, 11) under
such a law by Dormand-Prince steps over cells of the course grid
(:func:`~optivelo.ride.dopri_kernel.law_cells`, compiled), each cell split until
its step meets the tolerance (:data:`CELL_RTOL`,
:data:`~optivelo.ride.simulate.ABSOLUTE_TOLERANCE`), and reports the state at the
nodes of the course grid. The held speed's power and brake have kinks where the
resistance changes sign: the cells are split there first. A constant power barely
carrying the rider up a climb makes the equation stiff (the speed relaxes to the
crawl speed over ``m v^3 / P``, centimetres): the cells are split there first too
(:func:`_crawl_parts`), so that the explicit steps stay stable.

From standing the state equation in distance is singular: the launch up to
:data:`~optivelo.ride.simulate.LAUNCH_SPEED_MPS`, a few centimetres, is integrated
in time (:func:`~optivelo.ride.dopri_kernel.launch`, compiled; where that fails, and
from a start between 0 and that speed, by :func:`~optivelo.ride.simulate.integrate_state`),
the rest in distance. A rider whose ``N(v)`` is a Python function (which the kernel cannot call)
is ridden by :func:`~optivelo.ride.simulate.integrate_state` all the way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.model.kernels import INPUT_COLUMNS, input_rows, power_table
from optivelo.model.problem import Problem
from optivelo.ride.cells import refined_parts, split_cells
from optivelo.ride.simulate import (
    ABSOLUTE_TOLERANCE,
    LAUNCH_SPEED_MPS,
    RELATIVE_TOLERANCE,
    REPORT_STEP_M,
    integrate_state,
)

__all__ = [
    "CONSTANT_POWER",
    "FULL_POWER",
    "HOLD_SPEED",
    "LAWS",
    "FixedLawCourse",
    "FixedRide",
    "prepared_course",
    "ride_fixed_law",
]

FULL_POWER = "full power"
"""``P = N(v)``, no brakes: the fastest ride (paper, Fig. 3)."""
CONSTANT_POWER = "constant power"
"""``P = min(P_0, N(v))``, no brakes."""
HOLD_SPEED = "hold speed"
"""``P = max(R v, 0)`` and ``B = max(-R, 0)``: the start speed held all the way (``dv/dx = 0``)."""
LAWS = (FULL_POWER, CONSTANT_POWER, HOLD_SPEED)
"""The laws :func:`ride_fixed_law` rides."""

CELL_RTOL = 1e-10
"""Relative tolerance of each cell's step [-]: the time and energy at B of a 41 km GPS course within 1e-11
of the ride at 1e-13 (the Python integrator's own spread is 1e-9 to 2e-8, see the tests)."""
MAX_CELL_M = 10.0
"""Widest cell [m]: a coarser course grid is split, so that no feature of the inputs lies between the stages."""
_LAUNCH_CAP_MPS = LAUNCH_SPEED_MPS * (1.0 + 1e-6)
"""Where the launch (in time, then a hair in distance) hands over to the compiled cells [m/s]."""
_LAUNCH_RTOL = 1e-6
"""Relative tolerance of the launch [-]: it lasts a fraction of a second over centimetres (0.27 s and
13 cm at 200 W for 80 kg), so that its error is below 1e-10 of a ride's time and energy."""
_KINK_M = 1e-6
"""How closely a kink of the held speed's power is located [m]: its error in the energy is of ``R' dx^2 / 2``."""
_KINK_PASSES = 4
"""Most splits at kinks of one cell [-]."""
_CRAWL_STEP = 2.0
"""Widest step of a constant-power ride where the rider crawls, of the speed's relaxation length [-]
(Dormand-Prince's steps are stable on ``h |lambda|`` up to about 3.3)."""
_CRAWL_BISECTIONS = 30
"""Bisections of the crawl speed [-]: to 1e-9 of the speed that fits the cell, ample for a step size."""
_MAX_CRAWL_SPLIT = 4096
"""A cell is split into at most this many for a crawl [-] (0.0025 m of a 10 m cell)."""
_MAX_PASSES = 400
"""Most refinements of the cells [-]."""
_REASONS = {0: "end", 1: "floor", 2: "cap", 3: "floor"}
_RIDES_KEPT = 32
"""Most rides a :class:`FixedLawCourse` remembers [-]."""
_COURSES_KEPT = 4
"""Most problems whose cells :func:`prepared_course` keeps [-]."""


class _UnresolvedError(RuntimeError):
    """The compiled cells of a ride did not refine to their tolerance (the ride is then integrated by scipy)."""


_COURSES: list[FixedLawCourse] = []
_CellArrays: TypeAlias = tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int_]]
"""Cells: their starts [m], signed widths [m], the inputs at their stages ``(n, 6, 8)``, the node each ends at or -1."""
"""The cells of the latest problems, the latest last."""


@dataclass(frozen=True)
class FixedRide:
    """A ride under a fixed law, at the nodes of the course grid.

    Attributes
    ----------
    distance_m : ndarray
        The course's nodes [m] up to where the ride stops.
    states : ndarray
        ``(v, t, E, W_D, W_F)`` there, shape ``(5, n)``.
    stop_m : float
        Where it stops [m]: B, or where the speed falls through the floor or passes the cap.
    reason : {"end", "floor", "cap"}
        Why it stops.
    """

    distance_m: FloatArray
    states: FloatArray
    stop_m: float
    reason: str


class FixedLawCourse:
    """A problem's course cut into cells, with the kernel's inputs at their stages: prepared once for many rides.

    The cells start as the course grid split to at most :data:`MAX_CELL_M`; each
    ride splits them further where its steps miss the tolerance, and the next ride
    starts from the cells the last one left (so that a search over a constant
    power refines them once). A ride once ridden is remembered.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance and wind (its boundary and objective are not used).

    Attributes
    ----------
    compiled : bool
        Whether the kernel can ride it (``N(v)`` a number or a table).
    """

    def __init__(self, problem: Problem) -> None:
        from optivelo.ride.dopri_kernel import STAGES

        self.problem = problem
        self._table = power_table(problem.rider)
        self.compiled = self._table is not None
        self._stages = np.asarray(STAGES)
        grid = problem.course.distance_m
        parts = np.maximum(np.ceil(np.diff(grid) / MAX_CELL_M - 1e-9), 1).astype(int)
        split = split_cells(grid[:-1], np.diff(grid), parts, grid[1:])
        self._grid = (split.start_m, split.width_m, np.where(split.last, split.owner + 1, -1))
        self._first_rows: FloatArray | None = None
        self._cells: _CellArrays | None = None  # one tuple, replaced whole: a ride in another thread sees one mesh
        self._rides: dict[tuple[str, float, float, float, float], FixedRide] = {}

    def serves(self, problem: Problem) -> bool:
        """Whether the cells are the problem's: the same course, rider, resistance, wind and gravity."""
        mine = self.problem
        return (
            mine.course is problem.course
            and mine.rider is problem.rider
            and mine.resistance is problem.resistance
            and mine.wind is problem.wind
            and mine.gravity_mps2 == problem.gravity_mps2
        )

    def _stage_inputs(self, start_m: FloatArray, width_m: FloatArray) -> FloatArray:
        """The inputs at the stage points of cells, shape ``(n, 6, 8)``."""
        x = (start_m[:, None] + width_m[:, None] * self._stages[None, :]).ravel()
        return input_rows(self.problem, x).reshape(start_m.size, self._stages.size, len(INPUT_COLUMNS))

    def _mesh(self) -> _CellArrays:
        """The cells from A: starts [m], widths [m], inputs and the node each ends at (or -1)."""
        if self._cells is None:
            start, width, node = self._grid
            self._cells = (start, width, self._stage_inputs(start, width), node)
        return self._cells

    def _cells_from(self, start_m: float) -> _CellArrays:
        """The cells from ``start_m`` [m] to B (the first one cut there)."""
        start, width, inputs, node = self._mesh()
        first = int(np.searchsorted(start + width, start_m, side="right"))
        start, width, inputs, node = start[first:].copy(), width[first:].copy(), inputs[first:], node[first:]
        if start.size and start[0] < start_m:
            width[0] -= start_m - start[0]
            start[0] = start_m
            inputs = inputs.copy()
            inputs[0] = self._stage_inputs(start[:1], width[:1])[0]
        return start, width, inputs, node

    def _keep(self, start_m: float, cells: _CellArrays) -> None:
        """Keep the cells a ride from ``start_m`` [m] refined, after the cells before it, for the next ride."""
        start, width, inputs, node = self._mesh()
        first = int(np.searchsorted(start + width, start_m, side="right"))
        pieces = [(start[:first], width[:first], inputs[:first], node[:first])]
        if first < start.size and start[first] < start_m:
            cut_start, cut_width = start[first : first + 1], np.array([start_m - start[first]])
            pieces.append((cut_start, cut_width, self._stage_inputs(cut_start, cut_width), np.array([-1])))
        pieces.append(cells)
        start, width, inputs, node = (np.concatenate(p) for p in zip(*pieces, strict=True))
        self._cells = (start, width, inputs, node)

    def ride(
        self,
        law: str,
        power_w: float = 0.0,
        start_speed_mps: float | None = None,
        floor_mps: float = 0.0,
        cap_mps: float = math.inf,
    ) -> FixedRide:
        """Ride the course under a law; see :func:`ride_fixed_law`."""
        problem = self.problem
        speed = problem.boundary.start_speed_mps if start_speed_mps is None else start_speed_mps
        key = (law, float(power_w), float(speed), float(floor_mps), float(cap_mps))
        if key not in self._rides:
            if len(self._rides) >= _RIDES_KEPT:
                self._rides.clear()
            self._rides[key] = self._ride(law, power_w, speed, floor_mps, cap_mps)
        return self._rides[key]

    def _ride(self, law: str, power_w: float, speed: float, floor_mps: float, cap_mps: float) -> FixedRide:
        try:
            return self._compiled_ride(law, power_w, speed, floor_mps, cap_mps)
        except _UnresolvedError:  # cells that will not refine to the tolerance: scipy's adaptive steps, slower
            return _frozen(self._python_ride(law, power_w, speed, floor_mps, cap_mps))

    def _python_ride(self, law: str, power_w: float, speed: float, floor_mps: float, cap_mps: float) -> FixedRide:
        """The ride by :func:`~optivelo.ride.simulate.integrate_state` from A to B."""
        problem = self.problem
        x = problem.course.distance_m
        solution, stop, reason, _, _ = integrate_state(
            problem, float(x[0]), float(x[-1]), np.array([speed, 0.0, 0.0, 0.0, 0.0]),
            _python_power(problem, law, power_w), floor_mps=floor_mps, cap_mps=cap_mps, max_step_m=REPORT_STEP_M,
            rtol=RELATIVE_TOLERANCE, brake=_python_brake(problem) if law == HOLD_SPEED else None,
        )  # fmt: skip
        states = np.asarray(solution(x[x <= stop]), dtype=float).reshape(5, -1)
        return FixedRide(x[: states.shape[1]], states, stop, reason)

    def _compiled_ride(self, law: str, power_w: float, speed: float, floor_mps: float, cap_mps: float) -> FixedRide:
        problem = self.problem
        x = problem.course.distance_m
        state = np.array([speed, 0.0, 0.0, 0.0, 0.0])
        if self._table is not None and speed == 0.0 and law != HOLD_SPEED:
            launched = self.launch(LAUNCH_SPEED_MPS, law, power_w)
            if launched is not None:
                start_m, state = launched
                return _frozen(self._ride_cells(law, power_w, state, start_m, floor_mps, cap_mps, np.zeros((5, 1))))
        if self._table is None or speed < LAUNCH_SPEED_MPS:
            cap = cap_mps if self._table is None else min(cap_mps, _LAUNCH_CAP_MPS)
            solution, stop, reason, _, _ = integrate_state(
                problem, float(x[0]), float(x[-1]), state, _python_power(problem, law, power_w),
                floor_mps=floor_mps, cap_mps=cap, max_step_m=REPORT_STEP_M,
                rtol=RELATIVE_TOLERANCE if self._table is None else _LAUNCH_RTOL,
                brake=_python_brake(problem) if law == HOLD_SPEED else None,
            )  # fmt: skip
            early = np.asarray(solution(x[x <= stop]), dtype=float).reshape(5, -1)
            if self._table is None or reason != "cap" or cap == cap_mps:
                return _frozen(FixedRide(x[: early.shape[1]], early, stop, reason))
            state = np.asarray(solution(stop), dtype=float)
            start_m = stop
        else:
            early, start_m = state[:, None], float(x[0])
        return _frozen(self._ride_cells(law, power_w, state, start_m, floor_mps, cap_mps, early))

    def launch(self, speed_mps: float, law: str = FULL_POWER, power_w: float = 0.0) -> tuple[float, FloatArray] | None:
        """From standing to ``speed_mps`` [m/s] in the first cell, compiled: where [m] and the state there.

        The kernel's launch in time (:func:`~optivelo.ride.dopri_kernel.launch`), under
        :data:`FULL_POWER` or :data:`CONSTANT_POWER` at ``power_w`` [W].

        Returns
        -------
        tuple or None
            Where the speed is reached [m] and ``(v, t, E, W_D, W_F)`` there; ``None``
            where ``N(v)`` is not a number or a table (:attr:`compiled`), or the rider does
            not reach the speed within the first cell (the Python launch then decides).
        """
        from optivelo.ride import dopri_kernel

        if self._table is None:
            return None
        start, width, _ = self._grid
        if self._first_rows is None:
            self._first_rows = self._stage_inputs(start[:1], width[:1])[0]
        code = dopri_kernel.LAW_SETTING if law == FULL_POWER else dopri_kernel.LAW_CONSTANT_POWER
        handover, reached = dopri_kernel.launch(
            self._first_rows, float(width[0]), self.problem.rider.mass_kg, *self._table, code, float(power_w),
            float(speed_mps), dopri_kernel.LAUNCH_STEPS,
        )  # fmt: skip
        if not reached:
            return None
        return float(start[0] + handover[0]), np.array(handover[1:])

    def _ride_cells(
        self,
        law: str,
        power_w: float,
        state: FloatArray,
        start_m: float,
        floor_mps: float,
        cap_mps: float,
        early: FloatArray,
    ) -> FixedRide:
        """Ride the compiled cells from ``state`` at ``start_m`` [m], after the states ``early`` at the first nodes."""
        from optivelo.ride import dopri_kernel

        assert self._table is not None
        code = {
            FULL_POWER: dopri_kernel.LAW_SETTING,
            CONSTANT_POWER: dopri_kernel.LAW_CONSTANT_POWER,
            HOLD_SPEED: dopri_kernel.LAW_HOLD_SPEED,
        }[law]
        knots, coefficients = self._table
        mass = self.problem.rider.mass_kg
        start, width, inputs, node = self._cells_from(start_m)
        if law == HOLD_SPEED:
            start, width, inputs, node = self._split_at_kinks((start, width, inputs, node), float(state[0]))
        elif law == CONSTANT_POWER:
            parts = _crawl_parts(width, inputs, mass, float(power_w))
            if np.any(parts > 1):
                start, width, inputs, node = self._split(start, width, inputs, node, parts)
        # each pass rides from the first cell the last one split: the cells before it do not change
        done, first_state = 0, state
        kept_states: list[FloatArray] = []
        kept_rates: list[FloatArray] = []
        for _ in range(_MAX_PASSES):
            rates = np.zeros((width.size - done, 7, 5))
            states, errors, stop, reason = dopri_kernel.law_cells(
                width[done:], inputs[done:], mass, first_state, knots, coefficients, code, float(power_w),
                floor_mps, cap_mps, CELL_RTOL, ABSOLUTE_TOLERANCE, rates,
            )  # fmt: skip
            parts = refined_parts(errors, width[done:], stop, reason == 3)
            if np.all(parts == 1):
                break
            good = int(np.argmax(parts > 1))
            kept_states.append(states[:good])
            kept_rates.append(rates[:good])
            first_state = states[good - 1] if good > 0 else first_state
            start, width, inputs, node = self._split(
                start, width, inputs, node, np.concatenate((np.ones(done + good, dtype=int), parts[good:]))
            )
            done += good
        else:
            raise _UnresolvedError(f"the cells of the {law} ride did not reach their tolerance in {_MAX_PASSES} passes")
        states = np.concatenate((*kept_states, states))
        rates = np.concatenate((*kept_rates, rates))
        stop = stop if stop < 0 else stop + done
        if kept_states:  # the ride split cells: the next one starts from them
            self._keep(start_m, (start, width, inputs, node))
        count = width.size if stop < 0 else stop
        reached = node[:count] >= 0
        x = self.problem.course.distance_m
        distance = np.concatenate((x[: early.shape[1]], x[node[:count][reached]]))
        table = np.hstack((early, states[:count][reached].T))
        if stop < 0:
            return FixedRide(distance, table, float(x[-1]), "end")
        before = states[stop - 1] if stop > 0 else state
        where = float(start[stop])
        if reason in (1, 2):
            level = floor_mps if reason == 1 else cap_mps
            where += _crossing(before, states[stop], rates[stop], float(width[stop]), level)
        return FixedRide(distance, table, where, _REASONS[int(reason)])

    def _split_at_kinks(self, cells: _CellArrays, speed_mps: float) -> _CellArrays:
        """Cells split where ``R(x, v)`` at the held speed changes sign: the kinks of ``max(R v, 0)``, ``max(-R, 0)``.

        Between two stage points of a cell where the sign differs, the root is found
        by bisection to :data:`_KINK_M`; a cell with several is split again.
        """
        for _ in range(_KINK_PASSES):
            start, width, inputs, node = cells
            sign = np.sign(_resistance(inputs, speed_mps))
            change = sign[:, 1:] != sign[:, :-1]
            kinked = np.flatnonzero(change.any(axis=1) & (width > 2.0 * _KINK_M))
            if not kinked.size:
                return cells
            first = np.argmax(change[kinked], axis=1)
            low = start[kinked] + width[kinked] * self._stages[first]
            high = start[kinked] + width[kinked] * self._stages[first + 1]
            low_sign = sign[kinked, first]
            while np.max(high - low) > _KINK_M:
                middle = 0.5 * (low + high)
                below = np.sign(_resistance(input_rows(self.problem, middle)[:, None, :], speed_mps)[:, 0]) == low_sign
                low, high = np.where(below, middle, low), np.where(below, high, middle)
            root = 0.5 * (low + high)
            inside = (root - start[kinked] > 0.5 * _KINK_M) & (start[kinked] + width[kinked] - root > 0.5 * _KINK_M)
            kinked, root = kinked[inside], root[inside]
            if not kinked.size:
                return cells
            parts = np.ones(width.size, dtype=int)
            parts[kinked] = 2
            owner = np.repeat(np.arange(width.size), parts)
            second = np.r_[False, owner[1:] == owner[:-1]]
            first_part = np.r_[owner[1:] == owner[:-1], False]
            new_start = start[owner]
            new_start[second] = root
            new_end = (start + width)[owner]
            new_end[first_part] = root
            new_width = new_end - new_start
            new_node = np.where(first_part, -1, node[owner])
            new_inputs = inputs[owner]
            fresh = np.flatnonzero(first_part | second)
            new_inputs[fresh] = self._stage_inputs(new_start[fresh], new_width[fresh])
            cells = (new_start, new_width, new_inputs, new_node)
        return cells

    def _split(
        self, start: FloatArray, width: FloatArray, inputs: FloatArray, node: NDArray[np.int_], parts: NDArray[np.int_]
    ) -> _CellArrays:
        """Cells split into ``parts`` equal cells each; the inputs of the new cells evaluated, the others kept."""
        split = split_cells(start, width, parts)
        new_inputs = split.rows(inputs, self._stage_inputs)
        return split.start_m, split.width_m, new_inputs, np.where(split.last, node[split.owner], -1)


def _frozen(ride: FixedRide) -> FixedRide:
    """The ride with its arrays read-only: it is remembered and handed to every caller."""
    ride.distance_m.setflags(write=False)
    ride.states.setflags(write=False)
    return ride


def _crawl_parts(width_m: FloatArray, inputs: FloatArray, mass_kg: float, power_w: float) -> NDArray[np.int_]:
    r"""Into how many cells to split each cell before a constant-power ride, for where the rider crawls.

    Where ``P`` barely carries the rider up a climb, the speed relaxes to the
    crawl speed ``v*`` of ``R(x, v*) v* = P`` over about ``l = m v*^3 / P`` (the
    state equation in distance is stiff: ``d(dv/dx)/dv ~ -P / (m v^3)``; 0.1 m at
    30 W up 11 % for 80 kg), and an explicit step over a wider cell is unstable:
    refined pass by pass, one climb at a time, the ride took minutes. Each cell is
    split up front to steps of at most :data:`_CRAWL_STEP` times the least ``l``
    at its stages (``v*`` by bisection); the passes then refine for accuracy alone.
    Only cells whose ``v*`` lies below the speed whose ``l`` fits the cell (``R v``
    there above ``P``) are searched: on most of a course, none.
    """
    parts = np.ones(width_m.size, dtype=int)
    fits = (power_w * np.abs(width_m) / (_CRAWL_STEP * mass_kg)) ** (1.0 / 3.0)  # l(fits) = width / _CRAWL_STEP
    crawling = np.flatnonzero(np.any(_resistance(inputs, fits[:, None]) * fits[:, None] > power_w, axis=1))
    if not crawling.size:
        return parts
    rows = inputs[crawling]
    low = np.zeros(rows.shape[:2])
    high = np.repeat(fits[crawling, None], rows.shape[1], axis=1)
    for _ in range(_CRAWL_BISECTIONS):
        middle = 0.5 * (low + high)
        short = _resistance(rows, middle) * middle < power_w
        low, high = np.where(short, middle, low), np.where(short, high, middle)
    length = mass_kg * np.min(high, axis=1) ** 3 / power_w
    split = np.ceil(np.abs(width_m[crawling]) / (_CRAWL_STEP * length))
    parts[crawling] = np.clip(split, 1, _MAX_CRAWL_SPLIT).astype(int)
    return parts


def _resistance(inputs: FloatArray, speed_mps: float | FloatArray) -> FloatArray:
    """``R(x, v)`` [N] (eq. 13) from the kernel's inputs, shape ``(n, s, 8)`` -> ``(n, s)``."""
    relative = speed_mps - inputs[..., 1]
    drag = inputs[..., 0] * np.sqrt(relative * relative + inputs[..., 2] ** 2) * relative
    return np.asarray(drag + inputs[..., 3] + inputs[..., 4] * speed_mps + inputs[..., 5], dtype=float)


def _crossing(before: FloatArray, after: FloatArray, rates: FloatArray, width_m: float, level_mps: float) -> float:
    """How far into a step [m] its dense output's speed crosses ``level_mps`` [m/s] (the step's end if it does not)."""
    from scipy.optimize import brentq

    from optivelo.ride.dopri_kernel import dense

    def excess(fraction: float) -> float:
        state = dense(before[None, :], after[None, :], rates[None], np.array([width_m]), np.array([fraction]))
        return float(state[0, 0]) - level_mps

    if excess(0.0) * excess(1.0) > 0.0:
        return width_m
    return width_m * float(brentq(excess, 0.0, 1.0, xtol=1e-12))


def _python_power(problem: Problem, law: str, power_w: float) -> Callable[[float, float], float]:
    """The law's power ``(x, v) -> P`` [W] on floats, for :func:`~optivelo.ride.simulate.integrate_state`."""
    rider = problem.rider
    if law == FULL_POWER:
        return lambda x, v: rider.max_power_at(v)
    if law == CONSTANT_POWER:
        return lambda x, v: min(power_w, rider.max_power_at(v))
    return lambda x, v: max(sum(problem.point_forces(x, v)) * v, 0.0)


def _python_brake(problem: Problem) -> Callable[[float, float], float]:
    """The brake force ``(x, v) -> B`` [N] holding the speed: ``max(-R, 0)``."""
    return lambda x, v: max(-sum(problem.point_forces(x, v)), 0.0)


def ride_fixed_law(
    problem: Problem,
    law: str,
    power_w: float = 0.0,
    *,
    start_speed_mps: float | None = None,
    floor_mps: float = 0.0,
    cap_mps: float = math.inf,
) -> FixedRide:
    """Ride the course from A under a fixed law, to B or to where the speed leaves ``[floor, cap]``.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind (its objective is not used).
    law : {"full power", "constant power", "hold speed"}
        :data:`FULL_POWER`, :data:`CONSTANT_POWER` (at ``power_w``) or :data:`HOLD_SPEED`.
    power_w : float
        ``P_0`` [W] of the constant power.
    start_speed_mps : float, optional
        The speed at A [m/s]; ``v_A`` by default.
    floor_mps, cap_mps : float
        The ride stops where the speed falls through ``floor_mps`` (a start below it
        rises through it) or passes ``cap_mps`` [m/s].

    Returns
    -------
    FixedRide
        The state at the course's nodes up to the stop.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    prepared = prepared_course(problem)
    speed = problem.boundary.start_speed_mps if start_speed_mps is None else start_speed_mps
    return prepared.ride(law, power_w, speed, floor_mps, cap_mps)


def prepared_course(problem: Problem) -> FixedLawCourse:
    """The problem's :class:`FixedLawCourse`: the one kept for its course, rider, resistance and wind, or a new one.

    The planning path rides full power for the target check and again for the
    proof of infeasibility, then the baselines, on one problem (or on copies of it
    with another objective): the cells and the rides are prepared once.
    """
    for kept in _COURSES:
        if kept.serves(problem):
            _COURSES.remove(kept)
            _COURSES.append(kept)
            return kept
    course = FixedLawCourse(problem)
    _COURSES.append(course)
    del _COURSES[:-_COURSES_KEPT]
    return course
