"""A standing start in the collocation engine: the launch at full power, the rest by collocation, against exact."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from tests.helpers import PAPER_MAX_POWER_W, paper_problem


@pytest.mark.slow
def test_collocation_from_standing_agrees_with_the_exact_engine() -> None:
    problem = paper_problem(
        course=ov.maronski1994_fig2(10_000.0, 150.0),
        boundary=ov.Boundary(0.0, 10.0),
        objective=ov.Objective.min_energy(1000.0, free_end_speed=True),
    )
    collocation = ov.solve(problem, "collocation")
    exact = ov.solve(problem, "exact")
    assert collocation.profile["speed_mps"][0] == 0.0
    assert "standing_start" in collocation.solver
    assert collocation.time_s == pytest.approx(1000.0, rel=1e-6)
    assert collocation.energy_j == pytest.approx(exact.energy_j, rel=1e-4)
    first = collocation.profile["time_s"] <= 3.0
    full = np.full(np.count_nonzero(first), PAPER_MAX_POWER_W)
    assert collocation.profile["power_w"][first] == pytest.approx(full, rel=1e-3)
