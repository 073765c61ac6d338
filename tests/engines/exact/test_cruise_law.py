"""The cruise speed on non-uniform courses: the root solver, its slope, the interpolated law, fast scalar fields.

The references are independent: closed forms of the cruise condition where it has
one, a bracketing root-finder point by point, and the fields' vectorised paths.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import optivelo as ov
from optivelo.engines.exact.cruise import cruise_speed, cruise_speed_slope
from optivelo.engines.exact.cruise_law import RELATIVE_TOLERANCE, CruiseLaw
from optivelo.model.course import uniform_grid
from optivelo.studies.examples import maronski1994_fig5_problem
from tests.helpers import paper_problem

LENGTH_M = 3000.0
MULTIPLIER_W = 400.0


def varying_drag(x: np.ndarray) -> np.ndarray:
    return 0.18 * (1.0 + 0.05 * np.sin(2.0 * np.pi * x / 700.0))


def varying_drag_slope(x: np.ndarray) -> np.ndarray:
    return 0.18 * 0.05 * 2.0 * np.pi / 700.0 * np.cos(2.0 * np.pi * x / 700.0)


def drag_problem() -> ov.Problem:
    """A flat course whose drag coefficient varies smoothly, in still air: ``V = (lambda / 2 d)^(1/3)``."""
    resistance = ov.Resistance(ov.Field.from_function(varying_drag, varying_drag_slope), ov.Field.constant(5.0))
    return paper_problem(course=flat_course(), resistance=resistance)


def tail_wind(x: np.ndarray) -> np.ndarray:
    return 3.0 * np.sin(2.0 * np.pi * x / 900.0)


def tail_wind_slope(x: np.ndarray) -> np.ndarray:
    return 3.0 * 2.0 * np.pi / 900.0 * np.cos(2.0 * np.pi * x / 900.0)


def wind_problem() -> ov.Problem:
    """A flat course with a tail wind varying along it, no cross wind."""
    wind = ov.Wind.along(ov.Field.from_function(tail_wind, tail_wind_slope))
    return paper_problem(course=flat_course(), wind=wind)


def flat_course() -> ov.Course:
    return ov.Course(uniform_grid(0.0, LENGTH_M, 10.0), ov.Field.constant(0.0), ov.Field.constant(0.0), "flat")


def winding_problem(wind_speed_mps: float = 5.0, turns_deg: tuple[float, ...] = (15.0, 45.0)) -> ov.Problem:
    """Sampled headings with bends (by default sharp: 90 degrees within 20 m), a wind vector, smooth drag samples."""
    x = uniform_grid(0.0, LENGTH_M, 10.0)
    rng = np.random.default_rng(7)
    turns = [0.0] * (3 * len(turns_deg)) + [sign * turn for turn in turns_deg for sign in (1.0, -1.0)]
    heading = np.cumsum(rng.choice(turns, size=x.size))
    course = ov.Course.from_samples(x, np.zeros_like(x), heading_deg=heading, name="winding")
    drag = ov.Field.from_samples(x, 0.18 * (1.0 + 0.02 * np.sin(2.0 * np.pi * x / 1500.0)))
    resistance = ov.Resistance(drag, ov.Field.constant(5.0))
    return paper_problem(course=course, resistance=resistance, wind=ov.Wind.vector(wind_speed_mps, 200.0))


def root_by_bracketing(problem: ov.Problem, x: float, multiplier: float) -> float:
    """The cruise condition solved at one point by Brent's method."""
    tail = float(problem.wind_fields[0].at(x))

    def condition(v: float) -> float:
        inputs = problem.inputs(np.array([x]))
        return float((v**2 * problem.resistance_speed_derivative(inputs, np.array([v])))[0]) - multiplier

    return float(brentq(condition, max(tail, 0.0) + 1e-9, 100.0, xtol=1e-14, rtol=1e-15))


def random_points(count: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, LENGTH_M, count)


def test_root_matches_the_closed_form_for_a_varying_drag_coefficient() -> None:
    problem = drag_problem()
    x = random_points(500)
    expected = (MULTIPLIER_W / (2.0 * varying_drag(x))) ** (1.0 / 3.0)
    assert cruise_speed(problem, problem.inputs(x), MULTIPLIER_W) == pytest.approx(expected, rel=1e-14)


def test_root_matches_bracketing_under_a_wind_vector() -> None:
    problem = winding_problem()
    x = random_points(40)
    roots = [root_by_bracketing(problem, float(s), MULTIPLIER_W) for s in x]
    assert cruise_speed(problem, problem.inputs(x), MULTIPLIER_W) == pytest.approx(roots, rel=1e-13)


def test_a_guess_changes_nothing_but_the_work() -> None:
    problem = winding_problem()
    x = random_points(300)
    inputs = problem.inputs(x)
    roots = cruise_speed(problem, inputs, MULTIPLIER_W)
    for guess in (roots * (1.0 + 3e-5), roots * 1.5, np.full(x.shape, 0.1)):  # close, far, below every root
        assert cruise_speed(problem, inputs, MULTIPLIER_W, guess_mps=guess) == pytest.approx(roots, rel=1e-14)


def test_slope_matches_the_closed_form_for_a_varying_drag_coefficient() -> None:
    problem = drag_problem()
    x = random_points(500)
    speed = cruise_speed(problem, problem.inputs(x), MULTIPLIER_W)
    expected = -speed * varying_drag_slope(x) / (3.0 * varying_drag(x))  # V ~ d^(-1/3)
    assert cruise_speed_slope(problem, x, speed, MULTIPLIER_W) == pytest.approx(expected, rel=1e-7, abs=1e-12)


