"""A free finishing speed in the exact engine: the best v_B of Miele's plans, against fixed finishes and collocation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import optivelo as ov
from optivelo.io.courses import import_course
from optivelo.scenario import planning
from tests.helpers import PAPER_START_MPS, paper_problem

FLAT = ov.Course.from_samples([0.0, 4000.0], [0.0, 0.0], resolution_m=10.0)


def fixed(problem: ov.Problem, end_speed_mps: float) -> ov.Plan:
    boundary = ov.Boundary(problem.boundary.start_speed_mps, end_speed_mps)
    objective = dataclasses.replace(problem.objective, free_end_speed=False)
    return ov.solve(dataclasses.replace(problem, boundary=boundary, objective=objective), "exact")


@pytest.mark.slow
@pytest.mark.parametrize("start_mps", [PAPER_START_MPS, 0.0])
def test_a_free_finish_coasts_into_the_line_and_beats_every_fixed_one(start_mps: float) -> None:
    problem = paper_problem(
        course=FLAT,
        boundary=ov.Boundary(start_mps, 10.0),
        objective=ov.Objective.min_energy(400.0, free_end_speed=True),
    )
    plan = ov.solve(problem, "exact")
    assert plan.problem.objective.free_end_speed
    assert plan.time_s == pytest.approx(400.0, rel=1e-9)
    assert plan.phases[-1].kind == "coast"  # easing off before the line spends the cruise's kinetic energy
    cruise = plan.phase("cruise")[0]
    end_speed = float(plan.profile["speed_mps"][-1])
    assert end_speed < float(plan.profile["speed_mps"][plan.profile["distance_m"] < cruise.end_m][-1])
    for other in (end_speed - 0.3, end_speed + 0.3, 10.0):  # the optimum is stationary in v_B: least energy
        assert plan.energy_j < fixed(problem, other).energy_j
    assert "end_speed_search" in plan.solver


@pytest.mark.slow
def test_the_exact_free_finish_agrees_with_collocation() -> None:
    problem = paper_problem(
        course=ov.maronski1994_fig2(10_000.0, 150.0),
        boundary=ov.Boundary(PAPER_START_MPS, 10.0),
        objective=ov.Objective.min_energy(1000.0, free_end_speed=True),
    )
    exact = ov.solve(problem, "exact")
    collocation = ov.solve(problem, "collocation")
    assert exact.energy_j == pytest.approx(collocation.energy_j, rel=2e-3)
    assert exact.energy_j <= collocation.energy_j * (1.0 + 1e-6)
    assert float(exact.profile["speed_mps"][-1]) == pytest.approx(float(collocation.profile["speed_mps"][-1]), abs=0.3)


def test_no_finishing_speed_with_a_plan_is_no_proof_of_infeasibility() -> None:
    """Problem 2 for 1 kJ on the 0.46 km garmin-fenix-5 recording (descending 1 m), as ``optivelo plan`` reads it.

    Every fixed finish the search tried was refused, the fastest ones as needing more energy than
    a ride arriving at their ``v_B``; the free finish was refused with the last one's bound, 11.7 kJ,
    from ``method="exact"``. The collocation engine plans the kilojoule.
    """
    imported = import_course(Path(__file__).resolve().parents[2] / "data" / "corpus" / "garmin-fenix-5-bike.fit")
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    problem = planning.build_problem(imported, rider, ov.Objective.min_time(1000.0))
    assert problem.objective.free_end_speed
    with pytest.raises(ov.NotAdmissibleError, match="no finishing speed between"):
        ov.solve(problem, "exact")
    plan = ov.solve(problem, "auto")
    assert plan.energy_j == pytest.approx(1000.0, rel=1e-6)
    assert "no finishing speed between" in plan.solver["auto_reason"]


def test_a_time_slower_than_the_floor_all_the_way_is_still_proved_infeasible() -> None:
    problem = paper_problem(course=FLAT, boundary=ov.Boundary(PAPER_START_MPS, 10.0),
                            objective=ov.Objective.min_energy(4000.0 / (4.0 / 3.6), free_end_speed=True))  # fmt: skip
    with pytest.raises(ov.InfeasibleError, match="longer than the slowest admissible ride"):
        ov.solve(problem, "exact")
