"""Every real course plans through ``method="auto"``: a verified plan, or an infeasibility that is proved.

A proved infeasibility is confirmed here independently: the full-power ride from A
(integrated by :func:`~optivelo.ride.simulate.simulate`, not by the engines' own
sweep) is slower than the time asked, or arrives below the finishing speed asked.
The corpus courses are read on coarse grids (the point is coverage; the default
10 m grid is timed in ``benchmarks/bench_real_courses.py``).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import optivelo
from optivelo import Boundary, Course, InfeasibleError, Objective, Problem, Resistance, Rider
from optivelo.defaults import DEFAULT_RESOLUTION_M
from optivelo.engines.bounds import full_power_sweep
from optivelo.engines.exact.construction import solve_exact
from optivelo.engines.exact.steep import Excursions, Section
from optivelo.engines.fastest import solve_fastest
from optivelo.io import bundled_course_path
from optivelo.io.courses import ImportedCourse, import_course
from optivelo.model.wind import Wind
from optivelo.ride.plan import Plan
from optivelo.ride.simulate import PowerProgram, ProgramSegment, simulate
from optivelo.scenario import planning
from optivelo.studies.examples import maronski1994_fig3_problem

CORPUS = Path(__file__).resolve().parents[1] / "data" / "corpus"
RIDER_FILE = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
STRONG = Rider(83.0, 1300.0, critical_power_w=410.0, w_prime_j=22_000.0, brake_deceleration_mps2=3.0)
STRONG_RESISTANCE = Resistance.constant(0.5 * 1.225 * 0.19, 0.004 * 83.0 * 9.81)
STRONG_RIDER_FILE = {
    "rider": {"mass_kg": 83.0, "max_power_w": 1300.0, "critical_power_w": 410.0, "w_prime_j": 22_000.0,
              "brake_deceleration_mps2": 3.0},
    "resistance": {"cda_m2": 0.19, "crr": 0.004},
}
"""The strong rider of issue 13 as a rider file (``optivelo plan --fastest --rider``)."""


def corpus_courses() -> list[tuple[Path, int | None]]:
    """The corpus recordings and the bundled files, with the part of a file to plan (korita holds two)."""
    korita = bundled_course_path("korita-zbevnica.gpx")
    return [*[(path, None) for path in sorted(CORPUS.glob("*.fit"))], (korita, 1), (korita, 2),
            (bundled_course_path("4078723797.fit"), None)]


def course_id(course: tuple[Path, int | None]) -> str:
    path, part = course
    return path.name if part is None else f"{path.name}-part{part}"


def full_power(problem: Problem) -> tuple[float, float]:
    """Time [s] and speed at B [m/s] of full power from A, by the reference integrator."""
    course = problem.course
    program = PowerProgram((ProgramSegment(course.start_m, course.end_m, course.distance_m[[0, -1]], np.ones(2)),))
    ride = simulate(problem, program)
    assert ride.stalled_at_m is None
    return float(ride.time_s[-1]), float(ride.speed_mps[-1])


def check_outcome(problem: Problem, method: str = "auto") -> Plan | None:
    """Solve; a plan must be verified and meet its target, a refusal must be proved by the full-power ride."""
    try:
        plan = optivelo.solve(problem, method)
    except InfeasibleError as error:
        refusal = error
    else:
        refusal = None
    if refusal is not None:
        fastest_s, arrival_mps = full_power(problem)
        objective = problem.objective
        too_short = objective.kind == "min-energy" and objective.target < fastest_s
        too_fast = not objective.free_end_speed and problem.boundary.end_speed_mps > arrival_mps
        assert too_short or too_fast, f"an infeasibility that full power does not confirm: {refusal}"
        assert refusal.limit is not None
        return None
    assert plan.verification["time_error_s"] <= 1e-3 * plan.time_s
    if problem.objective.kind == "min-energy":
        assert plan.time_s == pytest.approx(problem.objective.target, rel=1e-4)
    return plan


@functools.cache
def corpus_course(course: tuple[Path, int | None], resolution_m: float) -> ImportedCourse:
    """A corpus course read on a grid of ``resolution_m`` [m], once per test run for all the averages."""
    path, part = course
    return import_course(path, resolution_m=resolution_m, part=part)


@functools.cache
def corpus_problem(course: tuple[Path, int | None], average_kmh: float, resolution_m: float) -> Problem:
    """The least-energy problem at ``average_kmh`` [km/h] on a corpus course (built once per test run)."""
    imported = corpus_course(course, resolution_m)
    target = round(imported.course.length_m / (average_kmh / 3.6))
    return planning.build_problem(imported, RIDER_FILE, Objective.min_energy(target))


@functools.cache
def corpus_outcome(course: tuple[Path, int | None], average_kmh: float, resolution_m: float) -> Plan | None:
    """:func:`check_outcome` of :func:`corpus_problem`, once per test run: the sweep's 28 km/h plans serve Problem 2.

    A failed check raises, and a raised call is not cached: a test that asks again checks again.
    """
    return check_outcome(corpus_problem(course, average_kmh, resolution_m))


def inverse_problem(problem: Problem, plan: Plan) -> Problem:
    """Problem 2 with the energy of a Problem-1 plan, on the same boundary: a free finish stays free.

    A course read for planning has a free finish (``objective.free_end_speed``), its
    ``boundary.end_speed_mps`` a placeholder (the average speed): a ``min-time``
    objective without ``free_end_speed`` imposes that placeholder, another problem
    (on 2015-10-13-08-43-15.fit at 28 km/h: 1491.6 s against the free finish's 1483 s).
    """
    free = problem.objective.free_end_speed
    return dataclasses.replace(problem, objective=Objective.min_time(plan.energy_j, free_end_speed=free))


@pytest.mark.parametrize("average_kmh", [28.0])
@pytest.mark.parametrize("name", ["2015-10-13-08-43-15.fit", "garmin-fenix-5-bike.fit"])
def test_short_corpus_courses_plan(name: str, average_kmh: float) -> None:
    assert corpus_outcome((CORPUS / name, None), average_kmh, 50.0) is not None


@pytest.mark.slow
def test_problem_2_with_the_energy_of_a_short_course_s_plan_returns_its_time() -> None:
    """Corollary 1 on the 11.5 km recording at a 50 m grid (the 28 km/h plan of the test above, when it ran first)."""
    course = (CORPUS / "2015-10-13-08-43-15.fit", None)
    problem = corpus_problem(course, 28.0, 50.0)
    plan = corpus_outcome(course, 28.0, 50.0)
    assert plan is not None
    inverse = optivelo.solve(inverse_problem(problem, plan), "auto")
    assert inverse.time_s == pytest.approx(plan.time_s, rel=1e-3)
    assert inverse.energy_j == pytest.approx(plan.energy_j, rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize(
    "target", [Objective.min_energy(5415.0), Objective.min_time(610_000.0)], ids=["1:30:15", "610kJ"]
)
def test_edge810_near_coasting_cruise_passes_its_re_simulation(target: Objective) -> None:
    """Issue 13: 1:30:15 and 610 kJ on the 41 km Edge 810 recording at the default grid, refused on main.

    A cruise at ~0.5 W on a gentle descent (34.1-34.5 km) lay inside the bound tolerance of
    coasting and was re-simulated at 0 W: 0.022 m/s (1:30:15) and 0.027 m/s (610 kJ) below the
    plan on every repaired mesh, against a speed tolerance of 0.01 m/s.
    """
    imported = corpus_course((CORPUS / "Edge810-Vector-2013-08-16-15-35-10.fit", None), DEFAULT_RESOLUTION_M)
    plan = check_outcome(planning.build_problem(imported, RIDER_FILE, target))
    assert plan is not None


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("average_kmh", [20.0, 28.0, 36.0])
@pytest.mark.parametrize("course", corpus_courses(), ids=course_id)
def test_every_corpus_course_plans_or_is_proved_infeasible(course: tuple[Path, int | None], average_kmh: float) -> None:
    corpus_outcome(course, average_kmh, 100.0)


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("course", corpus_courses(), ids=course_id)
def test_problem_2_with_the_energy_of_the_28_kmh_plan_returns_its_time(course: tuple[Path, int | None]) -> None:
    """Corollary 1: the least time for the energy of the least-energy plan is that plan's time."""
    problem = corpus_problem(course, 28.0, 100.0)
    plan = corpus_outcome(course, 28.0, 100.0)  # the sweep's plan when it ran first in this process
    assert plan is not None
    inverse = optivelo.solve(inverse_problem(problem, plan), "auto")
    assert inverse.time_s == pytest.approx(plan.time_s, rel=1e-3)


@pytest.mark.parametrize(
    ("name", "distance_m", "elevation_m"),
    [("flat 10 km", [0.0, 10_000.0], [0.0, 0.0]), ("6 km at 8 %", [0.0, 6_000.0], [0.0, 480.0])],
)
def test_fastest_ride_of_a_critical_power_rider(name: str, distance_m: list[float], elevation_m: list[float]) -> None:
    """The strong rider of issue 13, whose fastest ride IPOPT did not find (Maximum_Iterations_Exceeded)."""
    course = Course.from_samples(np.array(distance_m), np.array(elevation_m), resolution_m=20.0)
    problem = Problem(course, STRONG, STRONG_RESISTANCE, Boundary(5.0 / 3.6, 5.0 / 3.6), Objective.min_energy(1.0))
    plan = solve_fastest(problem)
    balance = plan.profile["w_prime_balance_j"]
    assert balance.min() >= -1e-4 * 22_000.0
    assert balance[-1] == pytest.approx(0.0, abs=1e-3 * 22_000.0)  # the fastest ride empties W'
    at_cp = full_power_sweep(problem, power_w=410.0)  # riding at CP never empties W': the plan beats it
    assert plan.time_s < at_cp.time_s


def check_fastest_outcome(problem: Problem) -> Plan | None:
    """The fastest ride of a critical-power rider: a verified plan that empties W', or a proved infeasibility.

    A refusal is confirmed by the reference integrator: full power from A falls to
    the floor speed before B. A plan must keep the re-simulated balance of W' above
    ``-1e-4 W'_0``, end with it near 0 unless it ends at full power or at the speed
    limit (a fastest ride leaves nothing unspent that it could spend: on
    garmin-edge-500-activity.fit the rider brakes into a corner 20 m before B and
    sprints out of it at 1300 W, W' recovered on the coast into the last corners),
    and take no less than full power all the way (by the reference integrator; riding
    at ``CP`` all the way is no bound here: it ignores the corners' speed limits).
    """
    refusal: InfeasibleError | None = None
    try:
        plan = solve_fastest(problem)
    except InfeasibleError as error:
        refusal = error
    if refusal is not None:
        course = problem.course
        program = PowerProgram((ProgramSegment(course.start_m, course.end_m, course.distance_m[[0, -1]],
                                               np.ones(2)),))
        ride = simulate(problem, program)
        stalled = ride.stalled_at_m is not None or ride.speed_mps.min() <= problem.boundary.floor_mps
        assert stalled, f"an infeasibility that full power does not confirm: {refusal}"
        return None
    balance = plan.profile["w_prime_balance_j"]
    w0 = STRONG.w_prime_j
    assert w0 is not None
    assert plan.verification["time_error_s"] <= 1e-4 * plan.time_s
    assert balance.min() >= -1e-4 * w0
    last = [phase for phase in plan.phases if phase.start_m < plan.problem.course.end_m - 1.0][-1]  # no sliver
    assert balance[-1] <= 1e-3 * w0 or last.kind in ("max-power", "limit")
    fastest_s, _ = full_power(plan.problem)  # the upper border of the domain: no ride is faster, W' or not
    assert fastest_s <= plan.time_s
    return plan


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("course", corpus_courses(), ids=course_id)
def test_the_fastest_ride_of_a_critical_power_rider_on_every_corpus_course(course: tuple[Path, int | None]) -> None:
    """Issue 13's strong rider from standing, each course read as ``optivelo plan`` reads it (10 m, corners).

    The 41 km Edge 810 recording failed here: its first plan missed its re-simulated
    time by 0.48 s (tolerance 0.29 s) while the program re-simulated settings
    interpolated between the intervals, not the transcription's own controls.
    """
    imported = corpus_course(course, DEFAULT_RESOLUTION_M)
    check_fastest_outcome(planning.build_problem(imported, STRONG_RIDER_FILE, None))


def head_wind_fig2(wind_mps: float, end_kmh: float) -> Problem:
    base = maronski1994_fig3_problem()
    boundary = Boundary(base.boundary.start_speed_mps, end_kmh / 3.6, base.boundary.floor_mps)
    return dataclasses.replace(base, wind=Wind.along(-wind_mps), boundary=boundary,
                               objective=Objective.min_time(700e3))


@pytest.mark.parametrize("method", ["exact", "collocation", "auto"])
@pytest.mark.parametrize("wind_mps", [2.0, 4.0])
def test_fig2_head_wind_55_kmh_finish_is_proved_infeasible(wind_mps: float, method: str) -> None:
    """Full power from the start reaches less than 55 km/h at B: the reason is that, from every method."""
    problem = head_wind_fig2(wind_mps, 55.0)
    _, arrival = full_power(problem)
    with pytest.raises(InfeasibleError, match="cannot be reached: full power from the start") as raised:
        optivelo.solve(problem, method)
    assert raised.value.limit == pytest.approx(arrival, rel=1e-4)


@pytest.mark.parametrize(("wind_mps", "end_kmh", "time_s"), [(2.0, 55.0, None), (4.0, 55.0, None), (4.0, 50.0, 3600.0),
                                                       (0.0, 60.0, 3600.0)])
def test_fig2_unreachable_finish_is_proved_before_any_excursion_is_shot(
    wind_mps: float, end_kmh: float, time_s: float | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Full power from A run to B below v_B, or backwards from v_B past the speed cap: refused before any shot.

    Problem 2 (700 kJ) as issue 13 asks, and Problem 1 (an hour), where the arc into B passes the cap first.
    """
    shot: list[float] = []
    solve_excursions = Excursions.solve

    def counted(self: Excursions, sections: list[Section]) -> Excursions:
        shot.append(self.multiplier)
        return solve_excursions(self, sections)

    monkeypatch.setattr(Excursions, "solve", counted)
    problem = head_wind_fig2(wind_mps, end_kmh)
    if time_s is not None:
        problem = dataclasses.replace(problem, objective=Objective.min_energy(time_s))
    with pytest.raises(InfeasibleError, match="cannot be reached: full power from the start") as raised:
        solve_exact(problem)
    assert shot == []
    assert raised.value.limit == pytest.approx(full_power(problem)[1], rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("wind_mps", [2.0, 4.0])
def test_fig2_head_wind_40_kmh_finish_plans(wind_mps: float) -> None:
    plan = check_outcome(head_wind_fig2(wind_mps, 40.0))
    assert plan is not None


def test_short_loop_with_4_percent_grades_plans_at_27_kmh() -> None:
    """A 2.7 km loop, grades to 4 %: the exact construction's bracket edge is no proof; the rider brakes."""
    x = np.linspace(0.0, 2700.0, 271)
    h = 8.5 * np.sin(2.0 * np.pi * x / 2700.0) * np.sin(4.0 * np.pi * x / 2700.0)
    course = Course.from_samples(x, h, resolution_m=10.0)
    rider = Rider(80.0, 900.0, brake_deceleration_mps2=3.0)
    problem = Problem(course, rider, Resistance.constant(0.5 * 1.2 * 0.3, 0.004 * 80 * 9.81),
                      Boundary(5.0 / 3.6, 27.0 / 3.6), Objective.min_energy(2700.0 / (27.0 / 3.6)))
    assert np.max(np.abs(course.grade(x))) < 0.045
    plan = check_outcome(problem)
    assert plan is not None


@st.composite
def hilly_problems(draw: st.DrawFn) -> Problem:
    length = draw(st.floats(1_000.0, 50_000.0))
    pieces = draw(st.integers(2, 12))
    grades = np.array(draw(st.lists(st.floats(-0.12, 0.12), min_size=pieces, max_size=pieces)))
    x = np.linspace(0.0, length, pieces + 1)
    h = np.concatenate([[0.0], np.cumsum(grades * np.diff(x))])
    course = Course.from_samples(x, h, resolution_m=max(50.0, length / 400.0))
    wind = Wind.along(draw(st.floats(-6.0, 6.0)))
    average = draw(st.floats(15.0, 45.0)) / 3.6
    rider = Rider(80.0, 900.0, brake_deceleration_mps2=3.0)
    return Problem(course, rider, Resistance.constant(0.18, 3.1), Boundary(5.0 / 3.6, average, 1.0),
                   Objective.min_energy(length / average), wind=wind)


@pytest.mark.slow
@pytest.mark.long
@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(hilly_problems())
def test_random_hilly_courses_plan_or_are_proved_infeasible(problem: Problem) -> None:
    check_outcome(problem)
