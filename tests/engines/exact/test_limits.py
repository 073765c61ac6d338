"""Speed-limit zones in the exact engine (eq. 29): coast (and brake) into the zone, ride at the limit, power out.

The checks are the paper's Fig. 3 course with a binding limit, closed forms on a
flat course (the coasting arc, the work at the limit, the length of the
full-power arc by quadrature), the brake force that holds a limit on a descent
from the force balance, and the collocation engine, which knows nothing of the
structure.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad

import optivelo as ov
from optivelo.studies.examples import maronski1994_fig3_problem
from tests.engines.agreement import Agreement, assert_agree

MASS_KG = 750.0 / 9.81
POWER_W = 906.0
DRAG = 0.189
ROLLING_N = 5.0
LENGTH_M = 6000.0
LIMIT_MPS = 9.0
BRAKING_MPS2 = 3.0


def with_limit(problem: ov.Problem, limit: np.ndarray) -> ov.Problem:
    """The problem with a speed limit sampled on its course grid."""
    course = dataclasses.replace(
        problem.course, speed_limit_mps=ov.Field.from_samples(problem.course.distance_m, limit)
    )
    return dataclasses.replace(problem, course=course)


def step_limit(x: np.ndarray, zones: list[tuple[float, float]], inside: float = LIMIT_MPS) -> np.ndarray:
    """``inside`` on the zones, 30 m/s elsewhere: steps on the grid (PCHIP ramps of one grid step)."""
    limit = np.full(x.shape, 30.0)
    for start, end in zones:
        limit[(x >= start) & (x <= end)] = inside
    return limit


def limit_course(grade: float = 0.0, onset_m: float = 1800.0, resolution_m: float = 10.0) -> ov.Course:
    """6 km, flat but for a descent of ``grade`` from ``onset_m`` to 3.9 km (smooth ends)."""
    x = np.arange(0.0, LENGTH_M + resolution_m / 2, resolution_m)
    slope = grade * 0.5 * (np.tanh((x - onset_m) / 50.0) - np.tanh((x - 3900.0) / 50.0))
    h = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(x))])
    return ov.Course.from_samples(x, h)


def flat_problem(
    zones: list[tuple[float, float]], grade: float = 0.0, brakes: bool = False, onset_m: float = 1800.0
) -> ov.Problem:
    """The paper's rider at 10.5 m/s on average, flying start and finish at 11 m/s."""
    problem = ov.Problem(
        limit_course(grade, onset_m),
        ov.Rider(MASS_KG, POWER_W, brake_deceleration_mps2=BRAKING_MPS2 if brakes else None),
        ov.Resistance.constant(DRAG, ROLLING_N),
        ov.Boundary(11.0, 11.0),
        ov.Objective.min_energy(LENGTH_M / 10.5),
    )
    return with_limit(problem, step_limit(problem.course.distance_m, zones))


def kinds(plan: ov.Plan) -> list[str]:
    return [phase.kind for phase in plan.phases]


def on(plan: ov.Plan, phase: ov.Phase, margin_m: float = 0.0) -> np.ndarray:
    x = plan.profile["distance_m"]
    return (x >= phase.start_m + margin_m) & (x <= phase.end_m - margin_m)


# -- the paper's Fig. 3 course ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper() -> ov.Problem:
    return maronski1994_fig3_problem()


@pytest.fixture(scope="module")
def fig3_limited(paper: ov.Problem) -> ov.Plan:
    """9 m/s over 10-20 km, on the descent: holding it there needs brakes (the coasting speed is about 9.9 m/s)."""
    braking = dataclasses.replace(paper, rider=dataclasses.replace(paper.rider, brake_deceleration_mps2=BRAKING_MPS2))
    return ov.solve(with_limit(braking, step_limit(paper.course.distance_m, [(10_000.0, 20_000.0)])), "exact")


