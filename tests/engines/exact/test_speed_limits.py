"""Speed limits (paper, eq. 29) in the exact engine: kept where they do not bind, limit phases where they do.

The limit phases themselves are tested in ``test_limits_exact.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import optivelo as ov
from optivelo.studies.examples import maronski1994_fig3_problem


def limited(problem: ov.Problem, limit_mps: float, start_m: float, end_m: float) -> ov.Problem:
    """The problem with a speed limit of ``limit_mps`` between two distances (and 30 m/s elsewhere)."""
    x = problem.course.distance_m
    limit = np.where((x >= start_m) & (x <= end_m), limit_mps, 30.0)
    course = dataclasses.replace(problem.course, speed_limit_mps=ov.Field.from_samples(x, limit))
    return dataclasses.replace(problem, course=course)


@pytest.fixture(scope="module")
def paper() -> ov.Problem:
    return maronski1994_fig3_problem()


def test_a_limit_above_the_ride_changes_nothing(paper: ov.Problem) -> None:
    free = ov.solve(paper, "exact")
    kept = ov.solve(limited(paper, 12.0, 10_000.0, 20_000.0), "exact")  # cruise 11.1 m/s
    assert kept.energy_j == pytest.approx(free.energy_j, rel=1e-12)
    assert [p.kind for p in kept.phases] == [p.kind for p in free.phases]
    assert np.all(kept.profile["speed_mps"] <= kept.profile["speed_limit_mps"])


def test_a_binding_limit_on_a_descent_without_brakes_is_refused_by_the_exact_engine(paper: ov.Problem) -> None:
    """Holding 9 m/s on the Fig. 3 descent (10-13.4 km) needs brakes, which the paper's rider has not."""
    with pytest.raises(ov.NotAdmissibleError, match=r"course\.speed_limit_mps.*brake force"):
        ov.solve(limited(paper, 9.0, 10_000.0, 20_000.0), "exact")


@pytest.mark.parametrize(
    ("limit_mps", "start_m", "where"), [(0.5, 0.0, "floor"), (10.0, 39_000.0, "finish speed")]
)
def test_a_limit_below_the_boundary_speeds_names_the_key(
    paper: ov.Problem, limit_mps: float, start_m: float, where: str
) -> None:
    with pytest.raises(ov.InputError, match=where) as error:
        limited(paper, limit_mps, start_m, 40_000.0)
    assert error.value.field == "course.speed_limit_mps"


def test_auto_plans_a_binding_limit_with_the_exact_engine(paper: ov.Problem) -> None:
    problem = limited(dataclasses.replace(paper, rider=dataclasses.replace(paper.rider, brake_deceleration_mps2=3.0)),
                      9.0, 10_000.0, 20_000.0)  # fmt: skip
    plan = ov.solve(problem, "auto")
    assert plan.solver["method"] == "exact"
    assert np.all(plan.profile["speed_mps"] <= plan.profile["speed_limit_mps"] + 1e-6)
    assert plan.phase("limit")
    free = ov.solve(paper, "exact")
    assert plan.energy_j > free.energy_j  # the limit costs energy for the same time
