"""The verification's re-simulation: the returned program ridden again by an integrator of its own.

Independent of the engines' integration (scipy's DOP853 in
:func:`~optivelo.ride.simulate.integrate_state` and the engines' own arcs and
quadratures), :func:`resimulate` rides a power program through the state equation
(8) with classical RK4 steps and step doubling (:mod:`~optivelo.ride.rk4_kernel`)
on cells that start as the program's node intervals and are split until every
cell's local error estimate is below the tolerance. The inputs are evaluated
from the raw course, resistance, wind and rider objects (their fields), not from
:meth:`~optivelo.model.problem.Problem.inputs` or any engine's cached arrays.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.errors import VerificationError
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.ride.simulate import STALL_SPEED_MPS, PowerProgram, ProgramSegment, Trajectory, evaluate_law, simulate

__all__ = ["RESIMULATION_RTOL", "resimulate"]

IntArray = NDArray[np.int_]
BoolArray = NDArray[np.bool_]

RESIMULATION_RTOL = 1e-11
"""Relative tolerance of each cell's local error [-], well below the verification's checks."""
_MAX_PASSES = 40
"""Refinements of the cells before the re-simulation gives up."""
_MAX_SPLIT = 64
"""A cell is split into at most this many in one pass."""
_SMALLEST_CELL_M = 1e-4
"""A cell where the ride stalls is split until it is this narrow [m]."""
_STALL_SPLIT = 8
"""Into how many cells a cell where the ride stalls is split [-]."""


def resimulate(
    problem: Problem,
    program: PowerProgram,
    start_speed_mps: float | None = None,
    rtol: float = RESIMULATION_RTOL,
    compiled: bool = True,
) -> Trajectory:
    """Ride a power program from A to B, as :func:`~optivelo.ride.simulate.simulate` does, by the verification's RK4.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance and wind, evaluated from their fields.
    program : PowerProgram
        ``eta(x)`` and the brake force from A to B.
    start_speed_mps : float, optional
        ``v_A`` [m/s]; the problem's by default.
    rtol : float
        Relative tolerance of each cell's local error [-].
    compiled : bool
        Run the numba-compiled kernel (``False``: its plain Python loop, the reference).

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
    from optivelo.ride import rk4_kernel

    kernel = rk4_kernel.ride_cells if compiled else rk4_kernel.python_ride_cells
    speed = problem.boundary.start_speed_mps if start_speed_mps is None else start_speed_mps
    table = power_table(problem.rider)
    if table is None:  # N(v) is a Python function the kernel cannot call
        return simulate(problem, program, speed, rtol=rtol)
    knots, coefficients = table
    cells = _Cells.of(program)
    inputs = cells.inputs(problem, program, np.arange(cells.size))
    for _ in range(_MAX_PASSES):
        states, errors, stalled = kernel(
            cells.width_m, inputs, problem.rider.mass_kg, speed, knots, coefficients, STALL_SPEED_MPS, rtol
        )
        coarse = errors > 1.0
        parts = np.ones(cells.size, dtype=int)
        parts[coarse] = np.clip(np.ceil(1.5 * errors[coarse] ** 0.2), 2, _MAX_SPLIT).astype(int)
        if stalled >= 0:  # a stage below the stall speed: a stall, or a cell too wide for the speed's change
            parts[stalled:] = 1
            parts[stalled] = _STALL_SPLIT if cells.width_m[stalled] > _SMALLEST_CELL_M else 1
        if np.all(parts == 1):
            return cells.trajectory(speed, states, stalled)
        cells, kept = cells.split(parts)
        fresh = np.flatnonzero(kept < 0)
        new_inputs = np.empty((cells.size, *inputs.shape[1:]))
        new_inputs[kept >= 0] = inputs[kept[kept >= 0]]
        new_inputs[fresh] = cells.inputs(problem, program, fresh)
        inputs = new_inputs
    raise VerificationError(f"the re-simulation did not reach its tolerance {rtol:g} in {_MAX_PASSES} refinements")