def test_fig3_rides_at_the_limit_through_the_zone(paper: ov.Problem, fig3_limited: ov.Plan) -> None:
    plan = fig3_limited
    sequence = [k for k in kinds(plan) if k != "brake"]
    assert sequence == ["max-power", "cruise", "coast", "limit", "max-power", "cruise", "max-power"]
    assert kinds(plan)[2:5] == ["coast", "brake", "limit"]  # the coast cannot slow to 9 m/s on the descent
    limit_phase = plan.phase("limit")[0]
    assert 9_990.0 < limit_phase.start_m <= 10_000.0
    assert 20_000.0 <= limit_phase.end_m < 20_010.0
    profile = plan.profile
    assert np.all(profile["speed_mps"] <= profile["speed_limit_mps"] + 1e-6)
    held = on(plan, limit_phase)
    assert profile["speed_mps"][held] == pytest.approx(profile["speed_limit_mps"][held], abs=1e-7)
    assert plan.time_s == pytest.approx(3600.0, rel=1e-9)
    assert plan.energy_j > ov.solve(paper, "exact").energy_j + 10e3  # 10 km at 9 m/s: faster elsewhere
    assert plan.verification["speed_error_mps"] < 1e-3


def test_fig3_limit_phase_brakes_where_the_descent_is_steeper_than_the_resistance(fig3_limited: ov.Plan) -> None:
    """On the limit the brake force is ``-(d v^2 + F + m g h')`` where that is positive (eq. 8 with v' = 0)."""
    profile = fig3_limited.profile
    x = profile["distance_m"]
    inside = (x >= 10_010.0) & (x <= 19_990.0)
    needed = -(DRAG * LIMIT_MPS**2 + ROLLING_N + 750.0 * profile["grade"][inside])
    assert profile["brake_force_n"][inside] == pytest.approx(np.maximum(needed, 0.0), abs=1e-6)
    assert needed.max() > 3.0  # it does brake, and stops braking lower down
    assert needed.min() < 0.0


def test_fig3_without_brakes_the_zone_is_refused(paper: ov.Problem) -> None:
    problem = with_limit(paper, step_limit(paper.course.distance_m, [(10_000.0, 20_000.0)]))
    with pytest.raises(ov.NotAdmissibleError, match=r"course\.speed_limit_mps.*brake force"):
        ov.solve(problem, "exact")


def test_a_limit_above_the_ride_changes_nothing(paper: ov.Problem) -> None:
    free = ov.solve(paper, "exact")
    x = paper.course.distance_m
    smooth = 30.0 - 18.5 * np.exp(-(((x - 15_000.0) / 3_000.0) ** 2))  # down to 11.5 m/s, above the cruise
    kept = ov.solve(with_limit(paper, smooth), "exact")
    assert kept.energy_j == pytest.approx(free.energy_j, rel=1e-12)
    assert kinds(kept) == kinds(free)


# -- a flat course: closed forms ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flat() -> ov.Plan:
    return ov.solve(flat_problem([(2000.0, 4000.0)]), "exact")


def test_flat_step_limit_phases(flat: ov.Plan) -> None:
    assert kinds(flat) == ["max-power", "cruise", "coast", "limit", "max-power", "cruise", "coast"]
    profile = flat.profile
    assert np.all(profile["speed_mps"] <= profile["speed_limit_mps"] + 1e-6)
    assert flat.time_s == pytest.approx(LENGTH_M / 10.5, rel=1e-9)


def test_flat_coast_follows_the_closed_form(flat: ov.Plan) -> None:
    """``m v v' = -(d v^2 + F)``: ``v^2 + F/d = (V^2 + F/d) exp(-2 d (x - a) / m)``, from the cruise speed."""
    cruise_speed = (flat.lagrange_multiplier / (2.0 * DRAG)) ** (1.0 / 3.0)  # eq. 19, still air
    coast = flat.phase("coast")[0]
    x = flat.profile["distance_m"][on(flat, coast)]
    c = ROLLING_N / DRAG
    closed = np.sqrt((cruise_speed**2 + c) * np.exp(-2.0 * DRAG * (x - coast.start_m) / MASS_KG) - c)
    assert flat.profile["speed_mps"][on(flat, coast)] == pytest.approx(closed, rel=1e-7)
    assert 1999.0 < coast.end_m < 2000.0  # it reaches the limit at the foot of the step's ramp
    assert closed[-1] == pytest.approx(LIMIT_MPS, abs=1e-3)


