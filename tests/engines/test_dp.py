"""The critical-power rider's fastest ride by dynamic programming (``optivelo.engines.dp``): a second method.

The dynamic programme is the global optimum of its grid; the collocation plan, a
local optimum of a nonlinear program, must match or beat it within the grid's error,
estimated by refining the grid once. A ride as poor as the best constant power is
well outside that error: the check would catch a collocation plan stuck that far
from the optimum.
"""

from __future__ import annotations

import numpy as np
import pytest

from optivelo import Course, InputError, NotAdmissibleError, Objective, Plan, Rider
from optivelo.engines.dp import W_PRIME_RTOL, DPOptions, solve_dp
from optivelo.engines.fastest import solve_fastest
from tests.engines.test_wprime import (
    OPTIONS,
    RIDER,
    W_PRIME_J,
    best_constant_power,
    cosine_course,
    resimulated_balance,
    time_trial,
)


def small_hill() -> Course:
    """2 km over one hill 20 m high: grades up to 3.1 %."""
    return cosine_course(2000.0, ((10.0, 1),), "small hill")


@pytest.fixture(scope="module")
def plans() -> dict[str, Plan]:
    pytest.importorskip("casadi")
    from optivelo.engines.collocation import solve_collocation

    problem = time_trial(small_hill())
    return {
        "coarse": solve_dp(problem),
        "fine": solve_dp(problem, DPOptions().refined()),
        "collocation": solve_collocation(problem, OPTIONS),
        "fastest": solve_fastest(problem),  # what `optivelo plan --fastest` runs: the default mesh
    }


def grid_error_s(plans: dict[str, Plan]) -> float:
    """The programme's grid error [s], estimated as the change in its time when every spacing is halved."""
    return abs(plans["coarse"].time_s - plans["fine"].time_s)


@pytest.mark.slow
def test_collocation_matches_or_beats_the_dynamic_programme(plans: dict[str, Plan]) -> None:
    error = grid_error_s(plans)
    assert plans["collocation"].time_s <= plans["fine"].time_s + error
    # and the programme is a sharp check: its own error is a small part of the time
    assert error < 2e-3 * plans["fine"].time_s


@pytest.mark.slow
def test_the_fastest_ride_on_the_default_mesh_matches_or_beats_the_dynamic_programme(plans: dict[str, Plan]) -> None:
    """``solve_fastest`` (the collocation engine on its default mesh, as ``optivelo plan --fastest``)."""
    fastest = plans["fastest"]
    assert fastest.solver["method"] == "collocation"
    assert fastest.time_s <= plans["fine"].time_s + grid_error_s(plans)
    assert fastest.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J
    assert fastest.profile["w_prime_balance_j"].min() >= -W_PRIME_RTOL * W_PRIME_J
    assert fastest.profile["w_prime_balance_j"][-1] == pytest.approx(0.0, abs=1e-3 * W_PRIME_J)  # W' spent by B


@pytest.mark.slow
def test_a_ride_as_poor_as_the_best_constant_power_would_be_caught(plans: dict[str, Plan]) -> None:
    """The best constant power is an admissible ride, slower than the programme by far more than its error."""
    _, constant_s = best_constant_power(plans["fine"].problem)
    assert plans["fine"].time_s <= constant_s + grid_error_s(plans)  # the programme finds at least as good
    assert constant_s > plans["fine"].time_s + 3.0 * grid_error_s(plans)


@pytest.mark.slow
def test_the_programme_s_plan_is_a_verified_ride(plans: dict[str, Plan]) -> None:
    for name in ("coarse", "fine"):
        plan = plans[name]
        assert plan.solver["method"] == "dp"
        assert plan.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J
        # the balance by an independent integration of Skiba's equation with the state (tests/engines/test_wprime.py)
        distance, balance = resimulated_balance(plan)
        assert balance.min() >= -W_PRIME_RTOL * W_PRIME_J
        assert np.interp(plan.profile["distance_m"], distance, balance) == pytest.approx(
            plan.profile["w_prime_balance_j"], abs=0.002 * W_PRIME_J
        )
        # the programme's own model of the ride is close to the ride (its Runge-Kutta stages against DOP853)
        assert plan.solver["programme_time_s"] == pytest.approx(plan.time_s, rel=1e-3)
        assert plan.profile["w_prime_balance_j"][-1] < 0.05 * W_PRIME_J  # W' is (nearly) spent by B
        assert plan.profile["time_s"][-1] == plan.time_s
        assert plan.profile["w_prime_balance_j"][0] == W_PRIME_J


def test_the_flat_needs_no_more_than_the_best_constant_power() -> None:
    """On a flat course a steady ride is close to optimal: the programme is at most its grid error off it."""
    problem = time_trial(cosine_course(1000.0, (), "flat"))
    plan = solve_dp(problem, DPOptions(step_m=50.0, speed_step_mps=0.25, power_levels=31, w_prime_points=11))
    _, constant_s = best_constant_power(problem)
    assert plan.time_s <= constant_s * (1.0 + 2e-3)


def test_other_problems_are_refused() -> None:
    with pytest.raises(NotAdmissibleError, match="critical-power rider"):
        solve_dp(time_trial(small_hill(), Rider(RIDER.mass_kg, 906.0), Objective.min_time(5e4, free_end_speed=True)))
    with pytest.raises(NotAdmissibleError, match="finishing speed free"):
        solve_dp(time_trial(small_hill(), objective=Objective.min_energy(400.0, free_end_speed=True)))


@pytest.mark.parametrize(
    ("name", "value"), [("step_m", 0.0), ("speed_step_mps", -1.0), ("power_levels", 1), ("w_prime_points", 1)]
)
def test_options_are_checked(name: str, value: float) -> None:
    with pytest.raises(InputError, match=rf"dp\.{name}"):
        DPOptions(**{name: value})  # type: ignore[arg-type]


def test_refined_halves_every_spacing() -> None:
    coarse, fine = DPOptions(), DPOptions().refined()
    assert fine.step_m == coarse.step_m / 2
    assert fine.speed_step_mps == coarse.speed_step_mps / 2
    assert fine.power_levels - 1 == 2 * (coarse.power_levels - 1)
    assert fine.w_prime_points - 1 == 2 * (coarse.w_prime_points - 1)