class _Cells:
    """The cells of integration: where each starts and ends [m], its segment, and whether a program node ends it."""

    def __init__(self, start_m: FloatArray, end_m: FloatArray, segment: IntArray, node: BoolArray) -> None:
        self.start_m = start_m
        self.end_m = end_m
        self.width_m = end_m - start_m
        self.segment = segment
        self.node = node

    @classmethod
    def of(cls, program: PowerProgram) -> _Cells:
        """One cell per node interval of each segment."""
        x = [np.asarray(s.distance_m, dtype=float) for s in program.segments]
        start = np.concatenate([n[:-1] for n in x])
        end = np.concatenate([n[1:] for n in x])
        segment = np.concatenate([np.full(n.size - 1, k) for k, n in enumerate(x)])
        return cls(start, end, segment, np.ones(start.size, dtype=bool))

    @property
    def size(self) -> int:
        """The number of cells."""
        return int(self.start_m.size)

    def split(self, parts: IntArray) -> tuple[_Cells, IntArray]:
        """Each cell into ``parts`` equal cells; and, per new cell, the old cell it is (-1 for a part)."""
        owner = np.repeat(np.arange(self.size), parts)
        offset = np.arange(owner.size) - np.repeat(np.cumsum(parts) - parts, parts)
        last = offset == parts[owner] - 1
        end = np.where(last, self.end_m[owner], self.start_m[owner] + (offset + 1) * self.width_m[owner] / parts[owner])
        start = np.where(offset == 0, self.start_m[owner], np.roll(end, 1))
        kept = np.where(parts[owner] == 1, owner, -1)
        return _Cells(start, end, self.segment[owner], self.node[owner] & last), kept

    def inputs(self, problem: Problem, program: PowerProgram, which: IntArray) -> FloatArray:
        """The kernel's inputs at the points of the cells ``which`` (in order), shape ``(len(which), 5, 8)``."""
        from optivelo.ride.rk4_kernel import POINTS

        x = self.start_m[which, None] + self.width_m[which, None] * np.asarray(POINTS)[None, :]
        course, resistance = problem.course, problem.resistance
        tail, cross = problem.wind.components(course.heading_deg)
        inputs = np.zeros((*x.shape, 8))
        _fill(inputs[..., 0], resistance.drag_coefficient_kg_per_m, x)
        _fill(inputs[..., 1], tail, x)
        _fill(inputs[..., 2], cross, x)
        _fill(inputs[..., 3], resistance.rolling_force_n, x)
        _fill(inputs[..., 4], resistance.rolling_force_speed_slope_n_s_per_m, x)
        _fill(inputs[..., 5], course.elevation_m, x, problem.rider.mass_kg * problem.gravity_mps2, derivative=True)
        segments = self.segment[which]
        bounds = np.searchsorted(segments, np.arange(len(program.segments) + 1))
        for k, (i, j) in enumerate(pairwise(bounds.tolist())):
            if j > i:
                inputs[i:j, :, 6], inputs[i:j, :, 7] = _controls(program.segments[k], x[i:j])
        return inputs

    def trajectory(self, speed_mps: float, states: FloatArray, stalled: int) -> Trajectory:
        """The state at the program's nodes, up to a stall."""
        end = self.size if stalled < 0 else stalled
        at_node = np.flatnonzero(self.node[:end])
        x = np.concatenate((self.start_m[:1], self.end_m[at_node]))
        v, t, e, drag, rolling = np.vstack([[speed_mps, 0.0, 0.0, 0.0, 0.0], states[at_node]]).T
        stalled_at = None if stalled < 0 else float(self.start_m[stalled])
        return Trajectory(x, v, t, e, drag, rolling, stalled_at_m=stalled_at)


def _fill(column: FloatArray, field: Field, x: FloatArray, scale: float = 1.0, derivative: bool = False) -> None:
    """Write ``scale`` times a field's value (or slope) at ``x`` into ``column``; a constant without evaluating it."""
    if field.is_constant:
        column[...] = 0.0 if derivative else scale * float(field.at(0.0))
    else:
        column[...] = scale * (field.derivative(x) if derivative else field(x))


def _controls(segment: ProgramSegment, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The power setting [-] and the brake force [N] of a segment at points ``x`` [m]."""
    if segment.setting_function is not None:
        setting = evaluate_law(segment.setting_function, x)
    else:
        setting = Field.from_samples(segment.distance_m, segment.power_setting)(x)
    brake = np.zeros(x.shape)
    if segment.brake_function is not None:
        brake = evaluate_law(segment.brake_function, x)
    elif segment.brake_force_n is not None and np.any(np.asarray(segment.brake_force_n) > 0.0):
        brake = Field.from_samples(segment.distance_m, segment.brake_force_n)(x)
    return setting, brake
