"""A standing start (v_A = 0): the boundary, the simulation through v = 0, the exact engine and the fastest ride."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import optivelo as ov
from optivelo.engines.fastest import solve_fastest
from optivelo.ride.simulate import PowerProgram, simulate
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_END_MPS, PAPER_MAX_POWER_W, PAPER_ROLLING_N, paper_problem

MASS_KG = 750.0 / 9.81


@pytest.fixture(scope="module")
def standing_plan() -> ov.Plan:
    return ov.solve(paper_problem(boundary=ov.Boundary(0.0, PAPER_END_MPS)), "exact")


def test_a_standing_start_is_a_valid_boundary() -> None:
    boundary = ov.Boundary(0.0, 10.0)
    assert boundary.standing_start
    assert boundary.floor_mps == pytest.approx(5.0 / 3.6)  # the floor bounds the finish, not the start
    with pytest.raises(ov.InputError, match=r"boundary\.start_speed_mps: -1 m/s is not within 0 to 40 m/s"):
        ov.Boundary(-1.0, 10.0)
    with pytest.raises(ov.InputError, match=r"boundary\.end_speed_mps: 0 m/s is not above 0"):
        ov.Boundary(5.0, 0.0)
    scenario = {
        "course": {"builtin": "maronski1994-fig2"},
        "rider": {"weight_n": 750, "max_power_w": 906},
        "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
        "boundary": {"start_speed_mps": 0, "end_speed_mps": 15},
        "objective": {"kind": "min-energy", "time_s": 3600},
    }
    assert ov.load_scenario(scenario).boundary.start_speed_mps == 0.0


def test_the_simulation_from_standing_matches_an_integration_in_time() -> None:
    """Full power from v = 0 on the flat, against an independent integration of m dv/dt = P / v - D - F in time."""
    problem = paper_problem(boundary=ov.Boundary(0.0, PAPER_END_MPS))
    course = ov.Course.from_samples([0.0, 1000.0], [0.0, 0.0])
    problem = ov.Problem(
        course, problem.rider, problem.resistance, problem.boundary, ov.Objective.min_time(free_end_speed=True)
    )
    nodes = np.array([0.0, 1.0, 10.0, 100.0, 1000.0])
    ride = simulate(problem, PowerProgram.from_samples(nodes, np.ones(nodes.size)))

    def rate(t: float, y: np.ndarray) -> list[float]:  # y = (x, kinetic energy per unit mass, energy)
        v = np.sqrt(2.0 * max(y[1], 0.0))
        return [
            v,
            (PAPER_MAX_POWER_W - (PAPER_DRAG_KG_PER_M * v**2 + PAPER_ROLLING_N) * v) / MASS_KG,
            PAPER_MAX_POWER_W,
        ]

    def passes(distance: float) -> Callable[[float, np.ndarray], float]:
        def event(t: float, y: np.ndarray) -> float:
            return y[0] - distance

        return event

    reference = solve_ivp(rate, (0.0, 600.0), [0.0, 0.0, 0.0], events=[passes(x) for x in nodes[1:]],
                          rtol=1e-12, atol=1e-12, method="LSODA")  # fmt: skip
    times = np.array([0.0] + [float(t[0]) for t in reference.t_events])
    speeds = np.array([0.0] + [float(np.sqrt(2.0 * y[0][1])) for y in reference.y_events])
    assert ride.time_s == pytest.approx(times, rel=1e-7, abs=1e-9)
    assert ride.speed_mps == pytest.approx(speeds, rel=1e-7, abs=1e-9)
    assert ride.energy_j == pytest.approx(PAPER_MAX_POWER_W * times, rel=1e-7, abs=1e-6)


def test_the_exact_plan_from_standing_starts_at_full_power(standing_plan: ov.Plan) -> None:
    plan = standing_plan
    profile = plan.profile
    assert profile["speed_mps"][0] == 0.0
    assert plan.verification["time_error_s"] < 1e-6  # re-simulated through v = 0
    first = profile["time_s"] <= 5.0
    assert np.count_nonzero(first) >= 3
    assert profile["power_w"][first] == pytest.approx(np.full(np.count_nonzero(first), PAPER_MAX_POWER_W))
    assert plan.phases[0].kind == "max-power"
    assert plan.time_s == pytest.approx(3600.0, rel=1e-9)
    rolling = paper_problem()  # the same target from 5 km/h costs less: the standing start's kinetic energy more
    assert plan.energy_j > ov.solve(rolling, "exact").energy_j


def test_the_fastest_ride_from_standing() -> None:
    problem = paper_problem(boundary=ov.Boundary(0.0, PAPER_END_MPS))
    plan = solve_fastest(problem)
    assert plan.profile["speed_mps"][0] == 0.0
    rolling = solve_fastest(paper_problem())
    assert rolling.time_s < plan.time_s < rolling.time_s + 5.0  # a few seconds lost to the start from standing
