"""Shared fixtures: the paper's data (Maroński 1994, Fig. 2-3)."""

from __future__ import annotations

import pytest

import optivelo as ov

PAPER_WEIGHT_N = 750.0
PAPER_MAX_POWER_W = 906.0
PAPER_DRAG_KG_PER_M = 0.189
PAPER_ROLLING_N = 5.0
PAPER_START_MPS = 5.0 / 3.6
PAPER_END_MPS = 55.0 / 3.6


def paper_problem(
    course: ov.Course | None = None,
    objective: ov.Objective | None = None,
    wind: ov.Wind | None = None,
    rider: ov.Rider | None = None,
    resistance: ov.Resistance | None = None,
    boundary: ov.Boundary | None = None,
) -> ov.Problem:
    """The Fig. 3 problem, with any part replaced."""
    return ov.Problem(
        course=course or ov.maronski1994_fig2(),
        rider=rider or ov.Rider.from_weight(PAPER_WEIGHT_N, PAPER_MAX_POWER_W),
        resistance=resistance or ov.Resistance.constant(PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N),
        boundary=boundary or ov.Boundary(PAPER_START_MPS, PAPER_END_MPS),
        objective=objective or ov.Objective.min_energy(3600.0),
        wind=wind or ov.Wind.still(),
    )


@pytest.fixture(scope="session")
def fig3_plan() -> ov.Plan:
    """The paper's Fig. 3 solution by the exact engine."""
    return ov.solve(paper_problem(), "exact")
