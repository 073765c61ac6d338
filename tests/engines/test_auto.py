"""Method "auto": the exact engine where it applies, the collocation engine otherwise, and why."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo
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
    solve_scenario,
)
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
