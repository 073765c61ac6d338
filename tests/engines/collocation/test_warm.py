"""Warm re-plans (:mod:`optivelo.engines.collocation.warm`): the cold plan of the new target, or the cold answer.

A re-plan starts from the previous plan's mesh and multipliers; it must still be
the plan of its own target: its time and energy within the engine's tolerances
(``TIME_RTOL``, ``ENERGY_RTOL``) of a cold plan of that target, verified, and the
change of the energy between the two targets the paper's multiplier (eq. 19:
``dW(B) / dt_B = -lambda``) to first order. A target no ride meets gets the cold
path's refusal, word for word.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from optivelo.engines.collocation import ENERGY_RTOL, TIME_RTOL, CollocationOptions, solve_collocation
from optivelo.engines.collocation.warm import WarmStart, WarmStartError, recording, resolve
from optivelo.engines.dispatch import solve, solve_warm
from optivelo.errors import InfeasibleError
from optivelo.model.problem import Boundary, Objective, Problem
from optivelo.studies.examples import maronski1994_fig3_problem

OPTIONS = CollocationOptions(intervals=400)
"""A coarse mesh of the 40 km course of Fig. 2, so that each solve takes a second."""


def _kept(problem: Problem) -> tuple[float, float, float, WarmStart]:
    """The cold plan's time [s], energy [J] and multiplier, and its warm start."""
    with recording() as kept:
        plan = solve_collocation(problem, OPTIONS)
    assert kept.last is not None
    return plan.time_s, plan.energy_j, plan.lagrange_multiplier, kept.last


@pytest.mark.slow
@pytest.mark.parametrize("change_s", [60.0, -60.0])
def test_a_re_plan_is_the_cold_plan_of_its_new_time(change_s: float) -> None:
    problem = maronski1994_fig3_problem()
    time_s, energy_j, multiplier, warm = _kept(problem)
    moved = replace(problem, objective=Objective.min_energy(time_s + change_s))
    with recording() as kept:
        plan = resolve(warm, moved)
    cold = solve_collocation(moved, OPTIONS)
    assert plan.solver["solves"][0]["warm"]
    assert plan.verification
    assert kept.last is not None
    assert kept.last.solution.time_s[-1] == pytest.approx(time_s + change_s, rel=1e-6)
    assert plan.time_s == pytest.approx(cold.time_s, rel=TIME_RTOL)
    assert plan.energy_j == pytest.approx(cold.energy_j, rel=ENERGY_RTOL)
    # eq. 19: the energy changes by -lambda per second of the target, lambda at the middle of the step
    slope = (plan.energy_j - energy_j) / change_s
    assert slope == pytest.approx(-0.5 * (multiplier + plan.lagrange_multiplier), rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("change_s", [60.0, -90.0])
def test_a_preview_is_a_verified_plan_of_its_time_near_the_cold_plan(change_s: float) -> None:
    # the slider's preview: IPOPT stopped at PREVIEW_TOLERANCE, the plan checked all the same
    problem = maronski1994_fig3_problem()
    time_s, _, _, warm = _kept(problem)
    moved = replace(problem, objective=Objective.min_energy(time_s + change_s))
    with recording() as kept:
        plan = resolve(warm, moved, preview=True)
    cold = solve_collocation(moved, OPTIONS)
    assert plan.solver["preview"] is True
    assert plan.solver["solves"][0]["preview"]
    assert plan.verification  # re-simulated, within the engine's tolerances
    assert abs(plan.verification["time_error_s"]) <= TIME_RTOL * plan.time_s
    assert plan.time_s == pytest.approx(time_s + change_s, rel=1e-6)  # the time asked for
    assert plan.energy_j == pytest.approx(cold.energy_j, rel=ENERGY_RTOL)
    assert kept.last is not None  # the next preview starts from it
    # the full re-plan of the same time is not a preview
    assert "preview" not in resolve(warm, moved).solver


@pytest.mark.slow
def test_a_re_plan_of_least_time_is_the_cold_plan_of_its_new_energy() -> None:
    problem = maronski1994_fig3_problem()
    _, energy_j, _, _ = _kept(problem)
    fastest = replace(problem, objective=Objective.min_time(energy_j))
    _, _, _, warm = _kept(fastest)
    moved = replace(problem, objective=Objective.min_time(1.02 * energy_j))
    plan = resolve(warm, moved)
    cold = solve_collocation(moved, OPTIONS)
    assert plan.solver["solves"][0]["warm"]
    assert plan.energy_j == pytest.approx(cold.energy_j, rel=ENERGY_RTOL)
    assert plan.time_s == pytest.approx(cold.time_s, rel=TIME_RTOL)


@pytest.mark.slow
def test_a_warm_start_of_another_kind_of_goal_is_refused() -> None:
    problem = maronski1994_fig3_problem()
    _, energy_j, _, warm = _kept(problem)
    with pytest.raises(WarmStartError, match="min-energy"):
        resolve(warm, replace(problem, objective=Objective.min_time(energy_j)))


@pytest.mark.slow
def test_a_time_no_ride_meets_gets_the_cold_answer() -> None:
    problem = replace(maronski1994_fig3_problem(), boundary=Boundary(0.0, 55.0 / 3.6))  # from standing
    with recording() as kept:
        solve(problem, "collocation")
    assert kept.last is not None
    too_short = replace(problem, objective=Objective.min_energy(1800.0))  # 80 km/h over 40 km
    with pytest.raises(InfeasibleError) as cold:
        solve(too_short, "collocation")
    with pytest.raises(InfeasibleError) as warm:
        solve_warm(too_short, "collocation", kept.last)
    assert str(warm.value) == str(cold.value)
    assert warm.value.limit == cold.value.limit


@pytest.mark.slow
def test_a_re_plan_from_standing_is_the_cold_plan() -> None:
    problem = replace(maronski1994_fig3_problem(), boundary=Boundary(0.0, 55.0 / 3.6))
    with recording() as kept:
        solve(problem, "collocation")
    assert kept.last is not None
    moved = replace(problem, objective=Objective.min_energy(3630.0))
    plan = solve_warm(moved, "collocation", kept.last)
    cold = solve(moved, "collocation")
    assert "warm_start" in plan.solver
    assert "standing_start" in plan.solver
    assert plan.verification
    assert plan.time_s == pytest.approx(3630.0, rel=TIME_RTOL)
    assert plan.energy_j == pytest.approx(cold.energy_j, rel=ENERGY_RTOL)