def test_slope_matches_implicit_differentiation_by_hand_for_a_tail_wind() -> None:
    """``2 d v^2 (v - w) = lambda`` gives ``V' = V w' / (3 V - 2 w)``."""
    problem = wind_problem()
    x = random_points(500)
    speed = cruise_speed(problem, problem.inputs(x), MULTIPLIER_W)
    expected = speed * tail_wind_slope(x) / (3.0 * speed - 2.0 * tail_wind(x))
    assert cruise_speed_slope(problem, x, speed, MULTIPLIER_W) == pytest.approx(expected, rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("build", [drag_problem, wind_problem, winding_problem])
def test_law_is_as_accurate_as_stated_between_the_nodes(build: object) -> None:
    problem = build()  # type: ignore[operator]
    law = CruiseLaw(problem, MULTIPLIER_W, problem.course.distance_m)
    x = random_points(5000)
    truth = cruise_speed(problem, problem.inputs(x), MULTIPLIER_W)
    scalar = np.array([law.speed_at(float(s)) for s in x])
    assert np.max(np.abs(scalar - truth) / truth) < 2.0 * RELATIVE_TOLERANCE
    assert law.speed(x) == pytest.approx(scalar, rel=1e-15)


def test_law_slope_is_the_derivative_of_its_speed() -> None:
    problem = winding_problem()
    law = CruiseLaw(problem, MULTIPLIER_W, problem.course.distance_m)
    x = random_points(300)
    h = 1e-4
    difference = np.array([(law.speed_at(s + h) - law.speed_at(s - h)) / (2.0 * h) for s in x.tolist()])
    slope = np.array([law.speed_and_slope_at(s)[1] for s in x.tolist()])
    assert slope == pytest.approx(difference, abs=1e-7)


def test_law_holds_roots_and_slopes_at_the_grid_and_its_end_values_beyond() -> None:
    problem = winding_problem()
    grid = problem.course.distance_m
    law = CruiseLaw(problem, MULTIPLIER_W, grid)
    roots = cruise_speed(problem, problem.inputs(grid), MULTIPLIER_W)
    assert np.array_equal(law.speed(grid), roots)
    assert np.array_equal(law.slope(grid), cruise_speed_slope(problem, grid, roots, MULTIPLIER_W))
    assert law.speed_at(-5.0) == pytest.approx(roots[0], rel=1e-15)
    assert law.speed_at(LENGTH_M + 5.0) == pytest.approx(roots[-1], rel=1e-13)


def test_bends_are_refined_and_straights_are_not() -> None:
    problem = winding_problem()
    grid = problem.course.distance_m
    law = CruiseLaw(problem, MULTIPLIER_W, grid)
    knots = np.unique(np.concatenate((grid, law.knots_between(0.0, LENGTH_M))))
    per_interval = np.bincount(np.searchsorted(grid, knots, side="right") - 1, minlength=grid.size)[:-1]
    heading = problem.course.heading_deg
    assert heading is not None
    turn = np.abs(np.diff(heading(grid)))
    assert per_interval[turn == 0.0].max() == 1  # on a straight the cubic is accurate enough
    assert per_interval[turn >= 45.0].min() > 1


@pytest.mark.slow  # about 4 s of CPU
def test_plan_cruise_follows_eq_19_on_a_winding_course() -> None:
    """The plan's cruise speeds are the roots at its nodes, and its re-simulation follows them."""
    problem = winding_problem(2.0, turns_deg=(5.0,))  # bends the cruise can follow between the nodes
    problem = paper_problem(
        course=problem.course,
        resistance=problem.resistance,
        wind=problem.wind,
        objective=ov.Objective.min_energy(LENGTH_M / 11.0),
        boundary=ov.Boundary(11.0, 11.0),
    )
    plan = ov.solve(problem, "exact")
    cruise = plan.phase("cruise")[0]
    x = plan.profile["distance_m"]
    inside = (x > cruise.start_m + 1.0) & (x < cruise.end_m - 1.0)
    roots = cruise_speed(problem, problem.inputs(x[inside]), plan.lagrange_multiplier)
    assert plan.profile["speed_mps"][inside] == pytest.approx(roots, rel=2.0 * RELATIVE_TOLERANCE)
    assert plan.time_s == pytest.approx(LENGTH_M / 11.0, rel=1e-6)  # and it was verified, or solve raised


def test_fig5_law_agrees_with_the_roots() -> None:
    problem = maronski1994_fig5_problem(4.0)
    law = CruiseLaw(problem, 518.0, problem.course.distance_m)
    x = np.random.default_rng(5).uniform(0.0, problem.course.length_m, 2000)
    truth = cruise_speed(problem, problem.inputs(x), 518.0)
    assert law.speed(x) == pytest.approx(truth, rel=2.0 * RELATIVE_TOLERANCE)


def test_sampled_field_scalar_path_matches_the_vectorised_one() -> None:
    x = np.array([0.0, 3.0, 7.5, 12.0, 20.0])
    field = ov.Field.from_samples(x, [1.0, 4.0, 2.0, 2.5, 0.0])
    points = np.concatenate((np.linspace(-2.0, 22.0, 97), x))
    assert [field.at(float(s)) for s in points] == pytest.approx(field(points), rel=1e-14, abs=1e-15)
    assert [field.derivative_at(float(s)) for s in points] == pytest.approx(field.derivative(points), abs=1e-14)
    assert float(field(7.0)) == pytest.approx(float(field(np.array([7.0]))[0]), rel=1e-15)


def test_wind_components_scalar_path_matches_the_vectorised_one() -> None:
    problem = winding_problem()
    points = random_points(400)
    for component in problem.wind_fields:
        assert [component.at(float(s)) for s in points] == pytest.approx(component(points), abs=1e-13)
        assert [component.derivative_at(float(s)) for s in points] == pytest.approx(
            component.derivative(points), abs=1e-13
        )
