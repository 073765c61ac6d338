"""Whether Miele's construction covers a problem, decided before any shooting, and how ``auto`` acts on it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import optivelo as ov
from optivelo.engines.auto import solve_auto
from optivelo.engines.exact.admissible import arc_meets_cruise, exact_refusal, outlook, steady_speed_mps
from optivelo.io import bundled_course_path
from optivelo.io.courses import import_course
from optivelo.scenario import planning
from optivelo.studies.examples import FIG5_WIND_SPEEDS_MPS, maronski1994_fig3_problem, maronski1994_fig5_problem
from tests.engines.exact.test_brakes import descent_problem
from tests.engines.exact.test_steep import CASES, problem_for
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, PAPER_WEIGHT_N

MASS_KG = PAPER_WEIGHT_N / 9.81


def fig2_head_wind(wind_mps: float, end_kmh: float) -> ov.Problem:
    """Fig. 2 against a head wind, Problem 2 for 700 kJ (issue 13's regression)."""
    base = maronski1994_fig3_problem()
    boundary = ov.Boundary(base.boundary.start_speed_mps, end_kmh / 3.6, base.boundary.floor_mps)
    return dataclasses.replace(base, wind=ov.Wind.along(-wind_mps), boundary=boundary,
                               objective=ov.Objective.min_time(700e3))  # fmt: skip


def short_loop() -> ov.Problem:
    """A 2.7 km loop with grades to 4 % at 27 km/h, brakes (the exact engine spent 21 s and gave up)."""
    x = np.linspace(0.0, 2700.0, 271)
    h = 8.5 * np.sin(2.0 * np.pi * x / 2700.0) * np.sin(4.0 * np.pi * x / 2700.0)
    rider = ov.Rider(80.0, 900.0, brake_deceleration_mps2=3.0)
    return ov.Problem(ov.Course.from_samples(x, h, resolution_m=10.0), rider,
                      ov.Resistance.constant(0.18, 3.14), ov.Boundary(5.0 / 3.6, 27.0 / 3.6),
                      ov.Objective.min_energy(2700.0 / (27.0 / 3.6)))  # fmt: skip


@pytest.mark.parametrize(
    "problem",
    [
        pytest.param(maronski1994_fig3_problem(), id="fig3"),
        *[pytest.param(maronski1994_fig5_problem(w), id=f"fig5-{w:g}") for w in FIG5_WIND_SPEEDS_MPS],
        *[pytest.param(problem_for(name), id=name) for name in sorted(CASES)],
        pytest.param(descent_problem(-0.03, brakes=True), id="braked-finish"),
    ],
)
def test_the_paper_examples_and_the_exact_engines_own_cases_go_to_it(problem: ov.Problem) -> None:
    """Cases the construction plans today (tests/engines/exact, the paper's examples) are not refused."""
    assert exact_refusal(problem) is None


def test_auto_plans_the_paper_example_with_the_exact_engine() -> None:
    assert ov.solve(maronski1994_fig3_problem(), "auto").solver["method"] == "exact"


@pytest.mark.parametrize("part", [1, 2])
def test_a_recorded_hilly_course_goes_to_collocation(part: int) -> None:
    imported = import_course(bundled_course_path("korita-zbevnica.gpx"), resolution_m=50.0, part=part)
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    problem = planning.build_problem(imported, rider, ov.Objective.min_energy(imported.course.length_m / (28 / 3.6)))
    reason = exact_refusal(problem)
    assert reason is not None
    assert "steep section" in reason


def test_a_korita_like_course_without_coordinates_goes_to_collocation() -> None:
    """Short rolling hills: more steep sections than the construction joins."""
    assert "3 steep sections" in (exact_refusal(short_loop()) or "")


@pytest.mark.parametrize("wind_mps", [2.0, 4.0])
def test_fig2_in_a_head_wind_goes_to_collocation(wind_mps: float) -> None:
    """The valley's descent is steep at the slow cruise; the excursion's shooting spent 10-30 s there."""
    reason = exact_refusal(fig2_head_wind(wind_mps, 40.0))
    assert reason is not None
    assert "steep sections take" in reason


def test_a_steep_section_before_the_start_arc_meets_the_cruise_is_refused() -> None:
    x = np.array([0.0, 3000.0, 10_000.0])
    course = ov.Course.from_samples(x, np.array([0.0, -300.0, -300.0]), resolution_m=10.0)  # 10 % down from A
    problem = ov.Problem(course, ov.Rider(80.0, 900.0), ov.Resistance.constant(0.18, 3.1),
                         ov.Boundary(5.0 / 3.6, 30.0 / 3.6), ov.Objective.min_energy(1000.0))  # fmt: skip
    assert "begins before the arc out of the start" in (exact_refusal(problem) or "")


def test_a_steep_descent_into_the_finish_without_brakes_is_refused() -> None:
    """Coasting backwards from a slow v_B falls to the floor: no arc into B meets the cruise."""
    assert "reaches the arc into the finish" in (exact_refusal(descent_problem(-0.09, brakes=False)) or "")


def test_a_long_braked_descent_into_the_finish_is_refused() -> None:
    """3 km of 3 % into B at 18 km/h after 32 km/h: the braked finish was refused after 30-50 s."""
    x = np.linspace(0.0, 6000.0, 121)
    slope = -0.03 * 0.5 * (1.0 + np.tanh((x - 3000.0) / 150.0))
    h = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(x))])
    problem = ov.Problem(ov.Course.from_samples(x, h), ov.Rider(80.0, 900.0, brake_deceleration_mps2=3.0),
                         ov.Resistance.constant(0.18, 3.2), ov.Boundary(5.0 / 3.6, 18.0 / 3.6),
                         ov.Objective.min_energy(6000.0 / (32.0 / 3.6)))  # fmt: skip
    assert "reaches the arc into the finish" in (exact_refusal(problem) or "")


