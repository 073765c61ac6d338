"""The compiled pieces of the arcs against the numpy formulas they replace: the dense output of a whole arc in one
call (``dopri_kernel.cell_states`` against ``dopri_kernel.dense``) and the kernels' input rows (``kernels.input_rows``
against ``Problem.inputs``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import optivelo as ov
from optivelo.model.kernels import input_rows
from optivelo.ride.arcs import BoundaryArc
from optivelo.ride.dopri_kernel import dense
from optivelo.studies.examples import maronski1994_fig3_problem, maronski1994_fig5_problem


def dense_by_numpy(arc: BoundaryArc, x: np.ndarray) -> np.ndarray:
    """The arc's state at ``x`` from its cells by :func:`dense` on arrays, shape ``(5, n)``."""
    cells = arc._cells
    assert cells is not None
    forward = cells.ends[-1] > cells.origin_m
    i = np.minimum(np.searchsorted(cells.ends if forward else -cells.ends, x if forward else -x), cells.ends.size - 1)
    result = np.empty((x.size, 5))
    at_end = cells.ends[i] == x
    result[at_end] = cells.end_states[i[at_end]]
    at_origin = x == cells.origin_m
    result[at_origin] = cells.origin_state
    inside = np.flatnonzero(~at_end & ~at_origin)
    cell = i[inside]
    width = cells.step_widths_m[cell]
    fraction = (x[inside] - cells.starts_m[cell]) / width
    result[inside] = dense(cells.start_states[cell], cells.step_ends[cell], cells.rates[cell], width, fraction)
    return result.T


@pytest.mark.parametrize(("forward", "setting"), [(True, 1.0), (False, 1.0), (False, 0.0)])
def test_the_compiled_dense_output_is_the_numpy_one(forward: bool, setting: float) -> None:
    """At the cells' ends, the origin and random points inside: the same floats as the numpy formula."""
    arc = BoundaryArc(maronski1994_fig3_problem(), forward, setting)
    for _ in range(3):
        arc.extend()
    cells = arc._cells
    assert cells is not None
    assert cells.ends.size > 10
    lo, hi = sorted((arc.origin_m, arc.stop_m))
    inside = np.random.default_rng(14).uniform(lo, hi, 400)
    x = np.sort(np.concatenate((inside, cells.ends, [arc.origin_m])))
    np.testing.assert_allclose(arc.state(x), dense_by_numpy(arc, x), rtol=1e-14, atol=1e-12)


def test_an_arc_not_yet_integrated_is_its_origin_state() -> None:
    arc = BoundaryArc(maronski1994_fig3_problem(), True, 1.0)
    state = arc.state(np.array([0.0, 0.0]))
    np.testing.assert_array_equal(state, np.repeat(arc._cells.origin_state[:, None], 2, axis=1))  # type: ignore[union-attr]


@pytest.mark.parametrize(
    "problem",
    [
        maronski1994_fig3_problem(),
        maronski1994_fig5_problem(4.0),  # wind varying along the track
        replace(
            maronski1994_fig3_problem(),
            resistance=ov.Resistance(
                ov.Field.from_function(lambda x: 0.189 + 1e-7 * x),
                ov.Field.constant(5.0),
                ov.Field.constant(0.3),  # a speed-dependent rolling resistance, F_1
            ),
        ),
    ],
    ids=["fig3", "fig5-wind", "varying-d-and-F1"],
)
def test_input_rows_are_the_problems_inputs(problem: ov.Problem) -> None:
    x = np.linspace(problem.course.start_m, problem.course.end_m, 257)
    inputs = problem.inputs(x)
    rows = input_rows(problem, x, 0.5)
    expected = [
        inputs.drag_coefficient_kg_per_m,
        inputs.wind_tail_mps,
        inputs.wind_cross_mps,
        inputs.rolling_force_n,
        np.broadcast_to(inputs.rolling_force_speed_slope_n_s_per_m, x.shape),
        problem.rider.mass_kg * problem.gravity_mps2 * inputs.grade,
        np.full(x.shape, 0.5),
        np.zeros(x.shape),
    ]
    np.testing.assert_array_equal(rows, np.column_stack(expected))


def test_grading_the_cells_by_the_expected_speed_rides_the_same() -> None:
    """The verification's re-simulation with its cells graded by the plan's speeds, and without: the same ride.

    Both refine every cell to the same tolerance (1e-11), so the states at the nodes agree to well within the
    verification's checks; from 5 km/h the ungraded first ride fails at the start, the graded one at the finish
    arc only, where the ride after refinement starts late.
    """
    from optivelo.ride.resimulate import resimulate

    plan = ov.solve(maronski1994_fig3_problem(), "exact")
    expected = (plan.profile["distance_m"], plan.profile["speed_mps"])
    graded = resimulate(plan.problem, plan.program, expected=expected)
    plain = resimulate(plan.problem, plan.program)
    np.testing.assert_array_equal(graded.distance_m, plain.distance_m)
    np.testing.assert_allclose(graded.speed_mps, plain.speed_mps, rtol=1e-10)
    np.testing.assert_allclose(graded.time_s, plain.time_s, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(graded.energy_j, plain.energy_j, rtol=1e-10, atol=1e-6)
    assert graded.time_s[-1] == pytest.approx(plan.time_s, rel=1e-10)
