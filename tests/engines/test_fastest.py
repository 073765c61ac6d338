"""The fastest ride (``optivelo.engines.fastest``): full power all the way, the finishing speed free."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import optivelo as ov
from optivelo.engines.fastest import FASTEST_OBJECTIVE, fastest_summary, solve_fastest
from optivelo.model.fields import Field
from optivelo.ride.verify import verify_plan

MASS_KG = 750.0 / 9.81
MAX_POWER_W = 906.0
DRAG_KG_PER_M = 0.189
ROLLING_N = 5.0
START_MPS = 5.0 / 3.6


def paper_problem(
    course: ov.Course, wind: ov.Wind | None = None, rider: ov.Rider | None = None, end_mps: float = 55.0 / 3.6
) -> ov.Problem:
    """The paper's rider on a course, for one hour and ``end_mps`` at B (neither is used by the fastest ride)."""
    return ov.Problem(
        course=course,
        rider=rider or ov.Rider(MASS_KG, MAX_POWER_W),
        resistance=ov.Resistance.constant(DRAG_KG_PER_M, ROLLING_N),
        boundary=ov.Boundary(START_MPS, end_mps),
        objective=ov.Objective.min_energy(3600.0),
        wind=wind or ov.Wind.still(),
    )


def ramp(grade: float, start_m: float, end_m: float, length_m: float) -> ov.Course:
    """A flat course with one straight climb of ``grade`` from ``start_m`` to ``end_m``, on a 10 m grid."""
    x = np.linspace(0.0, length_m, int(length_m / 10.0) + 1)
    elevation = grade * (np.clip(x, start_m, end_m) - start_m)
    return ov.Course(x, Field.from_samples(x, elevation), name="ramp")


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # brentq probing next to the terminal speed
@pytest.mark.parametrize("tail_mps", [0.0, -3.0, 2.0])
def test_flat_course_by_quadrature(tail_mps: float) -> None:
    """m v^2 dv/dx = N - v R(v): the distance and the time to each speed by quadrature; E = N t.

    1 km, so that the ride is still accelerating at B (within 1e-3 of its terminal speed).
    """
    length = 1000.0
    course = ov.maronski1994_fig2(length_m=length, hill_height_m=0.0)
    plan = solve_fastest(paper_problem(course, ov.Wind.along(tail_mps)))

    def excess(v: float) -> float:
        air = v - tail_mps
        return MAX_POWER_W - v * (DRAG_KG_PER_M * air * abs(air) + ROLLING_N)

    def distance(v: float) -> float:
        return quad(lambda u: MASS_KG * u**2 / excess(u), START_MPS, v, epsabs=0, epsrel=1e-13, limit=200)[0]

    terminal = brentq(excess, 5.0, 40.0, xtol=1e-14)
    end_speed = brentq(lambda v: distance(v) - length, START_MPS + 1e-6, terminal * (1.0 - 1e-12), xtol=1e-13)
    time = quad(lambda u: MASS_KG * u / excess(u), START_MPS, end_speed, epsabs=0, epsrel=1e-13, limit=200)[0]
    assert plan.time_s == pytest.approx(time, rel=1e-8)
    assert plan.profile["speed_mps"][-1] == pytest.approx(end_speed, rel=1e-8)
    assert plan.energy_j == pytest.approx(MAX_POWER_W * time, rel=1e-8)


def test_hilly_course_is_the_upper_border_of_the_domain() -> None:
    """Free end: the time of the admissible domain's upper border into the speed full power arrives at."""
    problem = paper_problem(ov.maronski1994_fig2(length_m=8000.0, hill_height_m=60.0))
    plan = solve_fastest(problem)
    arrival = float(plan.profile["speed_mps"][-1])
    into_arrival = dataclasses.replace(problem, boundary=ov.Boundary(START_MPS, arrival))
    assert plan.time_s == pytest.approx(ov.admissible_domain(into_arrival).fastest_time_s(), rel=1e-9)
    # a finishing speed imposed below the arrival costs time: the domain's border then coasts into B
    slower = dataclasses.replace(problem, boundary=ov.Boundary(START_MPS, 0.5 * arrival))
    assert plan.time_s < ov.admissible_domain(slower).fastest_time_s()


