"""The proofs of infeasibility (``optivelo.engines.bounds``): the full-power ride from A, from standing too,
and the least energy any ride needs (Problem 2), checked against closed forms and simulated rides."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

import optivelo as ov
from optivelo.engines.bounds import PROOF_MARGIN, check_proved_infeasible, full_power_sweep, least_energy_j
from optivelo.engines.fastest import full_power_time_s
from optivelo.errors import InfeasibleError
from optivelo.model.problem import Problem
from optivelo.ride.fixed_laws import FULL_POWER, ride_fixed_law
from optivelo.ride.simulate import PowerProgram, ProgramSegment, integrate_state, simulate
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, PAPER_WEIGHT_N, paper_problem

MASS_KG = PAPER_WEIGHT_N / 9.81
START_MPS, END_MPS = 5.0 / 3.6, 18.0 / 3.6


def problem_on(distance_m: list[float], elevation_m: list[float], energy_j: float = 1e6,
               end_mps: float = END_MPS) -> ov.Problem:  # fmt: skip
    course = ov.Course.from_samples(np.array(distance_m), np.array(elevation_m), resolution_m=10.0)
    return ov.Problem(course, ov.Rider.from_weight(PAPER_WEIGHT_N, 906.0),
                      ov.Resistance.constant(PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N), ov.Boundary(START_MPS, end_mps),
                      ov.Objective.min_time(energy_j))  # fmt: skip


def valley(energy_j: float = 1e6, end_mps: float = END_MPS) -> ov.Problem:
    """3 km down 150 m, then 3 km up 250 m: what the descent gives must be carried as speed to the climb."""
    return problem_on([0.0, 3000.0, 6000.0], [0.0, -150.0, 100.0], energy_j, end_mps)


def least(problem: ov.Problem) -> float:
    bound = least_energy_j(problem, full_power_sweep(problem))
    assert bound is not None
    return bound


def test_on_the_flat_the_bound_is_the_work_at_the_floor_plus_the_kinetic_energy() -> None:
    problem = problem_on([0.0, 10_000.0], [0.0, 0.0])
    floor = problem.boundary.floor_mps
    kinetic = 0.5 * MASS_KG * (END_MPS**2 - START_MPS**2)
    expected = (PAPER_DRAG_KG_PER_M * floor**2 + PAPER_ROLLING_N) * 10_000.0 + kinetic
    assert least(problem) == pytest.approx(expected, rel=1e-12)


def test_with_a_free_finish_the_bound_arrives_at_the_floor_not_at_the_boundary_s_placeholder() -> None:
    """A free finish ignores ``boundary.end_speed_mps`` (``optivelo plan`` puts the average speed there).

    With its kinetic energy in the bound, Problem 2 for 5 kJ on a flat kilometre from 5 m/s,
    end speed 20 m/s left free, was refused as needing 18.5 kJ; the exact engine plans it.
    """
    course = ov.Course.from_samples(np.array([0.0, 1000.0]), np.array([0.0, 0.0]), resolution_m=10.0)
    problem = ov.Problem(course, ov.Rider(80.0, 900.0), ov.Resistance.constant(0.18, 3.14), ov.Boundary(5.0, 20.0),
                         ov.Objective.min_time(5000.0, free_end_speed=True))  # fmt: skip
    floor = problem.boundary.floor_mps
    expected = (0.18 * floor**2 + 3.14) * 1000.0 + 0.5 * 80.0 * (floor**2 - 5.0**2)
    assert least(problem) == pytest.approx(expected, rel=1e-12)
    check_proved_infeasible(problem)  # no refusal
    plan = ov.solve(problem, "exact")
    assert plan.energy_j == pytest.approx(5000.0, rel=1e-6)


def test_in_a_valley_the_bound_counts_the_climb_the_descent_cannot_pay_for() -> None:
    """More than the balance from A to B: the bottom is left at most at the full-power speed."""
    problem = valley()
    floor = problem.boundary.floor_mps
    balance = ((PAPER_DRAG_KG_PER_M * floor**2 + PAPER_ROLLING_N) * 6000.0 + PAPER_WEIGHT_N * 100.0
               + 0.5 * MASS_KG * (END_MPS**2 - START_MPS**2))  # fmt: skip
    sweep = full_power_sweep(problem)
    bottom = float(np.interp(3000.0, sweep.distance_m, sweep.speed_mps))
    from_bottom = ((PAPER_DRAG_KG_PER_M * floor**2 + PAPER_ROLLING_N) * 3000.0 + PAPER_WEIGHT_N * 250.0
                   + 0.5 * MASS_KG * (END_MPS**2 - (bottom * (1.0 + PROOF_MARGIN)) ** 2))  # fmt: skip
    assert from_bottom > balance
    assert least(problem) >= from_bottom - 1.0


def two_valleys(energy_j: float = 1e6) -> ov.Problem:
    """Down 150 m and up 250 m, then down 150 m and up 250 m again, 3 km each."""
    return problem_on([0.0, 3000.0, 6000.0, 9000.0, 12_000.0], [0.0, -150.0, 100.0, -50.0, 200.0], energy_j)


def from_bottom_to_top(problem: ov.Problem, bottom_m: float, top_m: float, arriving_mps: float) -> float:
    """The balance of one climb: at the floor, leaving the bottom at the full-power speed, arriving at the top."""
    floor = problem.boundary.floor_mps
    sweep = full_power_sweep(problem)
    bottom = float(np.interp(bottom_m, sweep.distance_m, sweep.speed_mps)) * (1.0 + PROOF_MARGIN)
    return ((PAPER_DRAG_KG_PER_M * floor**2 + PAPER_ROLLING_N) * (top_m - bottom_m) + PAPER_WEIGHT_N * 250.0
            + 0.5 * MASS_KG * (arriving_mps**2 - bottom**2))  # fmt: skip


def test_over_two_valleys_the_bound_counts_both_climbs() -> None:
    """Each climb needs what the descent before it cannot carry into it; the pieces add, as the work never falls."""
    problem = two_valleys()
    first = from_bottom_to_top(problem, 3000.0, 6000.0, problem.boundary.floor_mps)
    second = from_bottom_to_top(problem, 9000.0, 12_000.0, END_MPS)
    assert min(first, second) > 0.0
    assert least(problem) >= first + second - 1.0


def test_an_energy_only_the_climbs_together_rule_out_is_proved_infeasible() -> None:
    """Between the larger climb alone and both together: no ride spends so little."""
    problem = two_valleys()
    first = from_bottom_to_top(problem, 3000.0, 6000.0, problem.boundary.floor_mps)
    second = from_bottom_to_top(problem, 9000.0, 12_000.0, END_MPS)
    target = max(first, second) + 0.5 * min(first, second)
    with pytest.raises(InfeasibleError, match="less than the least energy") as refused:
        check_proved_infeasible(two_valleys(target))
    assert refused.value.limit is not None
    assert refused.value.limit >= first + second - 1.0


@pytest.mark.parametrize("setting", [0.25, 0.5, 1.0])
@pytest.mark.parametrize("course", [valley, two_valleys], ids=["valley", "two-valleys"])
def test_no_simulated_ride_spends_less_than_the_bound(setting: float, course: Callable[[], ov.Problem]) -> None:
    """Constant power settings through the valleys (eq. 8 by the reference integrator), each with its own v_B."""
    problem = course()
    course = problem.course
    program = PowerProgram((ProgramSegment(course.start_m, course.end_m, course.distance_m[[0, -1]],
                                           np.full(2, setting)),))  # fmt: skip
    ride = simulate(problem, program)
    assert ride.stalled_at_m is None
    arrived = dataclasses.replace(problem, boundary=ov.Boundary(START_MPS, float(ride.speed_mps[-1])))
    assert float(ride.energy_j[-1]) >= least(arrived)


@pytest.mark.parametrize("method", ["exact", "collocation", "auto"])
def test_an_energy_below_the_bound_is_proved_infeasible_by_every_method(method: str) -> None:
    problem = valley()
    bound = least(problem)
    short = dataclasses.replace(problem, objective=ov.Objective.min_time(0.9 * bound))
    with pytest.raises(ov.InfeasibleError, match="less than the least energy any ride of this course needs") as raised:
        ov.solve(short, method)
    assert raised.value.limit == pytest.approx(bound, rel=1e-12)
    assert f"{bound:.1f} J" in str(raised.value)


def test_an_energy_just_above_a_plans_energy_gives_a_plan(fig3_plan: ov.Plan) -> None:
    """Corollary 1: the least time for the energy of the 1 h plan is 1 h; a little more energy, a little faster."""
    problem = dataclasses.replace(fig3_plan.problem, objective=ov.Objective.min_time(fig3_plan.energy_j * (1 + 1e-4)))
    assert least(problem) < fig3_plan.energy_j
    plan = ov.solve(problem, "auto")
    assert plan.energy_j == pytest.approx(fig3_plan.energy_j * (1 + 1e-4), rel=1e-6)
    assert 3500.0 < plan.time_s < 3600.0


def rolling(start_mps: float, time_s: float) -> Problem:
    """1.5 km of rolling hills (grades to 5 %) at 10 m, the paper's rider, for a time [s]."""
    x = np.linspace(0.0, 1_500.0, 151)
    course = ov.Course.from_samples(x, 6.0 * np.sin(2.0 * np.pi * x / 750.0))
    return paper_problem(
        course=course,
        boundary=ov.Boundary(start_mps, 8.0),
        objective=ov.Objective.min_energy(time_s, free_end_speed=True),
    )


