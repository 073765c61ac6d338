"""A standing start in the collocation engine: the launch at full power, the rest by collocation, against exact."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import optivelo as ov
from optivelo.errors import VerificationError
from tests.helpers import PAPER_MAX_POWER_W, paper_problem


@pytest.mark.slow
def test_collocation_from_standing_agrees_with_the_exact_engine() -> None:
    problem = paper_problem(
        course=ov.maronski1994_fig2(10_000.0, 150.0),
        boundary=ov.Boundary(0.0, 10.0),
        objective=ov.Objective.min_energy(1000.0, free_end_speed=True),
    )
    collocation = ov.solve(problem, "collocation")
    exact = ov.solve(problem, "exact")
    assert collocation.profile["speed_mps"][0] == 0.0
    assert "standing_start" in collocation.solver
    assert collocation.time_s == pytest.approx(1000.0, rel=1e-6)
    assert collocation.energy_j == pytest.approx(exact.energy_j, rel=1e-4)
    first = collocation.profile["time_s"] <= 3.0
    full = np.full(np.count_nonzero(first), PAPER_MAX_POWER_W)
    assert collocation.profile["power_w"][first] == pytest.approx(full, rel=1e-3)


@pytest.mark.slow
def test_a_critical_power_rider_from_standing_keeps_w_prime_on_a_climb() -> None:
    """The fastest ride up 6 km at 8 % from standing (issue 13): the joined plan's balance of W' stays >= 0.

    It read -20.7 J (-9e-4 W'_0) when the launch's join integrated Skiba's equation
    through the nodal power instead of the program's segments.
    """
    rider = ov.Rider(83.0, 1300.0, critical_power_w=410.0, w_prime_j=22_000.0, brake_deceleration_mps2=3.0)
    x = np.linspace(0.0, 6000.0, 61)
    course = ov.Course.from_samples(x, 0.08 * x, resolution_m=10.0)
    resistance = ov.Resistance.constant(0.5 * 1.225 * 0.19, 0.004 * 83.0 * 9.81)
    problem = ov.Problem(course, rider, resistance, ov.Boundary(0.0, 6.0), ov.Objective.min_time(free_end_speed=True))
    plan = ov.solve(problem, "collocation")
    assert "standing_start" in plan.solver
    balance = plan.profile["w_prime_balance_j"]
    assert balance.min() >= -1e-4 * rider.w_prime_j


def test_the_rest_of_a_standing_start_keeps_w_prime_0_and_the_fastest_ride_spends_all_of_w_prime() -> None:
    """Issue 13's rider from standing: up 1.5 km at 5 % (W' spent), down 1 km at 8 % (recovered), 1.5 km flat.

    The rest of the course was planned for a rider whose W'_0 was what the launch
    left (57 J less), who recovers only towards that: the real rider's balance,
    Skiba's equation for W'_0 along the joined plan, came out higher after each
    recovery, and was left at B (here 4.9 J; 20.3 J on 40 km of rolling hills). The
    rest now starts from the launch's balance of the same W'_0: 7e-4 J are left.
    """
    rider = ov.Rider(83.0, 1300.0, critical_power_w=410.0, w_prime_j=22_000.0, brake_deceleration_mps2=3.0)
    x = np.linspace(0.0, 4000.0, 401)
    elevation = 100.0 + 0.05 * np.minimum(x, 1500.0) - 0.08 * np.clip(x - 1500.0, 0.0, 1000.0)
    course = ov.Course.from_samples(x, elevation, resolution_m=10.0)
    resistance = ov.Resistance.constant(0.5 * 1.225 * 0.19, 0.004 * 83.0 * 9.81)
    problem = ov.Problem(course, rider, resistance, ov.Boundary(0.0, 6.0), ov.Objective.min_time(free_end_speed=True))
    plan = ov.solve(problem, "collocation")
    assert "standing_start" in plan.solver
    balance, distance = plan.profile["w_prime_balance_j"], plan.profile["distance_m"]
    assert balance[0] == rider.w_prime_j
    assert balance[distance <= 1500.0].min() < 1.0  # spent on the climb
    assert balance[distance >= 2500.0].max() > 0.3 * rider.w_prime_j  # and recovered on the descent
    assert balance.min() >= -1e-4 * rider.w_prime_j
    assert balance[-1] <= 0.5  # the fastest ride leaves nothing unspent [J]


def _short_standing_problem() -> ov.Problem:
    """2 km of the paper's Fig. 2 course from standing at 25 km/h (a few tenths of a second to solve)."""
    return paper_problem(
        course=ov.maronski1994_fig2(2000.0, 50.0),
        boundary=ov.Boundary(0.0, 8.0),
        objective=ov.Objective.min_energy(2000.0 / (25.0 / 3.6), free_end_speed=True),
    )


