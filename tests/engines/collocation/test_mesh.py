"""The refined solve's mesh: graded at the switches."""

from __future__ import annotations

import numpy as np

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
