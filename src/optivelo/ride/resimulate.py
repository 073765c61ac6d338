"""The verification's re-simulation: the returned program ridden again by an integrator of its own.

Independent of the engines' integration (scipy's DOP853 in
:func:`~optivelo.ride.simulate.integrate_state` and the engines' own arcs and
quadratures), :func:`resimulate` rides a power program through the state equation
(8) with classical RK4 steps and step doubling (:mod:`~optivelo.ride.rk4_kernel`)
on cells that start as the program's node intervals (split at the course's
samples) and are split until every cell's local error estimate is below the
tolerance. From a standing start (below
:data:`~optivelo.ride.simulate.LAUNCH_SPEED_MPS`) the first metres are ridden
with the speed as the variable of integration (:func:`~optivelo.ride.rk4_kernel.launch`),
where the equation in distance is singular. The inputs are evaluated from the raw
course, resistance, wind and rider objects (their fields), not from
:meth:`~optivelo.model.problem.Problem.inputs` or any engine's cached arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import pairwise
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.errors import VerificationError
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.ride.simulate import (
    LAUNCH_SPEED_MPS,
    STALL_SPEED_MPS,
    ControlLaw,
    PowerProgram,
    ProgramSegment,
    Trajectory,
    evaluate_law,
    simulate,
)

__all__ = ["RESIMULATION_RTOL", "resimulate"]

IntArray = NDArray[np.int_]
BoolArray = NDArray[np.bool_]

RESIMULATION_RTOL = 1e-11
"""Relative tolerance of each cell's local error [-], well below the verification's checks."""
_MAX_PASSES = 400
"""Refinements of the cells before the re-simulation gives up."""
_MAX_SPLIT = 64
"""A cell is split into at most this many in one pass."""
_SPEED_CHANGE = 4e-3
"""Largest relative change of the expected speed over a cell before a first ride (:meth:`_Cells.graded`) [-]."""
_SPARE_ROWS = 0.5
"""Rows of inputs kept free for the refinements, per cell of the first ride [-] (the table grows if need be)."""
_KNOT_MARGIN_M = 1e-6
"""A sample of the course this close to a cell's end [m] does not split the cell."""
LAUNCH_RTOL = 1e-10
"""Least relative tolerance of the launch [-]: it lasts a few hundredths of a second of the ride."""
_LAUNCH_ATOL = np.array([1e-12, 1e-12, 1e-12, 1e-9, 1e-9, 1e-9])
"""Absolute tolerances of the launch's ``(x [m], v [m/s], t [s], E, W_D, W_F [J])``."""
_LAUNCH_STEPS = 8
"""Steps of the speed of the first try of a launch [-]."""
_LAUNCH_DOUBLINGS = 14
"""Doublings of the launch's steps before the re-simulation gives up."""
_POSITION_TOLERANCE_M = 1e-12
"""The launch's stages are where their inputs were evaluated once they move by less than this [m]."""
_LAUNCH_SPARE_ROWS = 8
"""Rows of inputs for steps cut at nodes, on top of the launch's steps, at first [-]."""
_REASONS: tuple[Literal["launched", "node", "slow"], ...] = ("launched", "node", "slow")
"""The reasons of :func:`~optivelo.ride.rk4_kernel.launch`, by its codes."""


