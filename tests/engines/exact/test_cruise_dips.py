"""A cruise that needs braking between two grid nodes: held by the brakes, their work left out of the rider's."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov

SPEED_MPS = 6.0


def dipped() -> ov.Problem:
    """3 km flat on a 10 m grid from 1 m samples, with an 8 m dip 0.15 m deep between the nodes at 1500 and 1510 m.

    Its down slope (to -5.9 %) needs braking at 6 m/s, its up slope less than full power;
    at the grid's nodes the grade is 0, so no steep section is found there.
    """
    x = np.arange(0.0, 3001.0, 1.0)
    h = np.where((x > 1501.0) & (x < 1509.0), -0.075 * (1.0 - np.cos(2.0 * np.pi * (x - 1501.0) / 8.0)), 0.0)
    course = ov.Course.from_samples(x, h, resolution_m=10.0)
    rider = ov.Rider(80.0, 900.0, brake_deceleration_mps2=3.0)
    return ov.Problem(course, rider, ov.Resistance.constant(0.18, 3.14), ov.Boundary(SPEED_MPS, SPEED_MPS),
                      ov.Objective.min_energy(3000.0 / SPEED_MPS))  # fmt: skip


def test_the_dip_is_between_the_nodes() -> None:
    course = dipped().course
    assert not np.any((course.distance_m > 1500.0) & (course.distance_m < 1510.0))
    assert course.grade(np.array([1500.0, 1510.0])) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert course.grade(np.linspace(1501.0, 1505.0, 41)).min() < -0.05


def test_the_cruise_brakes_through_the_dip_and_its_energy_is_the_positive_work() -> None:
    problem = dipped()
    plan = ov.solve(problem, "exact")  # verified: the clipped law without brakes missed by 0.57 s
    assert [phase.kind for phase in plan.phases] == ["cruise"]
    x = np.linspace(0.0, 3000.0, 3_000_001)  # an independent quadrature of T = R(x, V) on a 1 mm grid
    thrust = problem.resistance_n(problem.inputs(x), np.full(x.shape, SPEED_MPS))
    assert plan.energy_j == pytest.approx(np.trapezoid(np.maximum(thrust, 0.0), x), rel=1e-6)
    assert plan.profile["brake_work_j"][-1] == pytest.approx(np.trapezoid(np.maximum(-thrust, 0.0), x), rel=1e-3)