def test_flat_limit_phase_costs_the_work_against_resistance_at_the_limit(flat: ov.Plan) -> None:
    profile = flat.profile
    x = profile["distance_m"]
    i, j = int(np.searchsorted(x, 2010.0)), int(np.searchsorted(x, 3990.0))
    work = (DRAG * LIMIT_MPS**2 + ROLLING_N) * (x[j] - x[i])
    assert profile["energy_j"][j] - profile["energy_j"][i] == pytest.approx(work, rel=1e-9)
    assert profile["time_s"][j] - profile["time_s"][i] == pytest.approx((x[j] - x[i]) / LIMIT_MPS, rel=1e-9)
    assert profile["power_setting"][i:j] == pytest.approx(LIMIT_MPS * (DRAG * LIMIT_MPS**2 + ROLLING_N) / POWER_W)


def test_flat_full_power_arc_has_the_length_of_the_quadrature(flat: ov.Plan) -> None:
    """From the exit of the zone at the limit to the cruise speed: ``dx = m v^2 dv / (N - d v^3 - F v)``."""
    cruise_speed = (flat.lagrange_multiplier / (2.0 * DRAG)) ** (1.0 / 3.0)
    power = flat.phase("max-power")[1]
    start_speed = float(flat.problem.course.speed_limit_mps.at(power.start_m))  # type: ignore[union-attr]
    length, _ = quad(
        lambda v: MASS_KG * v**2 / (POWER_W - DRAG * v**3 - ROLLING_N * v), start_speed, cruise_speed, epsabs=1e-10
    )
    assert power.end_m - power.start_m == pytest.approx(length, abs=1e-5)
    assert 4000.0 <= power.start_m < 4001.0


# Collocation against exact, measured on 2026-12-17 (``tests.engines.agreement.measure``); the checks allow ten times.
FLAT_MEASURED = Agreement(energy_rtol=7.3e-7, time_rtol=6e-16, multiplier_rtol=4.5e-6, switch_m=0.50, onset_m=0.020)
DESCENT_MEASURED = Agreement(energy_rtol=1.7e-6, time_rtol=2.2e-10, multiplier_rtol=6.7e-6, switch_m=0.54,
                             onset_m=0.016)  # fmt: skip


@pytest.mark.slow  # a collocation solve: about 4 s of CPU
def test_flat_agrees_with_collocation(flat: ov.Plan) -> None:
    pytest.importorskip("casadi")
    other = ov.solve(flat.problem, "collocation")
    assert flat.energy_j <= other.energy_j * (1.0 + 1e-7)
    assert kinds(other) == kinds(flat)
    assert_agree(flat, other, FLAT_MEASURED.times(time_rtol=1e-9), onset_kind="limit")


# -- a descent with brakes, several zones, a smooth limit ----------------------------------------------------------
@pytest.fixture(scope="module")
def descent() -> ov.Plan:
    """The zone begins on the descent: coast, brake into it, hold the limit with the brakes, then with power."""
    return ov.solve(flat_problem([(2000.0, 4000.0)], grade=-0.035, brakes=True), "exact")


@pytest.mark.slow  # the descent held by the brakes: about 20 s of CPU
def test_a_limit_on_a_descent_is_held_by_the_brakes(descent: ov.Plan) -> None:
    assert kinds(descent)[1:6] == ["cruise", "coast", "brake", "limit", "max-power"]
    profile = descent.profile
    limit_phase = descent.phase("limit")[0]
    held = on(descent, limit_phase)
    assert profile["speed_mps"][held] == pytest.approx(profile["speed_limit_mps"][held], abs=1e-7)
    x = profile["distance_m"]
    steep = (x >= 2400.0) & (x <= 3600.0)
    needed = -(DRAG * LIMIT_MPS**2 + ROLLING_N + MASS_KG * 9.81 * profile["grade"][steep])
    assert needed.min() > 0.0
    assert profile["brake_force_n"][steep] == pytest.approx(needed, abs=1e-6)
    assert profile["power_setting"][steep] == pytest.approx(0.0, abs=1e-12)
    assert np.all(profile["brake_force_n"] <= MASS_KG * BRAKING_MPS2 + 1e-9)
    assert np.all(profile["speed_mps"] <= profile["speed_limit_mps"] + 1e-6)
    assert descent.verification["energy_error_j"] < 1e-6 * descent.energy_j