def resimulate(
    problem: Problem,
    program: PowerProgram,
    start_speed_mps: float | None = None,
    rtol: float = RESIMULATION_RTOL,
    compiled: bool = True,
    expected: tuple[FloatArray, FloatArray] | None = None,
) -> Trajectory:
    """Ride a power program from A to B, as :func:`~optivelo.ride.simulate.simulate` does, by the verification's RK4.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance and wind, evaluated from their fields.
    program : PowerProgram
        ``eta(x)`` and the brake force from A to B.
    start_speed_mps : float, optional
        ``v_A`` [m/s]; the problem's by default. Below
        :data:`~optivelo.ride.simulate.LAUNCH_SPEED_MPS` (from standing, ``v_A = 0``)
        the ride starts with the speed as the variable (:func:`_launch`), up to that
        speed or the first node.
    rtol : float
        Relative tolerance of each cell's local error [-].
    compiled : bool
        Run the numba-compiled kernels (``False``: their plain Python loops, the references).
    expected : (ndarray, ndarray), optional
        Distances [m] and the speeds [m/s] the plan claims there: cells over which
        they change by more than :data:`_SPEED_CHANGE` are split beforehand into
        cells over which they would not (:meth:`_Cells.graded`), rather than after a
        first ride finds them too coarse. Only where the cells start; the errors are
        checked on every cell all the same.

    Returns
    -------
    Trajectory
        The state at every node of the program (a stop ends it early).

    Notes
    -----
    A rider whose ``N(v)`` is a Python function (neither a number nor a
    :class:`~optivelo.model.rider.PowerTable`) is ridden by
    :func:`~optivelo.ride.simulate.simulate` instead, which the kernel cannot call into.

    Raises
    ------
    VerificationError
        If the cells cannot be refined to the tolerance.
    """
    from optivelo.model.kernels import power_table

    speed = problem.boundary.start_speed_mps if start_speed_mps is None else start_speed_mps
    table = power_table(problem.rider)
    if table is None:  # N(v) is a Python function the kernel cannot call
        return simulate(problem, program, speed, rtol=rtol)
    cells = _Cells.of(program, np.asarray(problem.course.distance_m, dtype=float), expected)
    inputs = _Inputs(problem, program)
    start = np.array([cells.start_m[0], speed, 0.0, 0.0, 0.0, 0.0])
    if speed >= LAUNCH_SPEED_MPS:
        return _ride(problem, inputs, cells, start, start[None, :], table, rtol, compiled)
    launched = _launch(problem, inputs, cells, speed, table, rtol, compiled)
    if launched is None:
        return _Cells.trajectory_of(start[None, :], float(start[0]))
    passed = launched.nodes.shape[0]
    head = np.vstack([start, launched.nodes[cells.node[:passed]]])
    if launched.reason == "node":  # the launch rode the whole program
        return _Cells.trajectory_of(head, None)
    cells = cells.after(passed, float(launched.state[0]))
    return _ride(problem, inputs, cells, launched.state, head, table, rtol, compiled)


