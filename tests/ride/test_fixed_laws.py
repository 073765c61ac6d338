"""The compiled fixed-law rides against the Python integrator (scipy's DOP853) and a quadrature."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import quad

import optivelo as ov
from optivelo.model.problem import Problem
from optivelo.model.rider import PowerTable
from optivelo.ride import fixed_laws
from optivelo.ride.fixed_laws import (
    CONSTANT_POWER,
    FULL_POWER,
    HOLD_SPEED,
    FixedLawCourse,
    prepared_course,
    ride_fixed_law,
)
from optivelo.ride.simulate import REPORT_STEP_M, integrate_state
from tests.helpers import PAPER_START_MPS, paper_problem

LENGTH_M = 2_000.0
RTOL = 1e-9
"""How closely the compiled ride and the Python integrator agree at B [-] (see :func:`reference`)."""


def hilly_problem(start_mps: float, rider: ov.Rider | None = None) -> Problem:
    """2 km of rolling hills (grades to 9 %) at 10 m, with a wind from the side ahead."""
    x = np.linspace(0.0, LENGTH_M, 201)
    elevation = 6.0 * np.sin(2.0 * np.pi * x / 900.0) + 2.5 * np.sin(2.0 * np.pi * x / 310.0 + 1.0)
    course = ov.Course.from_samples(x, elevation, heading_deg=np.full(x.shape, 30.0))
    return paper_problem(
        course=course,
        rider=rider,
        wind=ov.Wind.vector(3.0, 75.0),
        boundary=ov.Boundary(start_mps, 8.0),
    )


def python_law(
    problem: Problem, law: str, power_w: float
) -> tuple[Callable[[float, float], float], Callable[[float, float], float] | None]:
    """The law's power and brake on floats, written out again for the reference."""
    rider = problem.rider

    def resistance(x: float, v: float) -> float:
        return sum(problem.point_forces(x, v))

    if law == FULL_POWER:
        return (lambda x, v: rider.max_power_at(v)), None
    if law == CONSTANT_POWER:
        return (lambda x, v: min(power_w, rider.max_power_at(v))), None
    return (lambda x, v: max(resistance(x, v) * v, 0.0)), (lambda x, v: max(-resistance(x, v), 0.0))


def reference(
    problem: Problem, law: str, power_w: float, start_mps: float, floor_mps: float = 0.0
) -> tuple[object, float, str, np.ndarray, np.ndarray]:
    """``integrate_state`` at 2.5e-14, reporting at the course's nodes.

    Its own time and energy at B move by up to 2e-8 between its tolerances 1e-11,
    1e-12 and 1e-13 on these courses; at 2.5e-14 they come within a few 1e-10 of the
    compiled ride's, which move by less than 1e-11 between 1e-11 and 1e-13.
    """
    power, brake = python_law(problem, law, power_w)
    x = problem.course.distance_m
    return integrate_state(
        problem, float(x[0]), float(x[-1]), [start_mps, 0.0, 0.0, 0.0, 0.0], power,
        floor_mps=floor_mps, t_eval=x, max_step_m=REPORT_STEP_M, brake=brake, rtol=2.5e-14,
    )  # fmt: skip


@pytest.mark.parametrize("start_mps", [0.0, PAPER_START_MPS], ids=["standing", "flying"])
@pytest.mark.parametrize(("law", "power_w"), [(FULL_POWER, 0.0), (CONSTANT_POWER, 260.0)])
def test_a_power_law_matches_the_python_integration(law: str, power_w: float, start_mps: float) -> None:
    problem = hilly_problem(start_mps)
    ride = ride_fixed_law(problem, law, power_w, floor_mps=0.05)
    _, stop, reason, _, states = reference(problem, law, power_w, start_mps, floor_mps=0.05)
    assert (ride.reason, reason) == ("end", "end")
    assert ride.stop_m == stop == LENGTH_M
    np.testing.assert_array_equal(ride.distance_m, problem.course.distance_m)
    # time, energy and the works at B; the time at every node; the speed there (the Python's dense output)
    np.testing.assert_allclose(ride.states[1:, -1], states[1:, -1], rtol=RTOL)
    np.testing.assert_allclose(ride.states[1], states[1], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ride.states[0], states[0], rtol=1e-7)