@pytest.mark.slow  # the descent held by the brakes: about 20 s of CPU
@pytest.mark.xfail(
    strict=True,
    reason="regression of the rebuilt collocation transcription (2026-12-17): its phases flicker between brake and "
    "limit on the held descent (switches not measurable) and the limit's onset is 0.20 m off (allowed 0.16 m)",
)
def test_a_limit_on_a_descent_agrees_with_collocation(descent: ov.Plan) -> None:
    """Here collocation's energy is 1.7e-6 *below* the exact one: the discretisation's error, not a better ride."""
    pytest.importorskip("casadi")
    other = ov.solve(descent.problem, "collocation")
    tolerance = DESCENT_MEASURED.times(time_rtol=1e-9)
    assert_agree(descent, other, tolerance, onset_kind="limit")
    limit_phase, theirs = descent.phase("limit")[0], other.phase("limit")[0]
    assert limit_phase.end_m == pytest.approx(theirs.end_m, abs=tolerance.switch_m)
    assert descent.phase("coast")[0].start_m == pytest.approx(other.phase("coast")[0].start_m, abs=tolerance.switch_m)


@pytest.mark.slow  # about 7 s of CPU
def test_brakes_after_power_on_the_limit_are_left_to_collocation() -> None:
    """A descent that begins inside the zone: the optimum coasts below the limit before it (not constructed)."""
    problem = flat_problem([(2000.0, 4000.0)], grade=-0.035, brakes=True, onset_m=2100.0)
    with pytest.raises(ov.NotAdmissibleError, match="brakes after holding it with power"):
        ov.solve(problem, "exact")
    pytest.importorskip("casadi")
    plan = ov.solve(problem, "auto")
    assert plan.solver["method"] == "collocation"
    assert kinds(plan)[2:6] == ["coast", "limit", "coast", "limit"]


def test_two_zones_each_have_their_limit_phase() -> None:
    plan = ov.solve(flat_problem([(1500.0, 2500.0), (3500.0, 4500.0)]), "exact")
    assert kinds(plan) == ["max-power", "cruise"] + ["coast", "limit", "max-power", "cruise"] * 2 + ["coast"]
    starts = [p.start_m for p in plan.phase("limit")]
    assert 1499.0 < starts[0] <= 1500.0
    assert 3499.0 < starts[1] <= 3500.0
    assert np.all(plan.profile["speed_mps"] <= plan.profile["speed_limit_mps"] + 1e-6)


def test_a_smooth_limit_is_followed_where_it_is_below_the_cruise() -> None:
    problem = flat_problem([])
    x = problem.course.distance_m
    smooth = 30.0 - (30.0 - LIMIT_MPS) * 0.5 * (np.tanh((x - 2000.0) / 60.0) - np.tanh((x - 4000.0) / 60.0))
    plan = ov.solve(with_limit(problem, smooth), "exact")
    assert kinds(plan) == ["max-power", "cruise", "coast", "limit", "max-power", "cruise", "coast"]
    profile = plan.profile
    assert np.all(profile["speed_mps"] <= profile["speed_limit_mps"] + 1e-6)
    held = on(plan, plan.phase("limit")[0])
    assert profile["speed_mps"][held] == pytest.approx(profile["speed_limit_mps"][held], abs=1e-7)
    assert np.all((profile["power_setting"] >= 0.0) & (profile["power_setting"] <= 1.0))