def _ride(
    problem: Problem,
    inputs: _Inputs,
    cells: _Cells,
    start: FloatArray,
    head: FloatArray,
    power: tuple[FloatArray, FloatArray],
    rtol: float,
    compiled: bool,
) -> Trajectory:
    """Ride the cells in distance from ``start = (x, v, t, E, W_D, W_F)``, refining them to the tolerance.

    ``head`` holds the rows ``(x, v, t, E, W_D, W_F)`` of the nodes before the cells
    (the start at least). A cell too coarse is split, and the new cells alone ridden
    again for their errors, each run of them from the speed where it starts; once
    every cell is fine, a ride over all of them from the first that changed gives the
    state (and is refined further if a cell fails there: it starts a little
    differently from the partial ride). Between two rides, one compiled call
    (:func:`~optivelo.ride.refine_kernel.after_ride`) says what to ride next; the
    inputs of new cells are evaluated here.
    """
    from optivelo.ride import refine_kernel, rk4_kernel

    kernel = rk4_kernel.ride_cells if compiled else rk4_kernel.python_ride_cells
    after_ride = refine_kernel.after_ride if compiled else refine_kernel.python_after_ride
    knots, coefficients = power
    mass = problem.rider.mass_kg
    table, index = cells.inputs(inputs, int(_SPARE_ROWS * cells.size))
    first = np.full(cells.size, np.nan)
    first[0] = start[1]
    refined = refine_kernel.Refined(
        refine_kernel.RIDE_ALL, cells.start_m, cells.end_m, cells.segment, cells.node, index, 0,
        np.zeros(cells.size), np.full(cells.size, np.nan), np.zeros((0, 5)), np.zeros(0, dtype=np.int64), 0, first,
        np.zeros((0, 5)), -1,
    )  # fmt: skip
    for _ in range(_MAX_PASSES):
        full = refined.action == refine_kernel.RIDE_ALL
        width = refined.end_m - refined.start_m
        if full:
            kept = refined.kept
            ride = kernel(width[kept:], table.rows, refined.point_rows[kept - refined.base:], mass, refined.first_mps,
                          knots, coefficients, STALL_SPEED_MPS, rtol)  # fmt: skip
        else:
            ride = kernel(width[refined.fresh], table.rows, refined.point_rows[refined.fresh - refined.base], mass,
                          refined.first_mps, knots, coefficients, STALL_SPEED_MPS, rtol)  # fmt: skip
        refined = refine_kernel.Refined(*after_ride(
            full, *ride, (refined.start_m, refined.end_m, refined.segment, refined.node),
            (refined.point_rows, refined.base), refined.errors, refined.speeds, refined.ridden,
            (refined.kept, refined.fresh, refined.first_mps), float(start[1]),
        ))  # fmt: skip
        if refined.action == refine_kernel.DONE:
            columns = refine_kernel.node_columns(head, refined.states, refined.stalled, refined.end_m, refined.node,
                                                 np.ascontiguousarray(start[2:]))  # fmt: skip
            stalled_at_m = None if refined.stalled < 0 else float(refined.start_m[refined.stalled])
            x, v, t, e, drag, rolling = columns
            return Trajectory(x, v, t, e, drag, rolling, stalled_at_m=stalled_at_m)
        if refined.action == refine_kernel.RIDE_NEW:
            fresh = refined.fresh
            new = _Cells(refined.start_m[fresh], refined.end_m[fresh], refined.segment[fresh], refined.node[fresh])
            refined.point_rows[fresh - refined.base] = table.append(*new.inputs(inputs))
    raise VerificationError(f"the re-simulation did not reach its tolerance {rtol:g} in {_MAX_PASSES} refinements")


class _Launched(NamedTuple):
    """Where a launch stopped, and why: ``(x, v, t, E, W_D, W_F)`` there and at the nodes it passed."""

    state: FloatArray
    reason: Literal["launched", "node", "slow"]
    nodes: FloatArray

    def agrees_with(self, other: _Launched, rtol: float) -> bool:
        """Whether two launches stopped alike, their states within ``rtol`` (and :data:`_LAUNCH_ATOL`)."""
        if self.reason != other.reason or self.nodes.shape != other.nodes.shape:
            return False
        mine, theirs = np.vstack([self.nodes, self.state]), np.vstack([other.nodes, other.state])
        return bool(np.all(np.abs(mine - theirs) <= 15.0 * (rtol * np.abs(mine) + _LAUNCH_ATOL)))


def _launch(
    problem: Problem,
    inputs: _Inputs,
    cells: _Cells,
    speed_mps: float,
    table: tuple[FloatArray, FloatArray],
    rtol: float,
    compiled: bool,
) -> _Launched | None:
    """The ride in speed from ``v_A`` below the launch speed up to it (:func:`rk4_kernel.launch`).

    Equal steps of the speed, their number doubled until two rides agree to
    ``max(rtol, LAUNCH_RTOL)``: the error of the finer, a fourth-order method's,
    is a fifteenth of the difference (Richardson). Where the rider stops
    accelerating below the launch speed, the launch ends at the last speed both
    reach and the ride in distance takes over.

    Returns
    -------
    _Launched or None
        ``None`` if the rider cannot move off (no push at standing).

    Raises
    ------
    VerificationError
        If the steps cannot be made fine enough.
    """
    tolerance = max(rtol, LAUNCH_RTOL)
    end_speed, steps = LAUNCH_SPEED_MPS, _LAUNCH_STEPS
    coarse = _launch_with(problem, inputs, cells, speed_mps, end_speed, steps, table, compiled)
    for _ in range(_LAUNCH_DOUBLINGS):
        if coarse.reason == "slow":  # it stops accelerating: launch only as far as it does
            reached = float(coarse.state[1])
            if reached <= speed_mps:
                return None if speed_mps == 0.0 else coarse
            end_speed = reached
            coarse = _launch_with(problem, inputs, cells, speed_mps, end_speed, steps, table, compiled)
            continue
        fine = _launch_with(problem, inputs, cells, speed_mps, end_speed, 2 * steps, table, compiled)
        if fine.agrees_with(coarse, tolerance):
            return fine
        coarse, steps = fine, 2 * steps
    raise VerificationError(f"the re-simulated start from standing did not reach its tolerance {tolerance:g}")


