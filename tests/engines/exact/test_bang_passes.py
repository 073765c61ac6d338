"""The bang arcs' compiled passes (engines.exact.bang, adjoint_kernel.bang_passes) against the per-cell path.

``bang_arc`` rides, splits and re-rides its cells in one compiled call, the new
cells' inputs evaluated from the fields' PCHIP pieces
(:func:`optivelo.model.kernels.table_rows`). Here the inputs are checked against
scipy's evaluation of the same fields (``input_rows``), and whole arcs against
the per-cell path written out below: one pass of ``adjoint_cells`` at a time, the
cells split by ``ride.cells`` in Python, every input evaluated by ``input_rows`` and
``V`` at every end on arrays -- the arcs must come out the same, event and all.
"""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from optivelo.arrays import FloatArray
from optivelo.engines.exact.bang import BangEvents, bang_arc
from optivelo.engines.exact.steep import ADJOINT_ATOL, ADJOINT_RTOL
from optivelo.model.fields import Field
from optivelo.model.kernels import input_rows, input_tables, power_table, table_rows
from optivelo.ride.cells import refined_parts, split_cells
from optivelo.ride.dopri_kernel import STAGES
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, paper_problem


def _sampled_problem() -> ov.Problem:
    """A 3 km course of rolling hills up to 9 % and a drag that changes along it, both sampled every 25 m."""
    x = np.linspace(0.0, 3000.0, 121)
    elevation = 40.0 * np.sin(x / 300.0) + 15.0 * np.sin(x / 70.0)
    course = ov.Course.from_samples(x, elevation)
    drag = Field.from_samples(x, PAPER_DRAG_KG_PER_M * (1.0 + 0.1 * np.cos(x / 500.0)))
    resistance = ov.Resistance(drag, Field.constant(PAPER_ROLLING_N))
    return paper_problem(course=course, resistance=resistance)


def _cruise(distance_m: FloatArray) -> FloatArray:
    """A stand-in cruise law ``V(x)`` [m/s] that varies along the course."""
    return 11.0 + 0.5 * np.sin(np.asarray(distance_m, dtype=float) / 150.0)


def test_table_rows_are_scipys_inputs() -> None:
    problem = _sampled_problem()
    tables = input_tables(problem)
    assert tables is not None
    grid = problem.course.distance_m
    x = np.sort(np.concatenate((grid, grid[:-1] + 1e-3, np.random.default_rng(3).uniform(-50.0, 3050.0, 20_000))))
    ours = np.zeros((x.size, 8))
    table_rows(x, *tables, ours)
    theirs = input_rows(problem, x, 0.0)
    assert np.array_equal(ours, theirs)  # scipy's PPoly evaluation, operation for operation
    assert np.ptp(ours[:, 0]) > 0.1 * PAPER_DRAG_KG_PER_M
    assert np.ptp(ours[:, 5]) > 0.1 * problem.rider.mass_kg * 9.0


def test_fields_without_pieces_have_no_tables() -> None:
    problem = _sampled_problem()
    course = ov.Course(problem.course.distance_m, Field.from_function(lambda x: 0.01 * x))
    assert input_tables(paper_problem(course=course)) is None


def _per_cell_arc(
    problem: ov.Problem, multiplier: float, eta: float, start_m: float, end_m: float, y: FloatArray, events: BangEvents
) -> tuple[FloatArray, FloatArray, int, int]:
    """The arc by the per-cell path: the cells' starts, their end states, the stopping cell and its events."""
    from optivelo.engines.exact.adjoint_kernel import BAD_STAGE, adjoint_cells

    def inputs_of(start: FloatArray, width: FloatArray) -> FloatArray:
        x = (start[:, None] + width[:, None] * np.asarray(STAGES)[None, :]).ravel()
        rows = input_rows(problem, x, 0.0).reshape(start.size, len(STAGES), 8)
        rows[:, :, 7] = events.brake_n
        return rows

    grid = problem.course.distance_m
    nodes = np.concatenate(([start_m], grid[(grid > start_m) & (grid < end_m)], [end_m]))
    cell_m, width_m = nodes[:-1], np.diff(nodes)
    inputs = inputs_of(cell_m, width_m)
    table = power_table(problem.rider)
    assert table is not None
    while True:
        cruise = _cruise(np.concatenate((cell_m[:1], cell_m + width_m))) if events.exit_direction else np.zeros(
            cell_m.size + 1
        )
        rates = np.zeros((width_m.size, 7, 6))
        states, errors, stop, flags = adjoint_cells(
            width_m, inputs, problem.rider.mass_kg, eta, multiplier, y, *table, events.settings(), cruise,
            ADJOINT_RTOL, ADJOINT_ATOL, rates,
        )
        parts = refined_parts(errors, width_m, stop, flags == BAD_STAGE)
        if np.all(parts == 1):
            return cell_m, states, stop, flags
        split = split_cells(cell_m, width_m, parts)
        cell_m, width_m = split.start_m, split.width_m
        inputs = split.rows(inputs, inputs_of)


ARCS = {
    # eta, start speed [m/s], exit direction: full power up through V, coasting down through it, coasting to a stall
    "full-power-exit": (1.0, 9.0, 1.0),
    "coast-exit": (0.0, 14.0, -1.0),
    "coast-to-stall": (0.0, 4.0, 0.0),
}


@pytest.mark.parametrize("name", sorted(ARCS))
def test_bang_arc_matches_the_per_cell_path(name: str) -> None:
    problem = _sampled_problem()
    eta, speed, direction = ARCS[name]
    multiplier = 40.0
    events = BangEvents(1.0, False, direction, lambda x: float(_cruise(np.array([x]))[0]), _cruise)
    y = np.array([speed, 0.0, 0.0, 0.0, 0.0, -30.0])
    table = power_table(problem.rider)
    assert table is not None
    solution, place, event, _, _ = bang_arc(
        problem, table, multiplier, eta, 310.0, 2950.0, y, events, ADJOINT_RTOL, ADJOINT_ATOL
    )
    cell_m, states, stop, flags = _per_cell_arc(problem, multiplier, eta, 310.0, 2950.0, y, events)
    count = cell_m.size if stop < 0 else stop + 1
    assert event == {"full-power-exit": "exit", "coast-exit": "exit", "coast-to-stall": "stall"}[name]
    assert flags != 0
    assert stop > 3  # an event after some cells
    grid = problem.course.distance_m
    assert count > np.count_nonzero((grid > 310.0) & (grid < place)) + 1  # cells split to the tolerance
    assert np.array_equal(solution.start_m, cell_m[:count])
    assert np.array_equal(solution.ends, states[:count])
    assert cell_m[stop] <= place <= cell_m[stop] + solution.width_m[-1]
