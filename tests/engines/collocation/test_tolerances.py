"""The engine's IPOPT tolerances: the search before a refined solve is never the plan."""

from __future__ import annotations

import pytest

import optivelo as ov
from optivelo.engines.collocation import solve_collocation
from optivelo.model.course import uniform_grid
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, paper_problem

LENGTH_M = 4000.0
SPEED_MPS = 10.0


def test_a_plan_with_nothing_to_refine_is_converged_past_the_search() -> None:
    """Flat, from and to the cruise speed: no switch, no interval to split; the plan is the cruise of the closed form.

    Least energy in ``T = L / v`` on the flat with ``v_A = v_B = v`` is the cruise at ``v``:
    ``E = (d v^2 + F) L``, and ``lambda = -dE/dT = 2 d v^3`` (eq. 19). The search stops at
    ``SEARCH_TOLERANCE``; the plan is solved again on the same mesh to the engine's ``tolerance``.
    Measured (2026-12-18): the search's energy 6e-11 and its multiplier 5e-9 from the closed
    form, the plan's 4e-15 and 1.6e-10.
    """
    course = ov.Course(uniform_grid(0.0, LENGTH_M, 10.0), ov.Field.constant(0.0), ov.Field.constant(0.0), "flat")
    problem = paper_problem(course=course, boundary=ov.Boundary(SPEED_MPS, SPEED_MPS),
                            objective=ov.Objective.min_energy(LENGTH_M / SPEED_MPS))  # fmt: skip
    plan = solve_collocation(problem)
    first, last = plan.solver["solves"][0], plan.solver["solves"][-1]
    assert last["refined"]
    assert last["intervals"] == first["intervals"]
    assert plan.energy_j == pytest.approx((PAPER_DRAG_KG_PER_M * SPEED_MPS**2 + PAPER_ROLLING_N) * LENGTH_M, rel=1e-12)
    assert plan.lagrange_multiplier == pytest.approx(2.0 * PAPER_DRAG_KG_PER_M * SPEED_MPS**3, rel=2e-9)