def test_the_joined_plan_is_re_simulated_once_and_verified(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the engine finishing the join, the whole ride from 0 m/s is the one plan re-simulated and checked."""
    from optivelo.engines import launch
    from optivelo.engines.collocation import solve as collocation_solve

    checked: list[float] = []
    real_verify_plan = launch.verify_plan

    def counting(plan: ov.Plan, *tolerances: float, **given: Any) -> dict[str, float]:
        checked.append(float(plan.profile["speed_mps"][0]))
        return real_verify_plan(plan, *tolerances, **given)

    def own_check(plan: ov.Plan) -> dict[str, float]:
        raise AssertionError("the engine's own plan should not be checked apart from the joined one")

    monkeypatch.setattr(launch, "verify_plan", counting)
    monkeypatch.setattr(collocation_solve, "_verify", own_check)
    plan = ov.solve(_short_standing_problem(), "collocation")
    assert checked == [0.0]  # once, and from standing
    assert "time_error_s" in plan.verification
    assert plan.profile["speed_mps"][0] == 0.0
    assert plan.time_s == pytest.approx(2000.0 / (25.0 / 3.6), rel=1e-6)


def test_a_joined_plan_that_fails_its_check_is_not_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    """A failing check of the joined plan reaches the caller (after the engine's repairs), never a plan."""
    from optivelo.engines import launch

    def failing(plan: ov.Plan, *tolerances: float, **given: Any) -> dict[str, float]:
        raise VerificationError("the joined plan disagrees (forced by the test)")

    monkeypatch.setattr(launch, "verify_plan", failing)
    with pytest.raises(VerificationError, match="forced by the test"):
        ov.solve(_short_standing_problem(), "collocation")


def _short_climb_from_standing() -> ov.Problem:
    """Issue 13's rider (83 kg, CP 410 W, W' 22 kJ, CdA 0.19 m^2) from standing up 1 km at 5 %, the fastest ride."""
    rider = ov.Rider(83.0, 1300.0, critical_power_w=410.0, w_prime_j=22_000.0, brake_deceleration_mps2=3.0)
    x = np.linspace(0.0, 1000.0, 101)
    course = ov.Course.from_samples(x, 0.05 * x, resolution_m=10.0)
    resistance = ov.Resistance.constant(0.5 * 1.225 * 0.19, 0.004 * 83.0 * 9.81)
    return ov.Problem(course, rider, resistance, ov.Boundary(0.0, 6.0), ov.Objective.min_time(free_end_speed=True))


def test_a_critical_power_rider_from_standing_is_re_simulated_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13's rider up 1 km at 5 % from standing: one re-simulation checks the joined ride and its W'.

    The engine's plan of the rest of the course was re-simulated for its balance of W'
    before the joined plan was re-simulated again for the rest of its check.
    """
    from optivelo.engines import launch
    from optivelo.engines.collocation import solve as collocation_solve

    rides: list[float] = []
    real_ride = launch.verification_ride

    def counting(plan: ov.Plan) -> Any:
        rides.append(float(plan.profile["speed_mps"][0]))
        return real_ride(plan)

    def own_check(plan: ov.Plan) -> dict[str, float]:
        raise AssertionError("the engine's own plan should not be checked apart from the joined one")

    monkeypatch.setattr(launch, "verification_ride", counting)
    monkeypatch.setattr(collocation_solve, "_verify", own_check)
    problem = _short_climb_from_standing()
    plan = ov.solve(problem, "collocation")
    assert rides == [0.0]  # once, and from standing
    assert plan.verification["w_prime_balance_min_j"] >= -1e-4 * 22_000.0
    assert plan.verification["w_prime_balance_min_j"] < 1.0  # the climb spends W' (the check sees the balance)


def test_a_joined_plan_whose_balance_of_w_prime_fails_is_not_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    """The joined check's balance of W' is a check: its failure reaches the caller, never a plan."""
    from optivelo.engines import launch

    def failing(plan: ov.Plan, ride: Any, w_prime_rtol: float) -> dict[str, float]:
        raise VerificationError("the balance of W' falls below 0 (forced by the test)")

    monkeypatch.setattr(launch, "check_w_prime_balance", failing)
    problem = _short_climb_from_standing()
    with pytest.raises(VerificationError, match="forced by the test"):
        ov.solve(problem, "collocation")


@pytest.mark.parametrize("slope", [0.0, 0.06, -0.04])
def test_the_compiled_launch_to_the_floor_is_the_python_launch(slope: float) -> None:
    """``standing_launch`` of a rider without W' (compiled, within the first cell) against the Python launch in time.

    The Python launch (:func:`~optivelo.ride.simulate.integrate_state` from 0 m/s, in time, then in distance) is
    what it replaced: the point and the state where the speed reaches the floor agree to within its tolerances.
    """
    from optivelo.engines.launch import standing_launch
    from optivelo.ride.fixed_laws import prepared_course
    from optivelo.ride.simulate import STALL_SPEED_MPS, integrate_state

    x = np.linspace(0.0, 2000.0, 201)
    course = ov.Course.from_samples(x, slope * x + 3.0 * np.sin(x / 150.0), resolution_m=10.0)
    problem = paper_problem(course=course, boundary=ov.Boundary(0.0, 8.0, 2.0),
                            objective=ov.Objective.min_energy(400.0, free_end_speed=True))  # fmt: skip
    stop_m, state, rest = standing_launch(problem)
    assert prepared_course(problem).launch(2.0) == (stop_m, pytest.approx(state, rel=0.0))  # the compiled one ran
    solution, python_stop_m, reason, _, _ = integrate_state(
        problem, 0.0, 2000.0, np.zeros(5), lambda x, v: problem.rider.max_power_at(v), floor_mps=STALL_SPEED_MPS,
        cap_mps=2.0,
    )  # fmt: skip
    assert reason == "cap"
    assert stop_m == pytest.approx(python_stop_m, rel=1e-8)
    assert state == pytest.approx(np.asarray(solution(python_stop_m)), rel=1e-8, abs=1e-8)
    assert state[0] == pytest.approx(2.0, rel=1e-12)
    assert rest.course.start_m == stop_m
    assert rest.objective.target == pytest.approx(400.0 - state[1], rel=1e-12)
