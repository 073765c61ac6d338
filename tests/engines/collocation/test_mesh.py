"""The refined solve's mesh: graded at the switches."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from optivelo.engines.collocation.mesh import aligned_mesh, coarsened, graded_around, graded_mesh


def test_nodes_graded_around_a_switch_grow_from_the_first_step() -> None:
    """At a switch inside a 10 m interval: a node on it, steps 0.2, 0.3, 0.45 m ... either side, none in a sliver."""
    mesh = np.linspace(0.0, 100.0, 11)
    nodes = graded_around(mesh, 55.0, 0.2, 1.5)
    assert 55.0 in nodes
    steps = np.diff(np.sort(np.concatenate([nodes, [50.0, 60.0]])))
    assert np.all(steps > 0.1)
    right = np.diff(nodes[nodes >= 55.0])
    np.testing.assert_allclose(right[:3], [0.2, 0.3, 0.45])


def test_graded_mesh_steps_from_the_nearest_cluster_point_as_defined() -> None:
    """The nodes to the bit of the definition: each step from the distance to the nearest of all cluster points."""

    def by_definition(
        start: float, end: float, clusters: np.ndarray, first: float, growth: float, most: float
    ) -> np.ndarray:
        marks = [start]
        while marks[-1] < end:
            nearest = float(np.min(np.abs(clusters - marks[-1])))
            marks.append(marks[-1] + min(most, first + (growth - 1.0) * nearest))
        points = np.array(marks)
        count = points.size - 2 + (end - points[-2]) / (points[-1] - points[-2])
        points[-1] = end
        index = np.arange(points.size, dtype=float)
        index[-1] = count
        return np.interp(np.linspace(0.0, count, max(1, round(count)) + 1), index, points)

    rng = np.random.default_rng(11)
    for _ in range(20):
        end = float(rng.uniform(50.0, 5000.0))
        clusters = np.concatenate([[0.0, end], rng.uniform(-10.0, end + 10.0, rng.integers(0, 40))])
        clusters = np.concatenate([clusters, clusters[:3]])  # repeated points, unsorted
        first, growth, most = float(rng.uniform(0.05, 2.0)), float(rng.uniform(1.05, 1.5)), float(rng.uniform(5, 50))
        got = graded_mesh(0.0, end, clusters, first, growth, most)
        assert got.tobytes() == by_definition(0.0, end, clusters, first, growth, most).tobytes()


def test_a_coarsened_mesh_keeps_the_graded_nodes_and_every_fourth_of_the_uniform_ones() -> None:
    """A 10 m grid graded towards A and B: the nodes of the graded ends all kept, the 10 m steps joined to 40 m."""
    grid = np.linspace(0.0, 2000.0, 201)
    mesh = aligned_mesh(grid, np.array([0.0, 2000.0]), 0.02, 1.1, 10.0)
    coarse = coarsened(mesh, 4)
    assert np.all(np.isin(coarse, mesh))
    assert coarse[0] == 0.0
    assert coarse[-1] == 2000.0
    graded = mesh[mesh < 30.0]  # the steps below the grid's, from 2 cm at A
    assert np.all(np.isin(graded, coarse))
    middle = np.diff(coarse[(coarse > 100.0) & (coarse < 1900.0)])
    np.testing.assert_allclose(middle, 40.0)


def test_first_mesh_grades_many_corners_by_the_search_corner_growth() -> None:
    """Beyond CORNER_RAMPS ramps of a speed limit, without W': the first step at each ramp's end, 10 m within 25 m.

    Thirty corners of 12 m/s on a flat 6 km course of 10 m steps (the limit steps over one grid interval):
    each of the 60 ramp ends is a node with steps of about :data:`SEARCH_CORNER_FIRST_STEP_M` either side;
    growing by :data:`SEARCH_CORNER_GROWTH` (1.5) the steps reach the grid's some 21 m from a ramp, so that
    farther than 25 m from the ramps (both ends of an interval) and from A and B the mesh is the grid (by
    1.1, A's and B's growth, only some 90 m away).
    """
    import optivelo as ov
    from optivelo.engines.collocation.mesh import limit_ramp_ends
    from optivelo.engines.collocation.solve import CORNER_RAMPS, SEARCH_CORNER_FIRST_STEP_M, initial_mesh

    grid = np.linspace(0.0, 6000.0, 601)
    corners = 500.0 + 170.0 * np.arange(30)
    limit = np.where(np.any(np.abs(grid[:, None] - corners[None, :]) < 15.0, axis=1), 12.0, 25.0)
    course = ov.Course(grid, ov.Field.constant(0.0), speed_limit_mps=ov.Field.from_samples(grid, limit))
    problem = ov.Problem(course, ov.Rider(80.0, 600.0, brake_deceleration_mps2=3.0),
                         ov.Resistance.constant(0.2, 4.0), ov.Boundary(5.0, 5.0), ov.Objective.min_energy(600.0))
    ends = limit_ramp_ends(problem)
    assert ends.size > CORNER_RAMPS
    mesh = initial_mesh(problem)
    assert np.all(np.isin(grid, mesh))
    for end in ends.tolist():
        at = int(np.searchsorted(mesh, end))
        assert mesh[at] == end
        assert mesh[at + 1] - end == pytest.approx(SEARCH_CORNER_FIRST_STEP_M, rel=0.3)
        assert end - mesh[at - 1] == pytest.approx(SEARCH_CORNER_FIRST_STEP_M, rel=0.3)
    nearest = np.min(np.minimum(np.abs(mesh[:-1, None] - ends), np.abs(mesh[1:, None] - ends)), axis=1)
    far = (nearest > 25.0) & (mesh[:-1] > 200.0) & (mesh[1:] < 5800.0)
    np.testing.assert_allclose(np.diff(mesh)[far], 10.0)


def _cornered_problem(rider: Any) -> Any:
    """Thirty corners of 12 m/s on a flat 6 km course of 10 m steps (the limit steps over one grid interval)."""
    import optivelo as ov

    grid = np.linspace(0.0, 6000.0, 601)
    corners = 500.0 + 170.0 * np.arange(30)
    limit = np.where(np.any(np.abs(grid[:, None] - corners[None, :]) < 15.0, axis=1), 12.0, 25.0)
    course = ov.Course(grid, ov.Field.constant(0.0), speed_limit_mps=ov.Field.from_samples(grid, limit))
    return ov.Problem(course, rider, ov.Resistance.constant(0.2, 4.0), ov.Boundary(5.0, 5.0),
                      ov.Objective.min_energy(600.0))


def test_refined_mesh_is_graded_again_at_many_corners_from_the_finer_step() -> None:
    """Without W', beyond CORNER_RAMPS ramps: the refined mesh steps about REFINED_CORNER_FIRST_STEP_M from each end.

    The search's mesh (:func:`initial_mesh`) steps some 1 m from a ramp's end; :func:`corners_regraded`
    keeps every node of it and adds nodes from 0.25 m by 1.5 either side of each end. A critical-power
    rider's mesh (whose first plan is the plan where it passes) is left as it is.
    """
    import optivelo as ov
    from optivelo.engines.collocation.mesh import limit_ramp_ends
    from optivelo.engines.collocation.solve import REFINED_CORNER_FIRST_STEP_M, corners_regraded, initial_mesh

    problem = _cornered_problem(ov.Rider(80.0, 600.0, brake_deceleration_mps2=3.0))
    search = initial_mesh(problem)
    refined = corners_regraded(problem, search)
    assert np.all(np.isin(search, refined))
    for end in limit_ramp_ends(problem).tolist():
        at = int(np.searchsorted(refined, end))
        assert refined[at] == end
        assert refined[at + 1] - end == pytest.approx(REFINED_CORNER_FIRST_STEP_M, rel=0.3)
        assert end - refined[at - 1] == pytest.approx(REFINED_CORNER_FIRST_STEP_M, rel=0.3)
    w_prime = _cornered_problem(ov.Rider(80.0, 600.0, brake_deceleration_mps2=3.0, critical_power_w=250.0,
                                         w_prime_j=20000.0))
    np.testing.assert_array_equal(corners_regraded(w_prime, search), search)


def test_search_solve_of_a_cornered_course_stops_at_the_corner_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    """The first solve's IPOPT ``tol``: CORNER_SEARCH_TOLERANCE beyond CORNER_RAMPS ramps, else SEARCH_TOLERANCE.

    The refined solve after it keeps the engine's own tolerance (``None``: the options' 1e-10).
    """
    import optivelo as ov
    import optivelo.engines.collocation.solve as engine
    from optivelo.engines.collocation.options import CORNER_SEARCH_TOLERANCE, SEARCH_TOLERANCE

    asked: list[float | None] = []
    timed = engine._timed_solve

    def spy(*args: Any, **kwargs: Any) -> Any:
        asked.append(kwargs.get("tolerance"))
        return timed(*args, **kwargs)

    monkeypatch.setattr(engine, "_timed_solve", spy)
    rider = ov.Rider(80.0, 600.0, brake_deceleration_mps2=3.0)
    engine.solve_collocation(_cornered_problem(rider))
    assert asked[0] == CORNER_SEARCH_TOLERANCE
    assert asked[-1] is None
    asked.clear()
    grid = np.linspace(0.0, 6000.0, 601)
    plain = ov.Problem(ov.Course(grid, ov.Field.constant(0.0)), rider, ov.Resistance.constant(0.2, 4.0),
                       ov.Boundary(5.0, 5.0), ov.Objective.min_energy(600.0))
    engine.solve_collocation(plain)
    assert asked[0] == SEARCH_TOLERANCE