def test_the_plan_its_phases_program_and_json() -> None:
    problem = paper_problem(ov.maronski1994_fig2(length_m=4000.0, hill_height_m=40.0))
    plan = solve_fastest(problem)
    assert plan.problem.objective == FASTEST_OBJECTIVE
    assert plan.lagrange_multiplier == 0.0
    assert [(p.kind, p.start_m, p.end_m) for p in plan.phases] == [("max-power", 0.0, 4000.0)]
    assert [s.power_setting.tolist() for s in plan.program.segments] == [[1.0] * 401]
    assert np.all(plan.profile["power_w"] == MAX_POWER_W)
    assert plan.profile["speed_mps"][0] == START_MPS
    assert plan.verification["speed_error_mps"] < 1e-6
    data = json.loads(plan.to_json())
    assert data["objective"] == {"kind": "min-time", "target": None}
    assert data["solver"]["method"] == "exact"
    # the energy balance of eq. (12), from the profile alone
    split = sum(plan.profile[key][-1] for key in ("drag_work_j", "rolling_work_j", "potential_energy_j",
                                                   "kinetic_energy_j"))  # fmt: skip
    assert split == pytest.approx(plan.energy_j, rel=1e-9)
    summary = fastest_summary(plan)
    assert summary.splitlines()[0] == "maronski1994-fig2: 4.000 km, the fastest ride, full power all the way"
    assert "finish" in summary
    assert "multiplier" not in summary


def test_the_free_end_speed_is_what_verification_leaves_unchecked() -> None:
    plan = solve_fastest(paper_problem(ov.maronski1994_fig2(length_m=4000.0, hill_height_m=40.0)))
    with pytest.raises(ov.VerificationError, match="end speed"):
        verify_plan(plan, free_end_speed=False)


def test_brakes_are_not_used() -> None:
    rider = ov.Rider(MASS_KG, MAX_POWER_W, brake_deceleration_mps2=3.0)
    plan = solve_fastest(paper_problem(ov.maronski1994_fig2(length_m=4000.0, hill_height_m=40.0), rider=rider))
    assert np.all(plan.profile["brake_force_n"] == 0.0)
    assert np.max(np.abs(plan.profile["brake_work_j"])) < 1e-6 * plan.energy_j


def test_a_climb_full_power_cannot_ride_fails_saying_where() -> None:
    """250 W hold 250 / (m g 0.3) = 1.11 m/s on a 30 % climb: below the floor of 5 km/h."""
    problem = paper_problem(ramp(0.30, 1000.0, 1500.0, 2000.0), rider=ov.Rider(MASS_KG, 250.0))
    with pytest.raises(ov.InfeasibleError, match=r"floor boundary\.min_speed_mps = 1\.38\d+ m/s") as raised:
        solve_fastest(problem)
    where = float(str(raised.value).split(" m, on a grade")[0].rsplit(" ", 1)[1])
    assert 1000.0 < where < 1500.0
    assert "on a grade of 30.0%" in str(raised.value)


def test_a_speed_limit_full_power_would_pass_is_refused() -> None:
    course = ov.maronski1994_fig2(length_m=4000.0, hill_height_m=40.0)
    limited = dataclasses.replace(course, speed_limit_mps=Field.constant(12.0))
    with pytest.raises(ov.NotAdmissibleError, match=r"speed limit.*collocation engine") as raised:
        solve_fastest(paper_problem(limited, end_mps=START_MPS))
    assert raised.value.distance_m is not None
    assert 0.0 < raised.value.distance_m < 4000.0
    roomy = dataclasses.replace(course, speed_limit_mps=Field.constant(30.0))
    plan = solve_fastest(paper_problem(roomy))
    assert plan.time_s == pytest.approx(solve_fastest(paper_problem(course)).time_s, rel=1e-12)
    assert np.all(plan.profile["speed_limit_mps"] == 30.0)


def test_critical_power_rider_goes_to_collocation_and_bad_methods() -> None:
    rider = ov.Rider(MASS_KG, MAX_POWER_W, critical_power_w=250.0, w_prime_j=15_000.0)
    problem = paper_problem(ov.maronski1994_fig2(length_m=2000.0, hill_height_m=0.0), rider=rider)
    with pytest.raises(ov.NotAdmissibleError, match="critical-power rider"):
        solve_fastest(problem, "exact")
    with pytest.raises(ov.InputError, match="method: must be one of"):
        solve_fastest(problem, "fastest")