@pytest.mark.parametrize("start_mps", [0.0, PAPER_START_MPS], ids=["standing", "flying"])
def test_cells_that_will_not_refine_give_the_ride_by_scipy(monkeypatch: pytest.MonkeyPatch, start_mps: float) -> None:
    """No refinement pass allowed: the compiled ride gives up, and the same ride comes from scipy's steps."""
    problem = hilly_problem(start_mps)
    compiled = FixedLawCourse(problem).ride(CONSTANT_POWER, 260.0, floor_mps=0.05)
    monkeypatch.setattr(fixed_laws, "_MAX_PASSES", 0)
    fallback = FixedLawCourse(problem).ride(CONSTANT_POWER, 260.0, floor_mps=0.05)
    assert (fallback.reason, fallback.stop_m) == (compiled.reason, compiled.stop_m) == ("end", LENGTH_M)
    # scipy at its default tolerance (1e-11) moves by up to 2e-8 against itself at 1e-13 (see above)
    np.testing.assert_allclose(fallback.states[1:, -1], compiled.states[1:, -1], rtol=1e-7)


@pytest.mark.slow
def test_a_power_table_is_ridden_as_the_rider_gives_it() -> None:
    rider = ov.Rider(76.0, PowerTable.from_samples([0.0, 5.0, 10.0, 20.0], [600.0, 900.0, 700.0, 300.0]))
    problem = hilly_problem(PAPER_START_MPS, rider)
    ride = ride_fixed_law(problem, FULL_POWER)
    _, _, _, _, states = reference(problem, FULL_POWER, 0.0, PAPER_START_MPS)
    np.testing.assert_allclose(ride.states[1:, -1], states[1:, -1], rtol=RTOL)


def test_the_held_speed_spends_the_quadrature_of_the_positive_resistance() -> None:
    problem = hilly_problem(PAPER_START_MPS)
    speed = 9.0
    ride = ride_fixed_law(problem, HOLD_SPEED, start_speed_mps=speed)
    np.testing.assert_allclose(ride.states[0], speed, rtol=1e-12)
    np.testing.assert_allclose(ride.states[1], problem.course.distance_m / speed, rtol=1e-12, atol=1e-12)
    x = problem.course.distance_m

    def positive(s: float) -> float:
        return max(sum(problem.point_forces(s, speed)), 0.0)

    energy = sum(quad(positive, a, b, epsabs=1e-11, epsrel=1e-13, limit=200)[0] for a, b in itertools.pairwise(x))
    assert ride.states[2, -1] == pytest.approx(energy, rel=1e-11)  # the Python integrator's is 8e-8 off (its kinks)
    _, _, _, _, states = reference(problem, HOLD_SPEED, 0.0, speed)
    np.testing.assert_allclose(ride.states[3:, -1], states[3:, -1], rtol=RTOL)


def test_fig3_full_power_matches_the_python_integration() -> None:
    """Fig. 3: the paper's rider and course, full power from 5 km/h (the upper border of the domain)."""
    problem = paper_problem()
    ride = ride_fixed_law(problem, FULL_POWER)
    _, _, _, _, states = reference(problem, FULL_POWER, 0.0, PAPER_START_MPS)
    assert ride.reason == "end"
    np.testing.assert_allclose(ride.states[:, -1], states[:, -1], rtol=RTOL)


def test_a_fall_through_the_floor_stops_where_the_python_integration_does() -> None:
    x = np.linspace(0.0, 2_000.0, 201)
    wall = np.where(x > 1_000.0, 0.5 * (x - 1_000.0), 0.0)  # a 50 % wall after a flat kilometre
    problem = paper_problem(course=ov.Course.from_samples(x, wall), boundary=ov.Boundary(PAPER_START_MPS, 2.0, 1.0))
    ride = ride_fixed_law(problem, CONSTANT_POWER, 300.0, floor_mps=1.0)
    _, stop, reason, _, states = reference(problem, CONSTANT_POWER, 300.0, PAPER_START_MPS, floor_mps=1.0)
    assert (ride.reason, reason) == ("floor", "floor")
    assert ride.stop_m == pytest.approx(stop, abs=1e-6)
    assert ride.states.shape == states.shape
    np.testing.assert_allclose(ride.states, states, rtol=1e-8)


def test_a_start_below_the_floor_rises_through_it() -> None:
    problem = hilly_problem(0.0)
    assert problem.boundary.floor_mps > 1.0
    ride = ride_fixed_law(problem, FULL_POWER, floor_mps=problem.boundary.floor_mps)
    assert ride.reason == "end"


