"""The exact engine (Miele's method) and the collocation engine (CasADi + IPOPT) agree."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import optivelo
from optivelo import (
    Boundary,
    InfeasibleError,
    InputError,
    Objective,
    OptiveloError,
    Plan,
    Problem,
    Resistance,
    Rider,
    Wind,
    circular_track,
    maronski1994_fig2,
)
from optivelo.engines.collocation import (
    ENERGY_RTOL,
    SPEED_TOLERANCE_MPS,
    TIME_RTOL,
    CollocationOptions,
    solve_collocation,
)
from optivelo.errors import SolverError
from tests.engines.agreement import Agreement, assert_agree, measure

RIDER = Rider.from_weight(750.0, 906.0)
RESISTANCE = Resistance.constant(0.189, 5.0)
TRACK_SPEED_MPS = 11.11


def paper(objective: Objective | None = None, wind: Wind | None = None, end_speed_kmh: float = 55.0) -> Problem:
    """The problem of the paper's Fig. 3: 40 km of the cosine route of Fig. 2, by default in one hour."""
    return Problem(maronski1994_fig2(), RIDER, RESISTANCE, Boundary(5.0 / 3.6, end_speed_kmh / 3.6),
                   objective or Objective.min_energy(3600.0), wind or Wind.still())


COARSE = CollocationOptions(intervals=200, refinements=0)
"""Enough for the error paths."""

CASES = {
    "fig3-problem1": paper(),
    "fig3-problem2": paper(Objective.min_time(1.14e6)),
    # 55 km/h at B is out of reach at full power against a 3 m/s head wind; 50 km/h is not.
    "head-wind": paper(wind=Wind.along(-3.0), end_speed_kmh=50.0),
    "track-wind-vector": Problem(circular_track(4000.0), RIDER, RESISTANCE,
                                 Boundary(TRACK_SPEED_MPS, TRACK_SPEED_MPS),
                                 Objective.min_energy(4000.0 / TRACK_SPEED_MPS), Wind.vector(4.0, 0.0)),
    "speed-dependent-power": Problem(maronski1994_fig2(5000.0, hill_height_m=20.0),
                                     Rider(76.45, lambda v: 1000.0 - 10.0 * v), RESISTANCE,
                                     Boundary(5.0 / 3.6, 40.0 / 3.6), Objective.min_energy(5000.0 / 10.5)),
}


MEASURED = {
    # Collocation (default options) against exact: relative energy, time and multiplier, cruise speed [km/h] and
    # switching points [m] (``tests.engines.agreement.measure``), measured on 2026-12-18 by running these cases
    # (the refined mesh graded around switches from 0.2 m by 1.5).
    "fig3-problem1": Agreement(4.4e-8, 9e-16, 1.2e-6, 1.6e-5, 1.40),
    "fig3-problem2": Agreement(1.0e-8, 3.1e-8, 1.4e-6, 1.9e-5, 1.74),
    "head-wind": Agreement(1.0e-8, 1.1e-13, 7.5e-8, 1.1e-6, 1.44),
    "track-wind-vector": Agreement(3.6e-7, 3.2e-16, 2.9e-7, 3.9e-6, 0.22),
    "speed-dependent-power": Agreement(1.7e-7, 1.3e-12, 3.5e-7, 4.4e-6, 0.22),
}
TOLERANCE = {
    # Ten times the measure; the time of Problem 1 is its target, met by both to round-off (1e-9); switching
    # points within 3 m, as this suite checked them before.
    name: measured.times(time_rtol=1e-9).capped(switch_m=3.0)
    for name, measured in MEASURED.items()
}


@dataclass(frozen=True)
class Pair:
    name: str
    exact: Plan
    collocation: Plan

    @property
    def tolerance(self) -> Agreement:
        return TOLERANCE[self.name]


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def pair(request: pytest.FixtureRequest) -> Pair:
    problem = CASES[request.param]
    return Pair(request.param, optivelo.solve(problem, "exact"), optivelo.solve(problem, "collocation"))


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_engines_agree_within_ten_times_the_measured_agreement(pair: Pair) -> None:
    assert_agree(pair.exact, pair.collocation, pair.tolerance)


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_energy_and_time_agree(pair: Pair) -> None:
    found = measure(pair.exact, pair.collocation)
    assert found.energy_rtol <= pair.tolerance.energy_rtol
    assert found.time_rtol <= pair.tolerance.time_rtol


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_multiplier_agrees(pair: Pair) -> None:
    assert measure(pair.exact, pair.collocation).multiplier_rtol <= pair.tolerance.multiplier_rtol


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_cruise_speed_agrees_away_from_the_switches(pair: Pair) -> None:
    x = pair.collocation.profile["distance_m"]
    switches = np.array([p.start_m for p in pair.exact.phases[1:]])
    far = np.min(np.abs(x[:, None] - switches[None, :]), axis=1) > 300.0
    exact_speed = np.interp(x, pair.exact.profile["distance_m"], pair.exact.profile["speed_mps"])
    assert np.diff(x)[far[1:]].sum() > 0.5 * (x[-1] - x[0])  # most of the course is far from the switches
    assert pair.tolerance.cruise_kmh is not None
    assert np.max(np.abs(pair.collocation.profile["speed_mps"] - exact_speed)[far]) * 3.6 <= pair.tolerance.cruise_kmh


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_same_phases(pair: Pair) -> None:
    assert [p.kind for p in pair.collocation.phases] == [p.kind for p in pair.exact.phases]
    allowed = pair.tolerance.switch_m
    for mine, theirs in zip(pair.collocation.phases, pair.exact.phases, strict=True):
        assert mine.start_m == pytest.approx(theirs.start_m, abs=allowed)
        assert mine.end_m == pytest.approx(theirs.end_m, abs=allowed)


