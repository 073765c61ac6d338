"""The compiled crossing of a boundary arc and a reference speed against the numpy searches it replaces.

``BoundaryArc.first_grid_crossing`` against the windows of the arc's speeds at the grid's nodes
(``MieleFamily._first_crossing`` for an arc not of the compiled cells alone), and
``BoundaryArc.level_bracket`` against ``MieleFamily._within_one_step`` and ``_step_quartic``
on numpy arrays of the arc's states: the same nodes, brackets and samples, to the bit.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optivelo.engines.exact.family import _QUARTIC_POINTS, _between
from optivelo.model.problem import Problem
from optivelo.ride.arcs import BoundaryArc
from optivelo.ride.crossing_kernel import QUARTIC_POINTS
from optivelo.studies.examples import maronski1994_fig3_problem, maronski1994_fig5_problem


def crossing_by_numpy(arc: BoundaryArc, grid: np.ndarray, reference: np.ndarray) -> tuple[int | None, float]:
    """The first node from the origin where ``sign(v - reference)`` differs from the origin's, on numpy arrays."""
    lo, hi = sorted((arc.origin_m, arc.stop_m))
    nodes = np.flatnonzero((grid >= lo) & (grid <= hi))
    if not arc.forward:
        nodes = nodes[::-1]
    gap = arc.state(grid[nodes])[0] - reference[nodes]
    changed = np.sign(gap) != np.sign(gap[0])
    return (int(nodes[int(np.argmax(changed))]) if np.any(changed) else None), float(gap[0])


def bracket_by_numpy(arc: BoundaryArc, a: float, b: float, steps: np.ndarray, level: float):
    """``_within_one_step`` and ``_step_quartic``'s samples for a level, on numpy arrays of the arc's states."""
    lo, hi = min(a, b), max(a, b)
    inside = _between(steps, lo, hi)
    if inside.size:
        points = np.concatenate(([lo], inside, [hi]))
        gap = arc.state(points)[0] - np.full(points.shape, level)
        changes = np.flatnonzero(np.sign(gap[1:]) != np.sign(gap[:-1]))
        if changes.size == 1:
            a, b = float(points[changes[0]]), float(points[changes[0] + 1])
    if b == a or _between(steps, min(a, b), max(a, b)).size:
        return a, b, None
    return a, b, arc.state(a + (b - a) * _QUARTIC_POINTS)[0]


def arcs() -> list[tuple[Problem, bool, float]]:
    fig3 = maronski1994_fig3_problem()
    fig5 = maronski1994_fig5_problem(4.0)
    standing = replace(fig3, boundary=replace(fig3.boundary, start_speed_mps=5.0))
    return [(fig3, True, 1.0), (fig3, False, 1.0), (fig3, False, 0.0), (fig5, True, 0.0), (standing, True, 1.0)]


@pytest.mark.parametrize(("problem", "forward", "setting"), arcs())
def test_the_first_crossing_is_the_numpy_one(problem: Problem, forward: bool, setting: float) -> None:
    """Levels across the arc's speeds, and a reference that the arc never crosses, at each stage of its integration."""
    arc = BoundaryArc(problem, forward, setting)
    grid = problem.course.distance_m
    rng = np.random.default_rng(14)
    for _ in range(4):
        lo, hi = sorted((arc.origin_m, arc.stop_m))
        speeds = arc.state(grid[(grid >= lo) & (grid <= hi)])[0]
        for level in (*rng.uniform(speeds.min(), speeds.max(), 6), speeds.max() + 1.0, float(speeds[-1])):
            reference = np.full(grid.shape, level) + rng.normal(0.0, 0.01, grid.shape) * (level < speeds.max())
            assert arc.first_grid_crossing(grid, reference) == crossing_by_numpy(arc, grid, reference)
        arc.extend()


@pytest.mark.parametrize(("problem", "forward", "setting"), arcs())
def test_the_level_bracket_is_the_numpy_one(problem: Problem, forward: bool, setting: float) -> None:
    """Brackets over several of the arc's steps, within one step and empty: the same ends and samples, to the bit."""
    arc = BoundaryArc(problem, forward, setting)
    for _ in range(3):
        arc.extend()
    steps = arc.steps_m if forward else arc.steps_m[::-1]
    rng = np.random.default_rng(15)
    lo, hi = sorted((arc.origin_m, arc.stop_m))
    for _ in range(30):
        a, b = np.sort(rng.uniform(lo, hi, 2))
        speeds = arc.state(np.array([a, b]))[0]
        level = float(rng.uniform(min(speeds), max(speeds)))
        ends_a, ends_b, samples = arc.level_bracket(float(a), float(b), steps, level)
        expected_a, expected_b, expected = bracket_by_numpy(arc, float(a), float(b), steps, level)
        assert (ends_a, ends_b) == (expected_a, expected_b)
        assert (samples is None) == (expected is None)
        if samples is not None:
            np.testing.assert_array_equal(samples, expected)
    a = float(steps[len(steps) // 2])
    assert arc.level_bracket(a, a, steps, 10.0)[2] is None
    np.testing.assert_array_equal(QUARTIC_POINTS, _QUARTIC_POINTS)
