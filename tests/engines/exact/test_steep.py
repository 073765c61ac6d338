"""Steep climbs and descents: the exact engine against collocation, and against the naive clipped cruise."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from optivelo.model.course import uniform_grid
from tests.engines.agreement import Agreement, assert_agree
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_MAX_POWER_W, PAPER_ROLLING_N, PAPER_START_MPS, paper_problem

MASS_KG = 750.0 / 9.81


def hills(length_m: float, bumps: list[tuple[float, float, float]]) -> ov.Course:
    """A course of Gaussian hills ``(centre_m, width_m, height_m)``; negative heights are dips."""

    def h(x: np.ndarray) -> np.ndarray:
        return sum(a * np.exp(-(((x - c) / w) ** 2)) for c, w, a in bumps)

    def dh(x: np.ndarray) -> np.ndarray:
        return sum(-2.0 * a * (x - c) / w**2 * np.exp(-(((x - c) / w) ** 2)) for c, w, a in bumps)

    return ov.Course(uniform_grid(0.0, length_m, 10.0), ov.Field.from_function(h, dh), ov.Field.constant(0.0), "hills")


CASES = {
    # name: (course, time [s], v_B [m/s])
    "descent-only": (hills(10_000.0, [(5_000.0, 700.0, 60.0)]), 950.0, 15.0),
    "two-close-hills": (hills(10_000.0, [(4_000.0, 500.0, 40.0), (5_600.0, 500.0, 40.0)]), 950.0, 15.0),
    "12-percent-climb": (hills(10_000.0, [(5_000.0, 500.0, 60.0)]), 900.0, 15.0),
    "steep-climb-at-finish": (hills(10_000.0, [(10_000.0, 500.0, 60.0)]), 900.0, 12.0),
    "steep-climb-near-start": (hills(10_000.0, [(700.0, 300.0, 40.0)]), 900.0, 15.0),
    "paper-route-6-percent": (ov.maronski1994_fig2(length_m=20_000.0, hill_height_m=400.0), 1900.0, 55.0 / 3.6),
}


def problem_for(name: str) -> ov.Problem:
    course, time_s, end_speed = CASES[name]
    return paper_problem(
        course=course, objective=ov.Objective.min_energy(time_s), boundary=ov.Boundary(PAPER_START_MPS, end_speed)
    )


MEASURED = {
    # Collocation against exact: relative energy and multiplier, cruise speed [km/h] on the cruise arcs and the
    # switching points [m] (``tests.engines.agreement.measure``), measured on 2026-12-17 by running these cases.
    "descent-only": Agreement(2.1e-6, 6e-15, 5.1e-6, 6.3e-5, 0.64),
    "two-close-hills": Agreement(2.0e-6, 1e-15, 3.0e-6, 3.7e-5, 0.85),
    "12-percent-climb": Agreement(4.5e-6, 8e-15, 9.0e-6, 1.2e-4, 0.98),
    "steep-climb-at-finish": Agreement(2.3e-6, 3.2e-13, 7.7e-6, 1.0e-4, 1.0),
    "steep-climb-near-start": Agreement(5.6e-6, 6e-15, 1.1e-5, 1.5e-4, 1.0),
    "paper-route-6-percent": Agreement(2.7e-7, 5e-15, 7.8e-6, 8.9e-5, 1.7),
}
TOLERANCE = {
    # ten times, but no looser than this suite's checks before (2e-5 in energy, 5 m in the switching points);
    # the time is the target of Problem 1, met by both to round-off
    name: measured.times(time_rtol=1e-9).capped(energy_rtol=2e-5, switch_m=5.0)
    for name, measured in MEASURED.items()
}


@pytest.fixture(scope="module", params=sorted(CASES))
def both(request: pytest.FixtureRequest) -> tuple[ov.Plan, ov.Plan]:
    problem = problem_for(request.param)
    return ov.solve(problem, "exact"), ov.solve(problem, "collocation")


@pytest.mark.slow  # both engines on a steep course: 4-8 s of CPU per case
def test_agreement_within_ten_times_the_measured(request: pytest.FixtureRequest, both: tuple[ov.Plan, ov.Plan]) -> None:
    exact, collocation = both
    assert_agree(exact, collocation, TOLERANCE[request.node.callspec.params["both"]])


@pytest.mark.slow  # both engines on a steep course: 4-8 s of CPU per case
def test_the_courses_are_steep(both: tuple[ov.Plan, ov.Plan]) -> None:
    """Each case needs the treatment: its plan leaves the cruise for full power or coasting in the middle."""
    exact, _ = both
    kinds = [p.kind for p in exact.phases[1:-1]]
    assert "cruise" in kinds
    assert set(kinds) - {"cruise"}


@pytest.mark.slow  # both engines on a steep course: 4-8 s of CPU per case
def test_exact_and_collocation_agree(both: tuple[ov.Plan, ov.Plan]) -> None:
    exact, collocation = both
    assert exact.energy_j == pytest.approx(collocation.energy_j, rel=2e-5)
    # the exact optimum is not beaten by more than what collocation's own energy is known to: its re-simulation's error
    # (the rebuilt transcription lands 2.4e-7 below the exact energy on the 6 % route, within its 0.56 J error)
    assert exact.energy_j <= collocation.energy_j + collocation.verification["energy_error_j"] + 1e-7 * exact.energy_j
    assert exact.time_s == pytest.approx(exact.problem.objective.target, abs=1e-3)
    assert [p.kind for p in exact.phases] == [p.kind for p in collocation.phases]
    for a, b in zip(exact.phases, collocation.phases, strict=True):
        assert a.start_m == pytest.approx(b.start_m, abs=5.0)


@pytest.mark.slow  # both engines on a steep course: 4-8 s of CPU per case
def test_power_setting_stays_admissible(both: tuple[ov.Plan, ov.Plan]) -> None:
    eta = both[0].profile["power_setting"]
    assert eta.min() >= 0.0
    assert eta.max() <= 1.0


@pytest.mark.slow  # both engines on a steep course: 4-8 s of CPU per case
def test_full_power_starts_before_the_climb_and_coasting_before_the_descent(both: tuple[ov.Plan, ov.Plan]) -> None:
    """Train-control structure: each excursion begins where the cruise could still be held."""
    exact, _ = both
    profile = exact.profile
    for phase in exact.phases[1:-1]:
        if phase.kind == "cruise":
            continue
        x = phase.start_m
        speed = float(np.interp(x, profile["distance_m"], profile["speed_mps"]))
        grade = float(exact.problem.course.grade(np.array([x]))[0])
        needed = speed * (PAPER_DRAG_KG_PER_M * speed**2 + PAPER_ROLLING_N + MASS_KG * 9.81 * grade)
        assert 0.0 <= needed <= PAPER_MAX_POWER_W  # holding the cruise there is still possible


def naive_ride(plan: ov.Plan) -> ov.Trajectory:
    """The paper's cruise with its power setting clipped to [0, 1], between the plan's own end arcs."""
    first, last = plan.phases[0], plan.phases[-1]
    cruise = plan.profile["speed_mps"][plan.profile["distance_m"] == plan.phases[1].start_m][0]
    x = np.linspace(first.end_m, last.start_m, 4001)
    grade = plan.problem.course.grade(x)
    hold = cruise * (PAPER_DRAG_KG_PER_M * cruise**2 + PAPER_ROLLING_N + MASS_KG * 9.81 * grade)
    middle = np.clip(hold / PAPER_MAX_POWER_W, 0.0, 1.0)
    distance = np.concatenate(([0.0], x, [plan.problem.course.end_m]))
    setting = np.concatenate(([1.0], middle, [1.0]))
    program = ov.PowerProgram.from_samples(distance, setting, breaks_m=[first.end_m, last.start_m])
    head = ov.PowerProgram.from_samples([0.0, first.end_m], [1.0, 1.0]).segments
    tail = ov.PowerProgram.from_samples([last.start_m, plan.problem.course.end_m], [1.0, 1.0]).segments
    return ov.simulate(plan.problem, ov.PowerProgram((*head, program.segments[1], *tail)))


@pytest.mark.slow  # two exact solves on a steep course: 4-5 s of CPU
@pytest.mark.parametrize("name", ["12-percent-climb", "two-close-hills"])
def test_naive_clipped_cruise_costs_more_for_the_same_time_and_end_speed(name: str) -> None:
    plan = ov.solve(problem_for(name), "exact")
    naive = naive_ride(plan)
    assert naive.stalled_at_m is None
    same = ov.solve(paper_problem(
        course=plan.problem.course,
        objective=ov.Objective.min_energy(float(naive.time_s[-1])),
        boundary=ov.Boundary(PAPER_START_MPS, float(naive.speed_mps[-1])),
    ), "exact")
    assert same.energy_j < float(naive.energy_j[-1]) - 100.0