DEGRADED = CollocationOptions(intervals=150, refinements=0)
"""A mesh cut to 150 intervals and no refinement (measured: 7.8e-6 in energy on the circular track, 64 times the
default mesh's 1.2e-7)."""


@pytest.mark.slow
def test_a_degraded_mesh_fails_the_check() -> None:
    """The check has teeth: the same problem on a coarse mesh without refinement is caught."""
    problem = CASES["track-wind-vector"]
    exact = optivelo.solve(problem, "exact")
    degraded = solve_collocation(problem, DEGRADED)
    with pytest.raises(AssertionError, match="energy_rtol"):
        assert_agree(exact, degraded, TOLERANCE["track-wind-vector"])


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_plan_is_verified_and_meets_the_target(pair: Pair) -> None:
    plan = pair.collocation
    problem = plan.problem
    assert plan.solver["method"] == "collocation"
    assert plan.verification["time_error_s"] <= TIME_RTOL * plan.time_s
    assert plan.verification["energy_error_j"] <= ENERGY_RTOL * plan.energy_j
    assert plan.verification["speed_error_mps"] <= SPEED_TOLERANCE_MPS
    achieved = plan.time_s if problem.objective.kind == "min-energy" else plan.energy_j
    assert achieved == pytest.approx(problem.objective.target, rel=1e-8)
    speed = plan.profile["speed_mps"]
    assert speed[0] == pytest.approx(problem.boundary.start_speed_mps, rel=1e-12)
    assert speed[-1] == pytest.approx(problem.boundary.end_speed_mps, rel=1e-12)
    assert np.all(speed >= problem.boundary.floor_mps)


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_profile_splits_the_energy(pair: Pair) -> None:
    profile = pair.collocation.profile
    parts = (profile["drag_work_j"] + profile["rolling_work_j"] + profile["potential_energy_j"]
             + profile["kinetic_energy_j"])
    assert np.max(np.abs(profile["energy_j"] - parts)) < 1e-6 * pair.collocation.energy_j


@pytest.mark.slow  # the pair: an exact and a collocation solve per case, 5-10 s of CPU
def test_cruise_setting_does_not_chatter(pair: Pair) -> None:
    """Without regularisation the control varies along the cruise as much as the exact one, not more."""
    cruise = pair.exact.phase("cruise")[0]

    def variation(plan: Plan) -> float:
        x = plan.profile["distance_m"]
        inside = (x > cruise.start_m + 300.0) & (x < cruise.end_m - 300.0)
        return float(np.sum(np.abs(np.diff(plan.profile["power_setting"][inside]))))

    assert variation(pair.collocation) <= 1.01 * variation(pair.exact) + 1e-3


def test_too_short_a_time_is_infeasible() -> None:
    with pytest.raises(InfeasibleError, match="shorter than the fastest possible ride") as caught:
        solve_collocation(paper(Objective.min_energy(60.0)), COARSE)
    assert caught.value.limit is not None
    assert caught.value.limit > 2000.0


def test_too_long_a_time_is_refused_before_solving() -> None:
    with pytest.raises(InfeasibleError, match="floor"):
        solve_collocation(paper(Objective.min_energy(40_000.0)))


def test_more_energy_than_the_fastest_ride_spends_is_infeasible() -> None:
    with pytest.raises(InfeasibleError, match="more than the fastest ride spends") as caught:
        solve_collocation(paper(Objective.min_time(1e8)), COARSE)
    assert caught.value.limit is not None
    assert 1e6 < caught.value.limit < 1e8


def test_too_little_energy_is_infeasible() -> None:
    with pytest.raises(InfeasibleError, match="less than the least energy"):
        solve_collocation(paper(Objective.min_time(2e5)), COARSE)


def test_ipopt_failure_carries_its_status() -> None:
    with pytest.raises(SolverError) as caught:
        solve_collocation(paper(), CollocationOptions(intervals=200, max_iterations=3))
    assert caught.value.status == "Maximum_Iterations_Exceeded"
    assert isinstance(caught.value, OptiveloError)
    assert "max_iterations" in str(caught.value)


@pytest.mark.parametrize(("name", "value"), [("intervals", 1), ("growth", 1.0), ("first_step_m", 0.0),
                                             ("switch_growth", 2.5), ("switch_first_step_m", -0.2),
                                             ("refinements", -1), ("tolerance", 0.0), ("max_iterations", 0)])
def test_options_are_checked(name: str, value: float) -> None:
    with pytest.raises(InputError, match=f"collocation.{name}"):
        CollocationOptions(**{name: value})  # type: ignore[arg-type]
