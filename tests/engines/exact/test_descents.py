"""A coasting descent into a corner's speed limit in the exact engine (engines/exact/descents.py).

Checked against the collocation engine, an independent method: the same phases in
the same places, and an energy the exact one matches or undercuts within the
collocation's discretisation.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import optivelo as ov
from optivelo.io.courses import import_course
from optivelo.scenario import planning

BRAKING_MPS2 = 3.0
CORNER_MPS = 11.0
EDGE810 = Path(__file__).parents[2] / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"


def corner_descent() -> ov.Problem:
    """6 km: flat, 1 km at -6 % (coasting reaches some 16 m/s), a corner of 11 m/s at its foot, flat; 30 km/h."""
    x = np.linspace(0.0, 6000.0, 601)
    grade = np.where((x > 2000.0) & (x <= 3000.0), -0.06, 0.0)
    h = 100.0 + np.concatenate(([0.0], np.cumsum(np.diff(x) * grade[1:])))
    limit = np.minimum(25.0, CORNER_MPS + 0.35 * np.abs(x - 3000.0))  # steeper than braking can follow
    course = dataclasses.replace(ov.Course.from_samples(x, h, resolution_m=10.0),
                                 speed_limit_mps=ov.Field.from_samples(x, limit))  # fmt: skip
    rider = ov.Rider(80.0, 900.0, brake_deceleration_mps2=BRAKING_MPS2)
    speed = 30.0 / 3.6
    return ov.Problem(course, rider, ov.Resistance.constant(0.18, 3.14), ov.Boundary(speed, speed),
                      ov.Objective.min_energy(6000.0 / speed))  # fmt: skip


@pytest.fixture(scope="module")
def plans() -> tuple[ov.Plan, ov.Plan]:
    problem = corner_descent()
    return ov.solve(problem, "exact"), ov.solve(problem, "collocation")


def test_the_descent_coasts_brakes_as_late_as_possible_holds_the_corner_and_coasts_back(
    plans: tuple[ov.Plan, ov.Plan],
) -> None:
    exact, _ = plans
    kinds = [phase.kind for phase in exact.phases]
    k = kinds.index("brake")
    assert kinds[k - 1 : k + 3] == ["coast", "brake", "limit", "coast"]
    assert kinds[k + 3] == "cruise"
    profile = exact.profile
    assert np.all(profile["speed_mps"] <= profile["speed_limit_mps"] + 1e-6)
    brake = exact.phases[k]
    inside = (profile["distance_m"] > brake.start_m + 1e-6) & (profile["distance_m"] < brake.end_m - 1e-6)
    assert np.all(profile["brake_force_n"][inside] == pytest.approx(80.0 * BRAKING_MPS2))  # full braking
    landing = np.searchsorted(profile["distance_m"], brake.end_m)
    assert profile["speed_mps"][landing] == pytest.approx(profile["speed_limit_mps"][landing], abs=1e-6)


def test_the_descent_agrees_with_collocation(plans: tuple[ov.Plan, ov.Plan]) -> None:
    exact, collocation = plans
    assert exact.energy_j <= collocation.energy_j * (1.0 + 1e-4)
    assert exact.energy_j == pytest.approx(collocation.energy_j, rel=1e-3)
    for kind in ("brake", "limit"):
        mine, theirs = exact.phase(kind)[0], collocation.phase(kind)[0]
        assert mine.start_m == pytest.approx(theirs.start_m, abs=2.0)
        assert mine.end_m == pytest.approx(theirs.end_m, abs=2.0)


def test_the_corner_costs_energy(plans: tuple[ov.Plan, ov.Plan]) -> None:
    """The same course without the corner: the coast runs free and the ride costs less."""
    exact, _ = plans
    problem = corner_descent()
    free = ov.solve(dataclasses.replace(problem, course=dataclasses.replace(problem.course, speed_limit_mps=None)),
                    "exact")  # fmt: skip
    assert free.energy_j < exact.energy_j
    assert free.profile["speed_mps"].max() > CORNER_MPS + 2.0


@pytest.mark.slow
def test_edge810_plans_exactly_and_agrees_with_collocation() -> None:
    """Issue 13's case: the 41 km FIT ride at 1:30:00, corners from its track, brakes at 3 m/s^2, free finish."""
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    problem = planning.build_problem(import_course(EDGE810), rider, ov.Objective.min_energy(5400.0))
    exact = ov.solve(problem, "exact")
    collocation = ov.solve(problem, "collocation")
    assert exact.solver["method"] == "exact"
    assert np.all(exact.profile["speed_mps"] <= exact.profile["speed_limit_mps"] + 1e-6)
    assert exact.phase("brake")
    assert exact.energy_j <= collocation.energy_j * (1.0 + 1e-3)
    assert exact.energy_j == pytest.approx(collocation.energy_j, rel=1e-3)


def test_a_rider_without_brakes_is_not_braked_into_the_corner() -> None:
    """Without brakes the corner is kept by coasting sooner: another structure, which the construction refuses."""
    problem = corner_descent()
    unbraked = dataclasses.replace(problem, rider=ov.Rider(80.0, 900.0))
    with pytest.raises(ov.NotAdmissibleError, match="no brakes"):
        ov.solve(unbraked, "exact")
