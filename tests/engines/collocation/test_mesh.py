"""The refined solve's mesh: graded at the switches."""

from __future__ import annotations

import numpy as np

from optivelo.engines.collocation.mesh import graded_around


def test_nodes_graded_around_a_switch_grow_from_the_first_step() -> None:
    """At a switch inside a 10 m interval: a node on it, steps 0.2, 0.3, 0.45 m ... either side, none in a sliver."""
    mesh = np.linspace(0.0, 100.0, 11)
    nodes = graded_around(mesh, 55.0, 0.2, 1.5)
    assert 55.0 in nodes
    steps = np.diff(np.sort(np.concatenate([nodes, [50.0, 60.0]])))
    assert np.all(steps > 0.1)
    right = np.diff(nodes[nodes >= 55.0])
    np.testing.assert_allclose(right[:3], [0.2, 0.3, 0.45])