def _launch_with(
    problem: Problem,
    inputs: _Inputs,
    cells: _Cells,
    speed_mps: float,
    end_speed_mps: float,
    steps: int,
    table: tuple[FloatArray, FloatArray],
    compiled: bool,
) -> _Launched:
    """The launch in ``steps`` steps of the speed up to ``end_speed_mps``, its stages' inputs where the stages are.

    The inputs are evaluated at guessed positions (at first all at ``x_A``), the
    launch ridden, and the inputs evaluated again where its stages were, until no
    stage moves by more than :data:`_POSITION_TOLERANCE_M` nor to another cell.
    """
    from optivelo.ride import rk4_kernel

    kernel = rk4_kernel.launch if compiled else rk4_kernel.python_launch
    guess = np.full((steps + _LAUNCH_SPARE_ROWS, 4), cells.start_m[0])
    guess_cells = np.zeros(guess.shape[0], dtype=int)
    node_states = np.empty((cells.size, 6))
    for _ in range(_MAX_PASSES):
        x = np.clip(guess, cells.start_m[guess_cells, None], cells.end_m[guess_cells, None])
        rows = inputs.at(x, cells.segment[guess_cells])
        positions, row_cells = np.empty(guess.shape), np.empty(guess.shape[0], dtype=int)
        state, ridden, passed, reason = kernel(
            steps, rows, positions, row_cells, node_states, cells.end_m, problem.rider.mass_kg,
            (float(cells.start_m[0]), speed_mps), end_speed_mps, *table,
        )  # fmt: skip
        positions[ridden:], row_cells[ridden:] = positions[ridden - 1, -1], row_cells[ridden - 1]
        if reason == rk4_kernel.MORE_ROWS:
            positions = np.vstack([positions, np.repeat(positions[-1:], guess.shape[0], axis=0)])
            row_cells = np.concatenate([row_cells, np.full(guess.shape[0], row_cells[-1])])
        elif np.array_equal(row_cells[:ridden], guess_cells[:ridden]) and (
            np.max(np.abs(positions[:ridden] - guess[:ridden])) <= _POSITION_TOLERANCE_M
        ):
            return _Launched(np.asarray(state, dtype=float), _REASONS[reason], node_states[:passed].copy())
        guess, guess_cells = positions, row_cells
    raise VerificationError(f"the re-simulated start from standing did not settle in {_MAX_PASSES} passes")


