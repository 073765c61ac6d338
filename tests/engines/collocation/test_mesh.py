"""The refined solve's mesh and start: graded at switches, its new parts ridden by their own controls.

The expectations come from closed forms: coasting on the flat against a drag
``d v^2`` and a rolling force ``F`` has ``e = v^2 / 2`` falling as
``(e_0 + F / 2d) exp(-2 d x / m) - F / 2d``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import optivelo as ov
from optivelo.engines.collocation.mesh import graded_around, refined_guess
from optivelo.engines.collocation.transcription import Solution, limit_bound_mps

MASS_KG = 80.0
DRAG_KG_PER_M = 0.2
ROLLING_N = 4.0
LENGTH_M = 200.0
START_MPS = 12.0


def coasting_kinetic(x: np.ndarray) -> np.ndarray:
    """``e(x)`` [J/kg] coasting on the flat from ``START_MPS`` (closed form)."""
    offset = ROLLING_N / (2.0 * DRAG_KG_PER_M)
    return (0.5 * START_MPS**2 + offset) * np.exp(-2.0 * DRAG_KG_PER_M * x / MASS_KG) - offset


def coasting() -> tuple[ov.Problem, Solution]:
    """A flat course coasted over two intervals of 100 m, the speeds at the nodes exact."""
    course = ov.Course(np.linspace(0.0, LENGTH_M, 21), ov.Field.constant(0.0))
    problem = ov.Problem(course, ov.Rider(MASS_KG, 600.0), ov.Resistance.constant(DRAG_KG_PER_M, ROLLING_N),
                         ov.Boundary(START_MPS, 5.0), ov.Objective.min_energy(30.0, free_end_speed=True))
    x = np.array([0.0, 100.0, LENGTH_M])
    solution = Solution(distance_m=x, speed_mps=np.sqrt(2.0 * coasting_kinetic(x)), time_s=np.zeros(3),
                        energy_j=np.zeros(3), power_setting=np.zeros(2), multiplier=0.0, iterations=0, status="")
    return problem, solution


def test_the_parts_of_a_coasting_interval_start_on_the_coasting_ride() -> None:
    """Split into 8 parts, the guess follows the closed form 20 times closer than a straight line (off by 1e-2).

    The parts' trapezoidal rule on 12.5 m steps leaves a few 1e-4 of ``e``; the line misses the curvature of the
    exponential over 100 m, some ``(2 d L / m)^2 / 8`` of it.
    """
    problem, solution = coasting()
    mesh = np.linspace(0.0, LENGTH_M, 17)
    exact = coasting_kinetic(mesh)
    guess = refined_guess(problem, solution, mesh)
    line = solution.on(mesh).kinetic
    line_error = np.max(np.abs(line - exact) / exact)
    assert line_error > 1e-2
    assert np.max(np.abs(guess.kinetic - exact) / exact) < 0.05 * line_error
    np.testing.assert_array_equal(guess.kinetic[[0, 8, 16]], 0.5 * solution.speed_mps**2)  # the old nodes kept
    np.testing.assert_array_equal(guess.power_setting, np.zeros(16))


def test_the_guess_keeps_to_a_finer_meshs_speed_limit() -> None:
    """Under a limit below the old speeds, the guess is capped, and the parts held at it push against the resistance.

    The limit falls from the start speed to 10 m/s over the first 25 m; on the flat at 10 m/s both ends, a part's
    trapezoidal rule rides it at the setting ``(d v^2 + F) v / N``.
    """
    problem, solution = coasting()
    limit = 10.0
    limit_field = ov.Field.from_samples(np.array([0.0, 25.0, LENGTH_M]), np.array([START_MPS, limit, limit]))
    course = ov.Course(problem.course.distance_m, ov.Field.constant(0.0), speed_limit_mps=limit_field)
    rider = ov.Rider(MASS_KG, 600.0, brake_deceleration_mps2=3.0)
    limited = ov.Problem(course, rider, problem.resistance, problem.boundary, problem.objective)
    braked = dataclasses.replace(solution, brake_setting=np.zeros(2), max_brake_force_n=240.0)
    mesh = np.linspace(0.0, LENGTH_M, 17)
    guess = refined_guess(limited, braked, mesh)
    bound = limit_bound_mps(limited, mesh)
    assert bound is not None
    assert np.all(guess.kinetic <= 0.5 * bound**2 + 1e-12)
    assert guess.brake_setting is not None
    held = (mesh[:-1] >= 25.0) & (np.sqrt(2.0 * coasting_kinetic(mesh[1:])) > limit)
    assert np.any(held)
    np.testing.assert_allclose(guess.power_setting[held], (DRAG_KG_PER_M * limit**2 + ROLLING_N) * limit / 600.0)
    np.testing.assert_array_equal(guess.brake_setting[held], 0.0)


def test_nodes_graded_around_a_switch_grow_from_the_first_step() -> None:
    """At a switch inside a 10 m interval: a node on it, steps 0.2, 0.3, 0.45 m ... either side, none in a sliver."""
    mesh = np.linspace(0.0, 100.0, 11)
    nodes = graded_around(mesh, 55.0, 0.2, 1.5)
    assert 55.0 in nodes
    steps = np.diff(np.sort(np.concatenate([nodes, [50.0, 60.0]])))
    assert np.all(steps > 0.1)
    right = np.diff(nodes[nodes >= 55.0])
    np.testing.assert_allclose(right[:3], [0.2, 0.3, 0.45])
