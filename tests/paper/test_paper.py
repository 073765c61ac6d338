"""The paper's claims and analytic results, as tests of the exact engine (Maroński 1994)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, simpson
from scipy.optimize import brentq

import optivelo as ov
from tests.helpers import (
    PAPER_DRAG_KG_PER_M,
    PAPER_END_MPS,
    PAPER_MAX_POWER_W,
    PAPER_ROLLING_N,
    PAPER_START_MPS,
    paper_problem,
)

G = 9.81
MASS_KG = 750.0 / G


def cruise_phase_mask(plan: ov.Plan, margin_m: float = 0.0) -> np.ndarray:
    (cruise,) = plan.phase("cruise")
    x = plan.profile["distance_m"]
    return (x >= cruise.start_m + margin_m) & (x <= cruise.end_m - margin_m)


# -- corollary 2: constant wind and d give a constant cruise speed, whatever h, m and F ----------------


@pytest.mark.parametrize(
    ("hill_height_m", "mass_kg", "rolling_n", "along_mps"),
    [
        (400.0, MASS_KG, 5.0, 0.0),
        (0.0, MASS_KG, 5.0, 0.0),
        (200.0, 60.0, 2.0, 0.0),
        (200.0, 100.0, 10.0, 2.0),
        (300.0, 80.0, 4.0, -1.5),
    ],
)
def test_corollary_2_cruise_speed_constant_whatever_profile_mass_and_rolling(
    hill_height_m: float, mass_kg: float, rolling_n: float, along_mps: float
) -> None:
    plan = ov.solve(paper_problem(
        course=ov.maronski1994_fig2(hill_height_m=hill_height_m),
        rider=ov.Rider(mass_kg, PAPER_MAX_POWER_W),
        resistance=ov.Resistance.constant(PAPER_DRAG_KG_PER_M, rolling_n),
        wind=ov.Wind.along(along_mps),
    ))
    speed = plan.profile["speed_mps"][cruise_phase_mask(plan)]
    assert speed.max() - speed.min() <= 1e-9 * speed.mean()
    # ... while the power on the cruise follows the slope
    power = plan.profile["power_w"][cruise_phase_mask(plan)]
    if hill_height_m > 0.0:
        assert power.max() - power.min() > 100.0


def test_corollary_2_cruise_speed_same_for_different_profiles_with_the_same_multiplier() -> None:
    plans = [ov.solve(paper_problem(course=ov.maronski1994_fig2(hill_height_m=h))) for h in (0.0, 400.0)]
    # the multipliers differ a little (the end arcs differ); the cruise condition (19) holds in both
    for plan in plans:
        v = plan.profile["speed_mps"][cruise_phase_mask(plan)]
        assert_allclose(2.0 * PAPER_DRAG_KG_PER_M * v**3, plan.lagrange_multiplier, rtol=1e-10)


def test_varying_wind_cruise_follows_eq_19_point_by_point() -> None:
    def tail(x: np.ndarray) -> np.ndarray:
        return 3.0 * np.sin(2.0 * np.pi * x / 10_000.0)

    plan = ov.solve(paper_problem(
        course=ov.maronski1994_fig2(hill_height_m=200.0), wind=ov.Wind.along(ov.Field.from_function(tail))
    ))
    inside = cruise_phase_mask(plan)
    x = plan.profile["distance_m"][inside]
    v = plan.profile["speed_mps"][inside]
    assert v.max() - v.min() > 1.0  # the cruise speed is not constant here
    assert_allclose(2.0 * PAPER_DRAG_KG_PER_M * v**2 * (v - tail(x)), plan.lagrange_multiplier, rtol=1e-9)
    assert_allclose(plan.profile["wind_tail_mps"][inside], tail(x), atol=1e-12)


def test_varying_drag_coefficient_cruise_follows_eq_19() -> None:
    def d(x: np.ndarray) -> np.ndarray:
        return PAPER_DRAG_KG_PER_M * (1.0 + 0.2 * (x > 20_000.0) * np.sin(np.pi * (x - 20_000.0) / 20_000.0) ** 2)

    resistance = ov.Resistance(ov.Field.from_function(d), ov.Field.constant(PAPER_ROLLING_N))
    plan = ov.solve(paper_problem(resistance=resistance))
    inside = cruise_phase_mask(plan)
    x, v = plan.profile["distance_m"][inside], plan.profile["speed_mps"][inside]
    assert_allclose(2.0 * d(x) * v**3, plan.lagrange_multiplier, rtol=1e-9)
    assert v[x < 19_000.0].min() > v[(x > 29_000.0) & (x < 31_000.0)].max()  # slower where d is larger


# -- corollary 1: Problems 1 and 2 have the same solution for matching data ------------------------------


def test_corollary_1_problem_2_returns_problem_1(fig3_plan: ov.Plan) -> None:
    second = ov.solve(paper_problem(objective=ov.Objective.min_time(fig3_plan.energy_j)))
    assert second.time_s == pytest.approx(fig3_plan.time_s, rel=1e-9)
    assert second.lagrange_multiplier == pytest.approx(1.0 / fig3_plan.lagrange_multiplier, rel=1e-8)
    assert [p.kind for p in second.phases] == [p.kind for p in fig3_plan.phases]
    for a, b in zip(second.phases, fig3_plan.phases, strict=True):
        assert a.start_m == pytest.approx(b.start_m, abs=1e-4)
        assert a.end_m == pytest.approx(b.end_m, abs=1e-4)
    speed = np.interp(fig3_plan.profile["distance_m"], second.profile["distance_m"], second.profile["speed_mps"])
    assert_allclose(speed, fig3_plan.profile["speed_mps"], atol=1e-6)


# -- analytic: flat course, constant wind: the whole solution by quadrature ------------------------------


def drag(v: float, wind: float) -> float:
    return PAPER_DRAG_KG_PER_M * abs(v - wind) * (v - wind)


def full_power_arc(v0: float, v1: float, wind: float) -> tuple[float, float]:
    """Distance [m] and time [s] to go from v0 to v1 at full power on the flat: m v dv/dx = N/v - R."""

    def excess(v: float) -> float:
        return PAPER_MAX_POWER_W - v * (drag(v, wind) + PAPER_ROLLING_N)

    distance = quad(lambda v: MASS_KG * v**2 / excess(v), v0, v1, epsabs=0, epsrel=1e-13, limit=200)[0]
    time = quad(lambda v: MASS_KG * v / excess(v), v0, v1, epsabs=0, epsrel=1e-13, limit=200)[0]
    return distance, time


@pytest.mark.parametrize("wind", [0.0, -3.0, 2.0])
def test_flat_course_matches_quadrature_solution(wind: float) -> None:
    length, target, end_speed = 20_000.0, 1800.0, 13.0
    plan = ov.solve(paper_problem(
        course=ov.maronski1994_fig2(length_m=length, hill_height_m=0.0),
        objective=ov.Objective.min_energy(target),
        wind=ov.Wind.along(wind),
        boundary=ov.Boundary(PAPER_START_MPS, end_speed),
    ))

    def time_for(cruise: float) -> float:
        start, start_time = full_power_arc(PAPER_START_MPS, cruise, wind)
        finish, finish_time = full_power_arc(cruise, end_speed, wind)
        return start_time + (length - start - finish) / cruise + finish_time

    cruise = brentq(lambda v: time_for(v) - target, 8.0, 14.0, xtol=1e-14)
    start, _ = full_power_arc(PAPER_START_MPS, cruise, wind)
    finish, _ = full_power_arc(cruise, end_speed, wind)
    speeds = plan.profile["speed_mps"][cruise_phase_mask(plan)]
    assert_allclose(speeds, cruise, rtol=1e-9)
    assert plan.phases[0].end_m == pytest.approx(start, abs=1e-5)
    assert plan.phases[-1].start_m == pytest.approx(length - finish, abs=1e-5)
    assert plan.lagrange_multiplier == pytest.approx(2.0 * PAPER_DRAG_KG_PER_M * cruise**2 * (cruise - wind), rel=1e-9)

    # energy: the work against drag and rolling plus the kinetic energy gained, the arcs by quadrature
    def arc_work(v0: float, v1: float) -> float:
        return quad(
            lambda v: (
                MASS_KG
                * v**2
                * (drag(v, wind) + PAPER_ROLLING_N)
                / (PAPER_MAX_POWER_W - v * (drag(v, wind) + PAPER_ROLLING_N))
            ),
            v0,
            v1,
            epsabs=0,
            epsrel=1e-13,
        )[0]

    energy = (
        arc_work(PAPER_START_MPS, cruise)
        + arc_work(cruise, end_speed)
        + (length - start - finish) * (drag(cruise, wind) + PAPER_ROLLING_N)
        + 0.5 * MASS_KG * (end_speed**2 - PAPER_START_MPS**2)
    )
    assert plan.energy_j == pytest.approx(energy, rel=1e-9)


def test_rowing_case_constant_cruise_speed() -> None:
    """Discussion: h = F = V_w = 0 (Sanderson and Martindale's rower) gives a constant cruise speed."""
    resistance = ov.Resistance.constant(PAPER_DRAG_KG_PER_M, 0.0)
    plan = ov.solve(paper_problem(
        course=ov.maronski1994_fig2(length_m=2000.0, hill_height_m=0.0),
        resistance=resistance,
        objective=ov.Objective.min_energy(400.0),
        boundary=ov.Boundary(PAPER_START_MPS, 4.0),
    ))
    speed = plan.profile["speed_mps"][cruise_phase_mask(plan)]
    assert speed.max() - speed.min() <= 1e-10 * speed.mean()
    assert [p.kind for p in plan.phases] == ["max-power", "cruise", "coast"]
    assert plan.lagrange_multiplier == pytest.approx(2.0 * PAPER_DRAG_KG_PER_M * speed.mean() ** 3, rel=1e-10)


# -- energy balance (eq. 12) ---------------------------------------------------------------------------


def test_energy_balance(fig3_plan: ov.Plan) -> None:
    """E = integral of (D + F + m g h') dx + m (v_B^2 - v_A^2) / 2, from the profile alone."""
    x = fig3_plan.profile["distance_m"]
    v = fig3_plan.profile["speed_mps"]
    h = 200.0 * (np.cos(2.0 * np.pi * x / 40_000.0) - 1.0)
    resistance = PAPER_DRAG_KG_PER_M * v**2 + PAPER_ROLLING_N
    pieces = [(x >= p.start_m) & (x <= p.end_m) for p in fig3_plan.phases]  # the speed has kinks between
    energy = (
        sum(simpson(resistance[inside], x=x[inside]) for inside in pieces)
        + 750.0 * (h[-1] - h[0])
        + 0.5 * MASS_KG * (PAPER_END_MPS**2 - PAPER_START_MPS**2)
    )
    assert fig3_plan.energy_j == pytest.approx(energy, rel=1e-7)
    split = (
        fig3_plan.profile["drag_work_j"]
        + fig3_plan.profile["rolling_work_j"]
        + fig3_plan.profile["potential_energy_j"]
        + fig3_plan.profile["kinetic_energy_j"]
    )
    assert_allclose(split, fig3_plan.profile["energy_j"], rtol=1e-9, atol=1e-3)


def test_power_is_eta_times_max_power_and_eta_in_unit_interval(fig3_plan: ov.Plan) -> None:
    eta = fig3_plan.profile["power_setting"]
    assert eta.min() >= 0.0
    assert eta.max() <= 1.0
    assert_allclose(fig3_plan.profile["power_w"], eta * PAPER_MAX_POWER_W, rtol=1e-12)


# -- optimality: admissible perturbations that keep the time cost more energy ------------------------


def ride_energy(x: np.ndarray, v: np.ndarray) -> float | None:
    """Energy of a speed profile on the Fig. 2 route, or None if it needs eta outside [0, 1]."""
    slope = -200.0 * (2.0 * np.pi / 40_000.0) * np.sin(2.0 * np.pi * x / 40_000.0)
    force = PAPER_DRAG_KG_PER_M * v**2 + PAPER_ROLLING_N + 750.0 * slope + MASS_KG * v * np.gradient(v, x)
    power = force * v
    if power.min() < 0.0 or power.max() > PAPER_MAX_POWER_W:
        return None
    return float(np.trapezoid(force, x))


def bump(x: np.ndarray, centre: float, width: float) -> np.ndarray:
    return np.where(np.abs(x - centre) < width, np.cos(np.pi * (x - centre) / (2.0 * width)) ** 2, 0.0)


@pytest.mark.parametrize(
    ("first", "second", "width", "size"),
    [
        (5_000.0, 15_000.0, 2_000.0, 0.3),
        (10_000.0, 30_000.0, 4_000.0, -0.5),
        (20_000.0, 21_000.0, 300.0, 0.2),
        (1_000.0, 39_000.0, 500.0, -0.2),
        (8_000.0, 12_000.0, 1_000.0, 1.0),
    ],
)
def test_time_preserving_perturbations_cost_more_energy(
    fig3_plan: ov.Plan, first: float, second: float, width: float, size: float
) -> None:
    x = np.linspace(400.0, 39_500.0, 40_001)  # inside the cruise
    v = np.interp(x, fig3_plan.profile["distance_m"], fig3_plan.profile["speed_mps"])
    time = np.trapezoid(1.0 / v, x)

    def perturbed(balance: float) -> np.ndarray:
        return v + size * bump(x, first, width) - balance * bump(x, second, width)

    balance = brentq(lambda b: np.trapezoid(1.0 / perturbed(b), x) - time, -5.0, 5.0, xtol=1e-14)
    optimal = ride_energy(x, v)
    other = ride_energy(x, perturbed(balance))
    assert optimal is not None
    assert other is not None  # the perturbation is admissible
    assert other > optimal + 1.0


# -- the admissible domain ----------------------------------------------------------------------------


def test_optimal_path_lies_in_the_admissible_domain(fig3_plan: ov.Plan) -> None:
    domain = ov.admissible_domain(fig3_plan.problem)
    x = domain.distance_m
    v = np.interp(x, fig3_plan.profile["distance_m"], fig3_plan.profile["speed_mps"])
    assert np.all(v <= domain.upper_mps * (1 + 1e-9))
    assert np.all(v >= domain.lower_mps * (1 - 1e-9))
    assert np.all(domain.lower_mps >= 5.0 / 3.6 - 1e-12)
    assert domain.fastest_time_s() < fig3_plan.time_s


def test_fastest_time_on_the_flat_by_quadrature() -> None:
    """Full power from A until the coast into B: both arcs by quadrature on a flat course in still air."""
    length = 600.0
    end_speed = 10.0
    problem = paper_problem(
        course=ov.maronski1994_fig2(length_m=length, hill_height_m=0.0),
        boundary=ov.Boundary(PAPER_START_MPS, end_speed),
    )
    fastest = ov.admissible_domain(problem).fastest_time_s()

    def coast(v0: float, v1: float) -> tuple[float, float]:
        resist = lambda v: drag(v, 0.0) + PAPER_ROLLING_N  # noqa: E731
        return (
            quad(lambda v: MASS_KG * v / resist(v), v1, v0, epsrel=1e-13)[0],
            quad(lambda v: MASS_KG / resist(v), v1, v0, epsrel=1e-13)[0],
        )

    def gap(top: float) -> float:
        return full_power_arc(PAPER_START_MPS, top, 0.0)[0] + coast(top, end_speed)[0] - length

    terminal = brentq(lambda v: PAPER_MAX_POWER_W - v * (drag(v, 0.0) + PAPER_ROLLING_N), 10.0, 30.0)
    top = brentq(gap, end_speed + 1e-6, terminal - 1e-3, xtol=1e-13)
    expected = full_power_arc(PAPER_START_MPS, top, 0.0)[1] + coast(top, end_speed)[1]
    assert fastest == pytest.approx(expected, rel=1e-8)


# -- simulation ----------------------------------------------------------------------------------------


def test_simulation_holds_the_terminal_speed_on_the_flat() -> None:
    problem = paper_problem(course=ov.maronski1994_fig2(length_m=5_000.0, hill_height_m=0.0))
    terminal = brentq(lambda v: PAPER_MAX_POWER_W - v * (drag(v, 0.0) + PAPER_ROLLING_N), 10.0, 30.0, xtol=1e-14)
    program = ov.PowerProgram.from_samples([0.0, 5_000.0], [1.0, 1.0])
    ride = ov.simulate(problem, program, start_speed_mps=terminal)
    assert_allclose(ride.speed_mps, terminal, rtol=1e-9)
    assert ride.time_s[-1] == pytest.approx(5_000.0 / terminal, rel=1e-9)
    assert ride.energy_j[-1] == pytest.approx(PAPER_MAX_POWER_W * 5_000.0 / terminal, rel=1e-9)


def test_simulation_reports_a_stall_on_a_climb_without_power() -> None:
    problem = paper_problem(course=ov.maronski1994_fig2(length_m=5_000.0, hill_height_m=-200.0))
    ride = ov.simulate(problem, ov.PowerProgram.from_samples([0.0, 5_000.0], [0.0, 0.0]), start_speed_mps=5.0)
    assert ride.stalled_at_m is not None
    assert 0.0 < ride.stalled_at_m < 5_000.0


def test_tampered_plan_fails_verification(fig3_plan: ov.Plan) -> None:
    from dataclasses import replace

    from optivelo.ride.verify import verify_plan

    with pytest.raises(ov.VerificationError, match="energy"):
        verify_plan(replace(fig3_plan, energy_j=fig3_plan.energy_j * 1.001))
    faster = dict(fig3_plan.profile, speed_mps=fig3_plan.profile["speed_mps"] * 1.01)
    with pytest.raises(ov.VerificationError, match="speed"):
        verify_plan(replace(fig3_plan, profile=faster))


# -- errors -------------------------------------------------------------------------------------------


def test_time_shorter_than_fastest_possible_names_the_limit() -> None:
    problem = paper_problem(objective=ov.Objective.min_energy(1800.0))
    fastest = ov.admissible_domain(problem).fastest_time_s()
    with pytest.raises(ov.InfeasibleError, match="shorter than the fastest possible") as caught:
        ov.solve(problem)
    assert caught.value.limit == pytest.approx(fastest)
    assert "objective.time_s" in str(caught.value)


def test_time_too_long_for_the_floor() -> None:
    with pytest.raises(ov.InfeasibleError, match="longer than the slowest admissible"):
        ov.solve(paper_problem(objective=ov.Objective.min_energy(10 * 3600.0)))


def test_energy_too_small() -> None:
    with pytest.raises(ov.InfeasibleError, match="less than the least energy") as caught:
        ov.solve(paper_problem(objective=ov.Objective.min_time(1e4)))
    assert caught.value.limit is not None
    assert caught.value.limit > 1e4


def test_unreachable_end_speed() -> None:
    problem = paper_problem(boundary=ov.Boundary(PAPER_START_MPS, 25.0))
    with pytest.raises(ov.InfeasibleError, match="end_speed_mps"):
        ov.admissible_domain(problem).fastest_time_s()


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: ov.Boundary(-1.0, 10.0), "boundary.start_speed_mps"),
        (lambda: ov.Boundary(5.0, 0.0), "boundary.end_speed_mps"),
        (lambda: ov.Boundary(5.0, 10.0, min_speed_mps=6.0), "boundary.min_speed_mps"),
        (lambda: ov.Objective("min-energy"), "objective.time_s"),
        (lambda: ov.Objective("min-time", energy_j=-5.0), "objective.energy_j"),
        (lambda: ov.Objective("fastest", time_s=5.0), "objective.kind"),
        (lambda: ov.Rider(-70.0, 300.0), "rider.mass_kg"),
        (lambda: ov.Rider(70.0, 0.0), "rider.max_power_w"),
        (lambda: ov.Resistance.constant(0.0, 5.0), "resistance.drag_coefficient_kg_per_m"),
        (lambda: ov.Resistance.constant(0.2, -1.0), "resistance.rolling_force_n"),
        (lambda: ov.Wind.vector(-2.0, 90.0), "wind.speed_mps"),
        (lambda: ov.solve(paper_problem(), "magic"), "method"),
    ],
)
def test_bad_input_names_the_field(build: object, field: str) -> None:
    with pytest.raises(ov.InputError) as caught:
        build()  # type: ignore[operator]
    assert caught.value.field == field
    assert str(caught.value).startswith(field)