def test_the_steady_speed_an_energy_pays_for_is_the_closed_form() -> None:
    """Flat, a uniform head wind w: E = (d (v + w)^2 + F) L + m (v_B^2 - v_A^2) / 2."""
    course = ov.Course.from_samples(np.array([0.0, 20_000.0]), np.zeros(2), resolution_m=10.0)
    wind, energy, v_a, v_b = 3.0, 400e3, 5.0 / 3.6, 30.0 / 3.6
    problem = ov.Problem(course, ov.Rider.from_weight(PAPER_WEIGHT_N, 906.0),
                         ov.Resistance.constant(PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N), ov.Boundary(v_a, v_b),
                         ov.Objective.min_time(energy), wind=ov.Wind.along(-wind))  # fmt: skip
    per_metre = (energy - 0.5 * MASS_KG * (v_b**2 - v_a**2)) / 20_000.0
    expected = np.sqrt((per_metre - PAPER_ROLLING_N) / PAPER_DRAG_KG_PER_M) - wind
    assert steady_speed_mps(problem, problem.inputs(course.distance_m)) == pytest.approx(expected, rel=1e-9)


def test_the_coasting_arc_meets_the_cruise_where_the_closed_form_says() -> None:
    """Coasting on the flat in still air: x = m / (2 d) ln((d v_A^2 + F) / (d V^2 + F))."""
    course = ov.Course.from_samples(np.array([0.0, 5_000.0]), np.zeros(2), resolution_m=5.0)
    v_a, cruise = 15.0, 10.0
    problem = ov.Problem(course, ov.Rider.from_weight(PAPER_WEIGHT_N, 906.0),
                         ov.Resistance.constant(PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N), ov.Boundary(v_a, cruise),
                         ov.Objective.min_energy(500.0))  # fmt: skip
    d, f = PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N
    expected = MASS_KG / (2.0 * d) * np.log((d * v_a**2 + f) / (d * cruise**2 + f))
    met = arc_meets_cruise(problem, problem.inputs(course.distance_m), np.full(course.distance_m.shape, cruise),
                           True, v_a)  # fmt: skip
    assert met is not None
    assert expected <= met < expected + 5.0  # the first grid node past the meeting point


def test_the_outlook_finds_the_steep_descent_of_the_valley() -> None:
    """At 4.1 m/s against 4 m/s coasting speeds up where m g h' exceeds d (v + w)^2 + F (eq. 8 with eta = 0)."""
    problem = fig2_head_wind(4.0, 40.0)
    seen = outlook(problem)
    v = seen.speed_mps
    grade_needed = (PAPER_DRAG_KG_PER_M * (v + 4.0) ** 2 + PAPER_ROLLING_N) / PAPER_WEIGHT_N
    k = 2.0 * np.pi / 40_000.0
    first = np.arcsin(grade_needed / (200.0 * k)) / k  # h' = -200 k sin(k x)
    assert len(seen.sections) == 1
    start, end, setting = seen.sections[0]
    assert setting == 0.0
    assert start == pytest.approx(first, abs=10.0)
    assert end == pytest.approx(20_000.0 - first, abs=10.0)


class _CalledError(Exception):
    pass


def _collocation_sentinel(problem: ov.Problem, settings: object = None) -> ov.Plan:
    """Stands for the collocation engine, as ``solve_auto`` calls it (with its settings, since the baseline merge)."""
    raise _CalledError


def test_auto_does_not_try_the_exact_engine_where_it_is_refused_before_shooting() -> None:
    def must_not_run(problem: ov.Problem) -> ov.Plan:
        raise AssertionError("the exact engine must not run")

    with pytest.raises(_CalledError):
        solve_auto(short_loop(), _collocation_sentinel, must_not_run)


@pytest.mark.parametrize(
    "refusal",
    [
        ov.NotAdmissibleError("the steep section(s) at 1-2 m lie too close to the start"),
        ov.InfeasibleError("objective.time_s = 5 s is longer than the slowest admissible ride takes", limit=4.0),
    ],
)
def test_the_exact_engines_refusals_never_reach_a_user_of_auto(refusal: Exception) -> None:
    """Neither a case the construction does not cover nor its bracket edge is an answer: collocation runs."""

    def refuses(problem: ov.Problem) -> ov.Plan:
        raise refusal

    with pytest.raises(_CalledError):
        solve_auto(maronski1994_fig3_problem(), _collocation_sentinel, refuses)