@pytest.mark.parametrize("start_mps", [0.0, 5.0 / 3.6], ids=["standing", "flying"])
def test_a_time_below_the_full_power_ride_is_proved_infeasible(start_mps: float) -> None:
    fastest = full_power_time_s(rolling(start_mps, 1000.0))
    # the bound against scipy's DOP853 on the same ride (at 1e-13)
    problem = rolling(start_mps, 1000.0)
    x = problem.course.distance_m
    _, _, _, _, states = integrate_state(
        problem, 0.0, float(x[-1]), [start_mps, 0.0, 0.0, 0.0, 0.0], lambda s, v: problem.rider.max_power_at(v),
        t_eval=x[-1:], rtol=1e-13,
    )  # fmt: skip
    assert fastest == pytest.approx(float(states[1, -1]), rel=1e-9)
    with pytest.raises(InfeasibleError, match="shorter than the fastest possible ride") as refused:
        check_proved_infeasible(rolling(start_mps, fastest * (1.0 - 2.0 * PROOF_MARGIN)))
    assert refused.value.limit == pytest.approx(fastest, rel=1e-12)
    check_proved_infeasible(rolling(start_mps, fastest * (1.0 - 0.5 * PROOF_MARGIN)))  # within the margin


@pytest.mark.parametrize("power_w", [1.0, 10.0])
def test_a_constant_power_too_low_to_start_up_a_climb_stops_the_sweep(power_w: float) -> None:
    """From standing up 10 %: at 1 W or 10 W the speed reaches 0 within the first steps (a ZeroDivisionError in
    the time's quadrature before; the mesh study's constant-power bisection met it on korita part 1)."""
    course = ov.Course.from_samples(np.array([0.0, 1000.0]), np.array([0.0, 100.0]), resolution_m=10.0)
    problem = ov.Problem(course, ov.Rider(80.0, 900.0), ov.Resistance.constant(0.18, 3.14), ov.Boundary(0.0, 5.0),
                         ov.Objective.min_energy(300.0))  # fmt: skip
    sweep = full_power_sweep(problem, power_w=power_w)
    assert sweep.time_s == np.inf
    assert sweep.stopped_at_m is not None
    assert sweep.stopped_at_m < 1.0


