"""Method "auto": the exact engine where it applies, the collocation engine otherwise, and why."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo
import optivelo.engines.auto
import optivelo.engines.collocation.solve
from optivelo import (
    Boundary,
    Course,
    InfeasibleError,
    InputError,
    NotAdmissibleError,
    Objective,
    Plan,
    Problem,
    Resistance,
    Rider,
    SolverError,
    VerificationError,
    solve_scenario,
)
from optivelo.engines.auto import FINER_MESH, solve_auto
from optivelo.engines.collocation.options import CollocationOptions
from optivelo.studies.examples import maronski1994_fig3_problem


def test_auto_runs_the_exact_engine_on_the_paper_case_and_says_so() -> None:
    plan = optivelo.solve(maronski1994_fig3_problem(), "auto")
    assert plan.solver["method"] == "exact"
    assert plan.solver["auto_reason"].startswith("The exact engine ran: Miele's construction as in the paper applies")
    assert [p.kind for p in plan.phases] == ["max-power", "cruise", "max-power"]


@pytest.mark.slow  # a collocation solve: about 5 s of CPU
def test_auto_runs_collocation_for_a_critical_power_rider() -> None:
    scenario = {
        "course": {"builtin": "maronski1994-fig2", "length_m": 2000.0, "hill_height_m": 20.0},
        "rider": {"mass_kg": 76.45, "max_power_w": 906.0, "critical_power_w": 250.0, "w_prime_j": 15_000.0},
        "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
        "boundary": {"start_speed_mps": 5.0 / 3.6},
        "objective": {"kind": "min-time"},
    }
    plan = solve_scenario(scenario, method="auto")
    assert plan.solver["method"] == "collocation"
    assert plan.solver["auto_reason"] == (
        "The collocation engine ran: the exact engine does not model the critical-power rider "
        "(rider.critical_power_w, w_prime_j)."
    )
    assert plan.profile["w_prime_balance_j"].min() >= -1e-3 * 15_000.0


def test_auto_falls_back_to_collocation_where_the_exact_construction_fails() -> None:
    """Two 15 % ramps 1 km after a start at 5 km/h: the exact engine cannot join them to the start arc."""
    x = np.array([0.0, 1000.0, 1100.0, 1200.0, 1300.0, 2000.0])
    course = Course.from_samples(x, np.array([0.0, 0.0, 15.0, 0.0, 15.0, 15.0]), resolution_m=10.0)
    problem = Problem(course, Rider(76.45, 906.0), Resistance.constant(0.189, 5.0),
                      Boundary(5.0 / 3.6, 30.0 / 3.6), Objective.min_energy(200.0))
    plan = optivelo.solve(problem, "auto")
    assert plan.solver["method"] == "collocation"
    assert plan.solver["auto_reason"].startswith("The collocation engine ran: the exact construction does not apply")
    assert "steep section" in plan.solver["auto_reason"]
    assert plan.time_s == pytest.approx(200.0, rel=1e-8)


def test_auto_does_not_retry_an_infeasible_target(monkeypatch: pytest.MonkeyPatch) -> None:
    def must_not_run(problem: Problem, options: object = None) -> Plan:
        raise AssertionError("collocation must not run for an infeasible target")

    monkeypatch.setattr(optivelo.engines.collocation.solve, "solve_collocation", must_not_run)
    problem = maronski1994_fig3_problem()
    problem = Problem(problem.course, problem.rider, problem.resistance, problem.boundary, Objective.min_energy(60.0))
    with pytest.raises(InfeasibleError, match="shorter than"):
        optivelo.solve(problem, "auto")


def test_auto_does_not_ride_the_proof_where_a_verified_exact_plan_proves_the_target_feasible(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def must_not_run(problem: Problem) -> None:
        raise AssertionError("the full-power proof must not be ridden for a verified exact plan")

    monkeypatch.setattr(optivelo.engines.auto, "check_proved_infeasible", must_not_run)
    plan = optivelo.solve(maronski1994_fig3_problem(), "auto")
    assert plan.solver["method"] == "exact"
    assert plan.time_s == pytest.approx(3600.0, rel=1e-6)


def test_auto_answers_any_refusal_of_the_exact_engine_by_the_proof_where_there_is_one() -> None:
    def failing_exact(problem: Problem) -> Plan:
        raise VerificationError("the plan's time disagrees with its re-simulation")

    def collocation(problem: Problem, options: CollocationOptions | None) -> Plan:
        raise AssertionError("collocation must not run for an infeasible target")

    problem = maronski1994_fig3_problem()
    short = Problem(problem.course, problem.rider, problem.resistance, problem.boundary, Objective.min_energy(60.0))
    with pytest.raises(InfeasibleError, match="shorter than") as caught:
        solve_auto(short, collocation, failing_exact)
    assert caught.value.proved
    with pytest.raises(VerificationError, match="disagrees"):  # no proof: the engine's own error
        solve_auto(problem, collocation, failing_exact)


def test_unknown_method_names_the_choices() -> None:
    with pytest.raises(InputError, match='"exact", "collocation" or "auto"'):
        optivelo.solve(maronski1994_fig3_problem(), "fastest")


def test_the_exact_engine_itself_refuses_what_it_does_not_model() -> None:
    from optivelo.engines.exact.construction import solve_exact
    from optivelo.scenario.loader import load_scenario

    problem = load_scenario(
        {
            "course": {"builtin": "maronski1994-fig2", "length_m": 2000.0, "hill_height_m": 20.0},
            "rider": {"mass_kg": 76.45, "max_power_w": 906.0, "critical_power_w": 250.0, "w_prime_j": 15_000.0},
            "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
            "boundary": {"start_speed_mps": 5.0 / 3.6},
            "objective": {"kind": "min-time"},
        }
    )
    with pytest.raises(NotAdmissibleError, match="critical-power rider"):
        solve_exact(problem)


def _refusing_exact(problem: Problem) -> Plan:
    raise NotAdmissibleError("a construction this test does not run")


def _unproved(status: str = "Infeasible_Problem_Detected") -> InfeasibleError:
    return InfeasibleError(f"IPOPT finds no admissible ride ({status}): probably ...", proved=False)


def test_auto_solves_again_on_a_finer_mesh_where_ipopt_found_no_ride_without_a_proof() -> None:
    problem = maronski1994_fig3_problem()
    exact_plan = optivelo.solve(problem, "exact")
    asked: list[CollocationOptions | None] = []

    def collocation(problem: Problem, options: CollocationOptions | None) -> Plan:
        asked.append(options)
        if options is None:
            raise _unproved()
        return exact_plan

    plan = solve_auto(problem, collocation, _refusing_exact)
    assert plan is exact_plan
    assert asked[0] is None
    assert asked[1] is not None
    assert asked[1].max_step_m == pytest.approx(FINER_MESH * float(np.max(np.diff(problem.course.distance_m))))
    assert "Infeasible_Problem_Detected" in plan.solver["auto_retry"]


def test_auto_never_hands_on_an_unproved_infeasibility() -> None:
    def collocation(problem: Problem, options: CollocationOptions | None) -> Plan:
        raise _unproved()

    with pytest.raises(SolverError, match="no proof that there is none") as caught:
        solve_auto(maronski1994_fig3_problem(), collocation, _refusing_exact)
    assert not isinstance(caught.value, InfeasibleError)
    assert caught.value.status == "no_admissible_ride"


def test_auto_hands_on_a_proved_infeasibility_of_the_collocation_engine_at_once() -> None:
    calls: list[CollocationOptions | None] = []

    def collocation(problem: Problem, options: CollocationOptions | None) -> Plan:
        calls.append(options)
        raise InfeasibleError("boundary.end_speed_mps = ... cannot be reached", limit=1.0)

    with pytest.raises(InfeasibleError, match="cannot be reached") as caught:
        solve_auto(maronski1994_fig3_problem(), collocation, _refusing_exact)
    assert caught.value.proved
    assert calls == [None]


def test_ipopt_s_word_alone_is_not_a_proof_and_a_bound_is() -> None:
    from optivelo.engines.collocation.diagnosis import ipopt_failure

    base = maronski1994_fig3_problem()

    def with_time(time_s: float) -> Problem:
        return Problem(base.course, base.rider, base.resistance, base.boundary, Objective.min_energy(time_s))

    def unused(problem: Problem) -> float:
        raise AssertionError("no critical-power rider here")

    feasible = ipopt_failure(with_time(base.objective.target), "Infeasible_Problem_Detected", unused)
    assert isinstance(feasible, InfeasibleError)
    assert "probably" in str(feasible)
    assert not feasible.proved
    too_short = ipopt_failure(with_time(60.0), "Infeasible_Problem_Detected", unused)
    assert isinstance(too_short, InfeasibleError)
    assert too_short.proved
    assert "shorter than the fastest possible ride" in str(too_short)
