"""The laws that hold a speed profile: ridden through eq. (8) they give back the speed they hold."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from optivelo.model.problem import Problem
from optivelo.ride.holding import holding_laws
from optivelo.ride.resimulate import resimulate
from optivelo.ride.simulate import PowerProgram, ProgramSegment

MASS_KG = 80.0


def rolling_windy() -> Problem:
    """A rolling course (grades to 2 %), a wind on a varying heading, a varying drag."""
    x = np.linspace(0.0, 3_000.0, 31)
    course = ov.Course(
        x, ov.Field.from_samples(x, 8.0 * np.sin(x / 500.0)), ov.Field.from_samples(x, 40.0 * np.cos(x / 800.0)), "r"
    )
    return Problem(
        course,
        ov.Rider(MASS_KG, 900.0, brake_deceleration_mps2=3.0),
        ov.Resistance(ov.Field.from_samples(x, 0.17 + 0.02 * np.sin(x / 300.0)), ov.Field.constant(4.0)),
        ov.Boundary(9.0, 9.0),
        ov.Objective.min_energy(400.0),
        wind=ov.Wind.vector(2.0, 30.0),
    )


def test_the_point_and_array_forms_agree() -> None:
    problem = rolling_windy()
    nodes = np.linspace(0.0, 3_000.0, 61)
    setting, brake = holding_laws(problem, nodes, 9.0 + 0.8 * np.sin(nodes / 250.0), 240.0)
    x = np.linspace(0.0, 3_000.0, 997)
    np.testing.assert_allclose(setting.array(x), [setting(s) for s in x], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(brake.array(x), [brake(s) for s in x], rtol=1e-12, atol=1e-12)


def test_a_constant_speed_on_the_flat_in_still_air_is_held_by_the_closed_form_setting() -> None:
    """eta = (d v^2 + F) v / N on a flat course with a uniform resistance."""
    problem = Problem(
        ov.Course.from_samples([0.0, 1_000.0], [0.0, 0.0]),
        ov.Rider(MASS_KG, 900.0),
        ov.Resistance.constant(0.2, 4.0),
        ov.Boundary(10.0, 10.0),
        ov.Objective.min_energy(100.0),
    )
    nodes = np.linspace(0.0, 1_000.0, 11)
    setting, _ = holding_laws(problem, nodes, np.full(nodes.size, 10.0), 0.0)
    assert setting.array(np.array([3.0, 555.0]))[1] == pytest.approx((0.2 * 100.0 + 4.0) * 10.0 / 900.0, rel=1e-13)


def test_riding_the_setting_law_gives_back_the_speed_it_holds() -> None:
    problem = rolling_windy()
    nodes = np.linspace(0.0, 3_000.0, 151)
    speed = 9.0 + 0.8 * np.sin(nodes / 250.0)
    setting, _ = holding_laws(problem, nodes, speed, 0.0)
    samples = setting.array(nodes)
    assert samples.min() > 0.0  # held by pushing throughout, never clipped
    assert samples.max() < 1.0
    program = PowerProgram((ProgramSegment(0.0, 3_000.0, nodes, samples, setting_function=setting),))
    ride = resimulate(problem, program, start_speed_mps=float(speed[0]))
    np.testing.assert_allclose(ride.speed_mps, speed, rtol=0.0, atol=1e-8)


def test_riding_the_brake_law_down_a_descent_holds_the_speed() -> None:
    """Coasting down 6 % at 12 m/s needs the brakes: the brake law holds the speed there."""
    x = np.array([0.0, 500.0])
    problem = Problem(
        ov.Course.from_samples(x, [30.0, 0.0]),
        ov.Rider(MASS_KG, 900.0, brake_deceleration_mps2=3.0),
        ov.Resistance.constant(0.2, 4.0),
        ov.Boundary(12.0, 12.0),
        ov.Objective.min_energy(60.0),
    )
    nodes = np.linspace(0.0, 500.0, 26)
    speed = np.full(nodes.size, 12.0)
    _, brake = holding_laws(problem, nodes, speed, 240.0)
    forces = brake.array(nodes)
    expected = MASS_KG * 9.81 * 0.06 - 0.2 * 144.0 - 4.0  # gravity less drag and rolling resistance [N]
    np.testing.assert_allclose(forces, expected, rtol=1e-9)
    segment = ProgramSegment(0.0, 500.0, nodes, np.zeros(nodes.size), brake_force_n=forces, brake_function=brake)
    ride = resimulate(problem, PowerProgram((segment,)))
    np.testing.assert_allclose(ride.speed_mps, speed, rtol=0.0, atol=1e-9)
    assert ride.energy_j[-1] == 0.0