def test_the_sweep_from_standing_rises_through_the_floor() -> None:
    problem = rolling(0.0, 1000.0)
    assert problem.boundary.floor_mps > 1.0
    sweep = full_power_sweep(problem)
    assert sweep.stopped_at_m is None
    assert sweep.time_s == pytest.approx(full_power_time_s(problem), rel=PROOF_MARGIN)  # a guess's accuracy
    assert sweep.distance_m.size == sweep.speed_mps.size


def test_a_wall_full_power_cannot_climb_is_proved_infeasible_where_it_stalls() -> None:
    x = np.linspace(0.0, 2_000.0, 201)
    wall = np.where(x > 1_000.0, 0.5 * (x - 1_000.0), 0.0)  # 50 %: 906 W holds 2.4 m/s against 375 N
    problem = paper_problem(course=ov.Course.from_samples(x, wall), boundary=ov.Boundary(0.0, 3.0, 3.0))
    with pytest.raises(InfeasibleError, match="falls to the floor") as refused:
        check_proved_infeasible(problem)
    stop = ride_fixed_law(problem, FULL_POWER, floor_mps=3.0 * (1.0 - 1e-9)).stop_m
    assert refused.value.limit == stop
    assert 1_000.0 < stop < 1_100.0


def test_a_finishing_speed_full_power_cannot_reach_is_proved_infeasible() -> None:
    problem = rolling(5.0 / 3.6, 1000.0)
    reached = float(ride_fixed_law(problem, FULL_POWER).states[0, -1])
    faster = dataclasses.replace(
        problem,
        boundary=ov.Boundary(5.0 / 3.6, reached * (1.0 + 2.0 * PROOF_MARGIN)),
        objective=ov.Objective.min_energy(1000.0),
    )
    with pytest.raises(InfeasibleError, match="cannot be reached") as refused:
        check_proved_infeasible(faster)
    assert refused.value.limit == pytest.approx(reached, rel=1e-12)


def test_an_energy_below_the_climbs_of_the_bundled_fit_ride_is_proved_at_once() -> None:
    """57.6 km, some 1,230 m of climbing: 900 kJ is below what its climbs need (IPOPT had searched for minutes).

    The bound lies below every climb's whole work plus the rolling resistance at standstill.
    """
    from pathlib import Path

    from optivelo.io.courses import import_course
    from optivelo.scenario import planning

    fit = Path(ov.__file__).parent / "data" / "4078723797.fit"
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    problem = planning.build_problem(import_course(fit), rider, ov.Objective.min_time(900e3))
    elevation_m = problem.inputs(problem.course.distance_m).elevation_m
    climbed_j = 80.0 * problem.gravity_mps2 * float(np.sum(np.maximum(np.diff(elevation_m), 0.0)))
    with pytest.raises(InfeasibleError, match="less than the least energy") as refused:
        check_proved_infeasible(problem)
    assert refused.value.limit is not None
    assert 900e3 < refused.value.limit < climbed_j + 0.004 * 80.0 * problem.gravity_mps2 * 57_567.0
