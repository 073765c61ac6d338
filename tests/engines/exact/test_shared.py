"""Problems on one course, rider, resistance and wind share inputs and boundary arcs: the same plans to the bit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from optivelo.engines.exact import shared
from optivelo.engines.exact.construction import solve_exact
from optivelo.model.course import maronski1994_fig2
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan
from optivelo.studies.examples import maronski1994_fig3_problem


def fig3(time_s: float) -> Problem:
    base = maronski1994_fig3_problem()
    return replace(base, course=maronski1994_fig2(resolution_m=40.0), objective=replace(base.objective, time_s=time_s))


def alone(problem: Problem) -> Problem:
    """The problem on a copy of its course: an equal course, another object, so nothing is shared with it."""
    return replace(problem, course=replace(problem.course))


def assert_same_plan(a: Plan, b: Plan) -> None:
    assert (a.time_s, a.energy_j, a.lagrange_multiplier) == (b.time_s, b.energy_j, b.lagrange_multiplier)
    assert a.profile.keys() == b.profile.keys()
    for key in a.profile:
        np.testing.assert_array_equal(a.profile[key], b.profile[key], err_msg=key)


def test_variants_solved_after_others_on_their_course_are_the_plans_solved_alone() -> None:
    first = fig3(3_900.0)
    solve_exact(first)  # integrates the arcs as far as this slower ride needs them
    for time_s in (3_300.0, 3_600.0, 3_900.0):
        variant = replace(first, objective=replace(first.objective, time_s=time_s))
        assert shared.shared_tables(variant) is shared.shared_tables(first)
        assert_same_plan(solve_exact(variant), solve_exact(alone(variant)))


def test_an_equal_course_that_is_another_object_shares_nothing() -> None:
    problem = fig3(3_600.0)
    tables = shared.shared_tables(problem)
    assert tables is not None
    assert shared.shared_tables(alone(problem)) is not tables
    assert shared.shared_tables(replace(problem, rider=replace(problem.rider, mass_kg=80.0))) is not tables


def test_at_most_the_last_few_arcs_are_kept() -> None:
    problem = fig3(3_600.0)
    for finish_kmh in np.linspace(50.0, 56.0, shared.SHARED_ARCS + 4):
        solve_exact(replace(problem, boundary=replace(problem.boundary, end_speed_mps=finish_kmh / 3.6)))
    tables = shared.shared_tables(problem)
    assert tables is not None
    assert len(tables.arcs) <= shared.SHARED_ARCS


def test_other_threads_share_nothing() -> None:
    from concurrent.futures import ThreadPoolExecutor

    problem = fig3(3_600.0)
    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(shared.shared_tables, problem).result() is None
    assert shared.shared_tables(problem) is not None