class _Cells:
    """The cells of integration: where each starts and ends [m], its segment, and whether a program node ends it.

    They start as the program's node intervals, split at the course's samples (:meth:`aligned`).
    """

    def __init__(self, start_m: FloatArray, end_m: FloatArray, segment: IntArray, node: BoolArray) -> None:
        self.start_m = start_m
        self.end_m = end_m
        self.width_m = end_m - start_m
        self.segment = segment
        self.node = node

    @classmethod
    def of(
        cls, program: PowerProgram, knots_m: FloatArray, expected: tuple[FloatArray, FloatArray] | None = None
    ) -> _Cells:
        """The program's node intervals, split at the course's samples and where the expected speed changes much.

        RK4 keeps its order only where the rates are smooth: a cell across a knot of
        the PCHIP profile (its grade is continuous, not smooth) would be split many
        times over, so each node interval is split at the samples ``knots_m`` [m]
        inside it (one within :data:`_KNOT_MARGIN_M` of its end is left alone). RK4's
        local error grows as the fifth power of the relative change of the speed over
        a cell: where the ``expected`` speeds (distances [m], speeds [m/s]) change by
        ``c`` times :data:`_SPEED_CHANGE` over a part, it is split into ``ceil(c)``
        equal cells (at most :data:`_MAX_SPLIT`). One compiled pass
        (:func:`~optivelo.ride.rk4_kernel.program_cells`).
        """
        from optivelo.ride.rk4_kernel import program_cells

        x = [np.asarray(s.distance_m, dtype=float) for s in program.segments]
        start = np.concatenate([n[:-1] for n in x])
        end = np.concatenate([n[1:] for n in x])
        segment = np.repeat(np.arange(len(x)), [n.size - 1 for n in x])
        at, speed = (np.empty(0), np.empty(0)) if expected is None else expected
        start, end, owner, last = program_cells(
            start, end, knots_m, _KNOT_MARGIN_M, np.asarray(at, dtype=float), np.asarray(speed, dtype=float),
            _SPEED_CHANGE, LAUNCH_SPEED_MPS, _MAX_SPLIT,
        )  # fmt: skip
        return cls(start, end, segment[owner], last)

    @property
    def size(self) -> int:
        """The number of cells."""
        return int(self.start_m.size)

    def after(self, count: int, distance_m: float) -> _Cells:
        """The cells after the first ``count``, the next starting at ``distance_m`` [m] (inside it)."""
        start = self.start_m[count:].copy()
        start[0] = distance_m
        return _Cells(start, self.end_m[count:], self.segment[count:], self.node[count:])

    def inputs(self, inputs: _Inputs, spare: int = 0) -> tuple[_Table, IntArray]:
        """The kernel's inputs at the points of the cells, as :meth:`_Inputs.table` gives them (``spare`` rows more)."""
        from optivelo.ride.rk4_kernel import cell_points

        points, index, chained = cell_points(self.start_m, self.width_m, self.end_m)
        return inputs.rows_table(points, index, chained, self.segment, spare)

    @staticmethod
    def trajectory_of(rows: FloatArray, stalled_at_m: float | None) -> Trajectory:
        """The trajectory of rows ``(x, v, t, E, W_D, W_F)``, one a node."""
        x, v, t, e, drag, rolling = rows.T
        return Trajectory(x, v, t, e, drag, rolling, stalled_at_m=stalled_at_m)