def test_a_python_max_power_is_ridden_by_the_python_integrator() -> None:
    rider = ov.Rider(76.0, lambda v: 900.0 - 10.0 * np.asarray(v))
    problem = hilly_problem(PAPER_START_MPS, rider)
    assert not FixedLawCourse(problem).compiled
    ride = ride_fixed_law(problem, FULL_POWER)
    _, _, _, _, states = reference(problem, FULL_POWER, 0.0, PAPER_START_MPS)
    np.testing.assert_allclose(ride.states[:, -1], states[:, -1], rtol=2e-8)  # at its default tolerance


def test_the_cells_serve_copies_of_the_problem_with_another_objective() -> None:
    problem = hilly_problem(PAPER_START_MPS)
    prepared = prepared_course(problem)
    assert prepared_course(dataclasses.replace(problem, objective=ov.Objective.min_time(5e5))) is prepared
    assert prepared_course(dataclasses.replace(problem, course=dataclasses.replace(problem.course))) is not prepared
    first = ride_fixed_law(problem, FULL_POWER)
    assert ride_fixed_law(problem, FULL_POWER) is first  # remembered
    assert not first.states.flags.writeable


_CRAWL_PASSES = 4
"""Refinement passes the crawl is allowed [-]."""


def test_a_crawl_up_a_climb_is_ridden_by_the_compiled_cells_as_the_work_energy_balance_says(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """30 W up 500 m at 11 %, nearly no drag: the speed relaxes to ``v* = P / R`` and crawls.

    The state equation in distance is stiff there (relaxation length ``m v*^3 / P``,
    0.1 m, against 10 m cells). With ``R`` constant, ``P t = R L + m (v_B^2 - v_A^2) / 2``
    and ``v_B = v*`` to rounding (``v* - v`` falls as ``exp(-x / l)``): the time and
    energy in closed form (the drag, 1e-9 kg/m, does less than 5e-6 J of the 36 kJ).
    The compiled cells ride it in a few refinement passes (pass by pass, one cell
    split at a time where the steps are unstable, it took hundreds), without scipy's fallback.
    """
    course = ov.Course.from_samples(np.array([0.0, 500.0]), np.array([0.0, 55.0]), resolution_m=10.0)
    problem = paper_problem(course=course, resistance=ov.Resistance.constant(1e-9, 3.1), boundary=ov.Boundary(3.0, 1.0))

    def no_fallback(*args: object) -> None:
        raise AssertionError("the compiled cells must ride the crawl")

    monkeypatch.setattr(FixedLawCourse, "_python_ride", no_fallback)
    monkeypatch.setattr(fixed_laws, "_MAX_PASSES", _CRAWL_PASSES)
    ride = FixedLawCourse(problem).ride(CONSTANT_POWER, 30.0, floor_mps=0.05)
    resistance = float(problem.resistance_n(problem.inputs(np.array([250.0])), np.array([0.0]))[0])
    crawl = 30.0 / resistance
    assert 0.3 < crawl < 0.4
    time_s = (resistance * 500.0 + 0.5 * problem.rider.mass_kg * (crawl**2 - 3.0**2)) / 30.0
    assert ride.reason == "end"
    assert ride.states[0, -1] == pytest.approx(crawl, rel=1e-9)
    assert ride.states[1, -1] == pytest.approx(time_s, rel=1e-9)
    assert ride.states[2, -1] == pytest.approx(30.0 * time_s, rel=1e-9)


@pytest.mark.slow  # scipy at 2.5e-14 along the crawl: 15-20 s
@pytest.mark.parametrize("power_w", [40.0, 120.0])
def test_a_slow_constant_power_ride_matches_the_python_integration(power_w: float) -> None:
    """Down to a crawl up the 9 % ramps of the hills (the cells split up front for it), against scipy's DOP853."""
    problem = hilly_problem(PAPER_START_MPS)
    ride = FixedLawCourse(problem).ride(CONSTANT_POWER, power_w, floor_mps=0.05)
    _, _, reason, _, states = reference(problem, CONSTANT_POWER, power_w, PAPER_START_MPS, floor_mps=0.05)
    assert (ride.reason, reason) == ("end", "end")
    np.testing.assert_allclose(ride.states[1:, -1], states[1:, -1], rtol=RTOL)
    np.testing.assert_allclose(ride.states[0], states[0], rtol=1e-7)
