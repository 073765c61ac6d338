"""The least energy of any ride (the time free) and Problem 2 near it, through Problem 1 (corollary 1)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import optivelo as ov
from optivelo.engines.collocation.least import check_least_energy, collocation_plan, least_energy_ride
from optivelo.engines.collocation.options import ENERGY_RTOL
from optivelo.io.bundled import bundled_course_path
from optivelo.io.courses import ImportedCourse, import_course
from optivelo.scenario.planning import build_problem, plan_course
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, PAPER_START_MPS, paper_problem

LENGTH_M = 2000.0
FLOOR_ENERGY_J = (PAPER_DRAG_KG_PER_M * PAPER_START_MPS**2 + PAPER_ROLLING_N) * LENGTH_M
"""On a flat course from the floor, the least energy is riding it at the floor: drag and rolling resistance there."""


def _flat(energy_j: float) -> ov.Problem:
    x = np.linspace(0.0, LENGTH_M, 201)
    return paper_problem(
        course=ov.Course.from_samples(x, np.zeros_like(x), resolution_m=10.0),
        boundary=ov.Boundary(PAPER_START_MPS, PAPER_START_MPS),
        objective=ov.Objective.min_time(energy_j, free_end_speed=True),
    )


def test_the_least_energy_of_a_flat_course_is_riding_it_at_the_floor() -> None:
    least = least_energy_ride(_flat(2.0 * FLOOR_ENERGY_J))
    assert least.energy_j == pytest.approx(FLOOR_ENERGY_J, rel=1e-6)
    assert least.time_s == pytest.approx(LENGTH_M / PAPER_START_MPS, rel=1e-4)


def test_an_energy_just_below_the_least_is_refused_with_that_limit() -> None:
    problem = _flat(FLOOR_ENERGY_J * (1.0 - 1e-3))  # within the bound's margin: the least-energy ride decides
    with pytest.raises(ov.InfeasibleError, match="less than the least energy any ride") as caught:
        ov.solve(problem, "collocation")
    assert caught.value.limit == pytest.approx(FLOOR_ENERGY_J, rel=1e-6)
    assert "not a bound" in str(caught.value)


def test_an_energy_below_the_least_within_the_tolerance_plans_the_least_energy_ride() -> None:
    problem = _flat(FLOOR_ENERGY_J * (1.0 - 0.5 * ENERGY_RTOL))
    plan = ov.solve(problem, "collocation")
    assert plan.energy_j == pytest.approx(FLOOR_ENERGY_J, rel=1e-6)
    assert plan.time_s == pytest.approx(LENGTH_M / PAPER_START_MPS, rel=1e-4)


def test_an_energy_just_above_the_least_plans_as_the_direct_solve_does() -> None:
    problem = _flat(FLOOR_ENERGY_J * 1.01)
    plan = ov.solve(problem, "collocation")
    assert "corollary_1" in plan.solver
    assert plan.energy_j == pytest.approx(problem.objective.target, rel=ENERGY_RTOL)
    assert plan.time_s < LENGTH_M / PAPER_START_MPS
    direct = collocation_plan(problem)  # Problem 2 solved directly, an independent method
    assert plan.time_s == pytest.approx(direct.time_s, rel=1e-4)


RIDER = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}


@pytest.fixture(scope="module")
def fit_ride() -> ImportedCourse:
    return import_course(bundled_course_path("4078723797.fit"))


@pytest.mark.slow
def test_1000_kj_on_the_fit_ride_is_refused_with_a_limit_no_plan_of_problem_1_beats(
    fit_ride: ImportedCourse,
) -> None:
    """The bound proves 971 kJ; between it and the least-energy ride (1,050 kJ) IPOPT ran out of iterations."""
    with pytest.raises(ov.InfeasibleError, match="less than the least energy any ride") as caught:
        plan_course(fit_ride, RIDER, ov.Objective.min_time(1000e3))
    limit = caught.value.limit
    assert limit is not None
    assert limit > 1000e3
    for hours in (3.0, 5.0):  # verified plans of Problem 1 by the engine's own path: none spends less
        plan = plan_course(fit_ride, RIDER, ov.Objective.min_energy(hours * 3600.0), method="collocation")
        assert plan.energy_j > limit * (1.0 - ENERGY_RTOL)


@pytest.mark.slow
def test_an_energy_just_above_the_least_on_the_fit_ride_plans_and_spends_it(fit_ride: ImportedCourse) -> None:
    problem = build_problem(fit_ride, RIDER, ov.Objective.min_time(1e6))
    least = least_energy_ride(problem)
    below = dataclasses.replace(problem, objective=ov.Objective.min_time(least.energy_j * 0.999, free_end_speed=True))
    with pytest.raises(ov.InfeasibleError, match="not a bound"):
        check_least_energy(below, least, None)
    energy = least.energy_j * 1.002
    plan = plan_course(fit_ride, RIDER, ov.Objective.min_time(energy))
    assert plan.energy_j == pytest.approx(energy, rel=ENERGY_RTOL)
    assert plan.time_s < least.time_s
    assert plan.verification["energy_error_j"] <= ENERGY_RTOL * energy


def test_a_critical_power_rider_below_the_least_without_w_prime_is_refused_with_that_limit() -> None:
    """W' only forbids rides: the least energy of the same rider without it bounds the rider's own from below."""
    problem = _flat(FLOOR_ENERGY_J * (1.0 - 1e-3))
    rider = dataclasses.replace(problem.rider, critical_power_w=0.5 * problem.rider.max_power_w, w_prime_j=20_000.0)
    problem = dataclasses.replace(problem, rider=rider)
    with pytest.raises(ov.InfeasibleError, match="less than the least energy any ride") as caught:
        ov.solve(problem, "collocation")
    assert caught.value.proved
    assert caught.value.limit == pytest.approx(FLOOR_ENERGY_J, rel=1e-6)
    assert "W' left out" in str(caught.value)