class _Inputs:
    """The kernels' inputs along the course: the raw fields of the course, resistance, wind and rider, and the controls.

    Each field and each segment's control is looked up once; :meth:`at` evaluates them on arrays.
    """

    def __init__(self, problem: Problem, program: PowerProgram) -> None:
        course, resistance = problem.course, problem.resistance
        tail, cross = problem.wind.components(course.heading_deg)
        weight = problem.rider.mass_kg * problem.gravity_mps2
        self._columns: list[tuple[Field, float, bool]] = [
            (resistance.drag_coefficient_kg_per_m, 1.0, False),
            (tail, 1.0, False),
            (cross, 1.0, False),
            (resistance.rolling_force_n, 1.0, False),
            (resistance.rolling_force_speed_slope_n_s_per_m, 1.0, False),
            (course.elevation_m, weight, True),
        ]
        self._controls = [_controls(segment) for segment in program.segments]
        self._constants = np.zeros(8)
        for column, (field, scale, derivative) in enumerate(self._columns):
            if field.is_constant and not derivative:
                self._constants[column] = scale * float(field.at(0.0))
        self._varying = [column for column, (field, _, _) in enumerate(self._columns) if not field.is_constant]
        self._varying_columns = np.array(self._varying, dtype=np.int64)
        self._segment_numbers = np.arange(len(self._controls) + 1)

    def at(self, x: FloatArray, segments: IntArray) -> FloatArray:
        """The inputs at points ``x`` [m], shape ``(n, p)``, row ``i`` in the segment ``segments[i]`` (sorted).

        Shape ``(n, p, 8)``: the columns of :data:`~optivelo.model.kernels.INPUT_COLUMNS`
        (:meth:`table`'s rows spread over the points).
        """
        table, index = self.table(x, segments)
        return np.take(table.rows, index, axis=0)  # np.take: a fancy index on rows is several times slower

    def table(self, x: FloatArray, segments: IntArray, spare: int = 0) -> tuple[_Table, IntArray]:
        """The inputs at points ``x`` [m], shape ``(n, p)``, row ``i`` in the segment ``segments[i]`` (sorted).

        A table of rows, the columns of :data:`~optivelo.model.kernels.INPUT_COLUMNS` (with
        room for ``spare`` more), and the row of each point, shape ``(n, p)``. Where each
        row's last point is the next row's first (cells end to end), the fields are
        evaluated at the ``n (p - 1) + 1`` distinct points only, the two rows sharing one;
        but a control at the point where its segment ends is its own segment's, not the
        next one's: that point has a row of its own, after the others, with its segment's controls.
        """
        n, p = x.shape
        if n < 2 or not (x[:-1, -1] == x[1:, 0]).all():  # not end to end: every point on its own
            return self.rows_table(x.ravel(), np.arange(n * p).reshape(n, p), False, segments, spare)
        points = np.concatenate((x[:, :-1].ravel(), x[-1:, -1]))
        index = (p - 1) * np.arange(n)[:, None] + np.arange(p)[None, :]
        return self.rows_table(points, index, True, segments, spare)

    def rows_table(
        self, points: FloatArray, index: IntArray, chained: bool, segments: IntArray, spare: int = 0
    ) -> tuple[_Table, IntArray]:
        """:meth:`table` from the distinct points [m] and each row's points in them, ``index`` (updated, returned).

        ``chained``: the rows are end to end, row ``i``'s points ``(p - 1) i`` on (else ``p i`` on).
        """
        p = index.shape[1]
        if not chained:
            rows, _ = self._rows(points, np.repeat(segments, p), 1, 0, spare)
            return _Table(rows, points.size), index
        rows, ends = self._rows(points, segments, p - 1, 1, len(self._controls) + spare)
        for k, (row, values) in enumerate(ends):  # the last point of a segment's last cell: that segment's controls
            extra = rows[points.size + k]
            extra[:6] = rows[index[row, -1], :6]
            extra[6:] = values
            index[row, -1] = points.size + k
        return _Table(rows, points.size + len(ends)), index

    def _rows(
        self, points: FloatArray, segments: IntArray, stride: int, shared: int, spare: int
    ) -> tuple[FloatArray, list[tuple[int, FloatArray]]]:
        """The inputs at ``points`` [m], shape ``(len(points) + spare, 8)``; cell ``i`` holds points ``i stride`` on.

        Each segment's controls are evaluated at its cells' points, ``shared`` more
        (the point its last cell ends at, the next cell's first); the next segment's
        values are written over that point, and the segment's own are returned as
        ``(cell, (setting, brake))`` to put back at the cell's end. The last ``spare``
        rows are left unset.
        """
        from optivelo.ride.rk4_kernel import fill_rows

        n = points.size
        values = np.empty((len(self._varying), n))
        weight: FloatArray | None = None
        for k, column in enumerate(self._varying):
            field, scale, derivative = self._columns[column]
            evaluated = np.asarray(field.derivative(points) if derivative else field(points), dtype=float)
            np.multiply(evaluated, scale, out=values[k])  # scale * evaluated, written where it is kept
            if column == 5:
                weight = values[k]
        if weight is None:  # a flat course: m g h' is the constant
            weight = np.full(n, self._constants[5])
        controls = np.empty((2, n))  # the power setting and the brake force at each point
        bounds = np.searchsorted(segments, self._segment_numbers)
        ends: list[tuple[int, FloatArray]] = []
        for (setting, brake), (i, j) in zip(self._controls, pairwise(bounds.tolist()), strict=True):
            if j > i:
                here = slice(i * stride, j * stride + shared)
                block = controls[:, here]
                block[0] = _evaluated(setting, points[here], weight[here])
                block[1] = 0.0 if brake is None else _evaluated(brake, points[here], weight[here])
                if shared and j < segments.size:
                    ends.append((j - 1, block[:, -1].copy()))
        buffer = np.empty((n + spare, 8))
        fill_rows(buffer, self._constants, self._varying_columns, values, controls)
        return buffer, ends


class _Table:
    """Rows of the kernels' inputs (:data:`~optivelo.model.kernels.INPUT_COLUMNS`), the first ``used`` set, room after.

    The kernels read the rows through an index; rows for new cells are appended
    where there is room, so the table is not copied at each refinement.
    """

    def __init__(self, rows: FloatArray, used: int) -> None:
        self.rows = rows
        self.used = used

    def append(self, other: _Table, index: IntArray) -> IntArray:
        """Append ``other``'s rows; ``index`` (rows of ``other``) shifted to where they now are."""
        count = other.used
        if self.used + count > self.rows.shape[0]:
            grown = np.empty((2 * (self.used + count), self.rows.shape[1]))
            grown[: self.used] = self.rows[: self.used]
            self.rows = grown
        self.rows[self.used : self.used + count] = other.rows[:count]
        shifted = index + self.used
        self.used += count
        return shifted


def _evaluated(control: Control, x: FloatArray, weight_n: FloatArray) -> FloatArray | float:
    """A control at points ``x`` [m], where the weight's component along the route is ``weight_n`` [N].

    A constant's value without evaluating it on the array; a segment's own law from
    ``weight_n`` where it depends on the distance through it alone
    (:attr:`~optivelo.ride.simulate.ControlLaw.of_weight`).
    """
    if isinstance(control, float):
        return control
    if isinstance(control, Field) and control.constant_value is not None:
        return control.constant_value
    if isinstance(control, ControlLaw):
        return control.of_weight(weight_n) if control.of_weight is not None else evaluate_law(control, x)
    return np.asarray(control(x), dtype=float)


Control = Callable[[FloatArray], FloatArray] | ControlLaw | float
"""A control along the course on arrays, ``x [m] -> value``, a segment's own law, or its value where it is constant."""


def _controls(segment: ProgramSegment) -> tuple[Control, Control | None]:
    """The power setting [-] and the brake force [N] (``None``: no braking) of a segment, on arrays of distances."""
    setting = _on_arrays(segment.setting_function, segment.distance_m, segment.power_setting)
    brakes = segment.brake_force_n is not None and bool(np.any(np.asarray(segment.brake_force_n) > 0.0))
    if segment.brake_function is None and not brakes:
        return setting, None
    return setting, _on_arrays(segment.brake_function, segment.distance_m, segment.brake_force_n)


def _on_arrays(law: Callable[[float], float] | None, distance_m: FloatArray, samples: FloatArray | None) -> Control:
    """A segment's own law (on arrays), or else its samples interpolated as the program says (PCHIP)."""
    if isinstance(law, ControlLaw):
        return law
    if law is not None:
        return lambda x: evaluate_law(law, x)
    assert samples is not None
    values = np.asarray(samples, dtype=float).tolist()
    if values.count(values[0]) == len(values):  # a constant (a critical-power rider's interval): no field to build
        return float(values[0])
    return Field.from_samples(distance_m, samples)
