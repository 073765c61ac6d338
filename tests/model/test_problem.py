"""The problem (``optivelo.model.problem``): its parts' validation and the model evaluated along the course."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import optivelo as ov
from optivelo.model.problem import DEFAULT_MIN_SPEED_MPS, CourseInputs, check_gravity
from optivelo.model.resistance import Resistance
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N, PAPER_WEIGHT_N, paper_problem


def _varied_problem() -> ov.Problem:
    """Fig. 2's route on a circle with a wind vector, a varying d(x) and F = F_0 + F_1 v."""
    lap_m = 4000.0
    course = dataclasses.replace(
        ov.maronski1994_fig2(length_m=lap_m, hill_height_m=40.0, resolution_m=20.0),
        heading_deg=ov.Field.from_function(lambda x: 360.0 * x / lap_m, lambda x: np.full(np.shape(x), 0.09)),
    )
    resistance = Resistance(
        ov.Field.from_samples([0.0, 2000.0, 4000.0], [0.18, 0.21, 0.17]),
        ov.Field.constant(4.0),
        ov.Field.constant(0.3),
    )
    return paper_problem(course=course, resistance=resistance, wind=ov.Wind.vector(3.0, 200.0))


def test_inputs_on_the_papers_route() -> None:
    """Fig. 2: h = h_m/2 (cos(2 pi x / x_B) - 1), h' its derivative; d and F constant, still air."""
    problem = paper_problem()
    x = np.linspace(0.0, 40_000.0, 81)
    inputs = problem.inputs(x)
    k = 2 * math.pi / 40_000.0
    assert isinstance(inputs, CourseInputs)
    assert_allclose(inputs.elevation_m, 200.0 * (np.cos(k * x) - 1.0), atol=1e-9)
    assert_allclose(inputs.grade, -200.0 * k * np.sin(k * x), atol=1e-15)
    assert_allclose(inputs.drag_coefficient_kg_per_m, PAPER_DRAG_KG_PER_M)
    assert_allclose(inputs.rolling_force_n, PAPER_ROLLING_N)
    assert_allclose(inputs.wind_tail_mps, 0.0)
    assert_allclose(inputs.wind_cross_mps, 0.0)
    assert problem.is_uniform


def test_forces_are_eq_13_term_by_term() -> None:
    """Drag d v^2, rolling F, weight m g h'(x) (G = m g = 750 N, the paper's data)."""
    problem = paper_problem()
    x = np.array([5_000.0, 10_000.0, 30_000.0])
    v = np.array([9.0, 11.0, 13.0])
    inputs = problem.inputs(x)
    drag, rolling, weight = problem.forces(inputs, v)
    assert_allclose(drag, PAPER_DRAG_KG_PER_M * v**2, rtol=1e-14)
    assert_allclose(rolling, PAPER_ROLLING_N)
    assert_allclose(weight, PAPER_WEIGHT_N * inputs.grade, rtol=1e-12)
    assert_allclose(problem.resistance_n(inputs, v), drag + rolling + weight, rtol=1e-14)
    assert_allclose(problem.resistance_speed_derivative(inputs, v), 2 * PAPER_DRAG_KG_PER_M * v, rtol=1e-14)


def test_point_and_array_evaluations_agree_with_wind_and_varying_fields() -> None:
    """The integrators' float path and the engines' array path give the same R and dR/dv."""
    problem = _varied_problem()
    assert not problem.is_uniform
    x = np.linspace(0.0, 4000.0, 23)
    v = np.linspace(6.0, 15.0, 23)
    inputs = problem.inputs(x)
    drag, rolling, weight = problem.forces(inputs, v)
    slope = problem.resistance_speed_derivative(inputs, v)
    for i, (s, speed) in enumerate(zip(x.tolist(), v.tolist(), strict=True)):
        point = problem.point_resistance(s, speed)
        assert point[0] == pytest.approx(drag[i], rel=1e-12, abs=1e-12)
        assert point[1] == pytest.approx(rolling[i], rel=1e-12)
        assert point[2] == pytest.approx(weight[i], rel=1e-10, abs=1e-10)
        assert point[3] == pytest.approx(slope[i], rel=1e-12)
        assert problem.point_forces(s, speed) == pytest.approx(point[:3])
        assert problem.point_resistance_speed_derivative(s, speed) == pytest.approx(point[3])


def test_resistance_speed_derivative_is_the_derivative() -> None:
    problem = _varied_problem()
    x = np.linspace(0.0, 4000.0, 11)
    v = np.full(x.shape, 10.0)
    inputs = problem.inputs(x)
    h = 1e-5
    numeric = (problem.resistance_n(inputs, v + h) - problem.resistance_n(inputs, v - h)) / (2 * h)
    assert_allclose(problem.resistance_speed_derivative(inputs, v), numeric, rtol=1e-7)


def test_rolling_slope_adds_f1_v() -> None:
    """Eq. 28: F(x, v) = F_0 + F_1 v."""
    problem = _varied_problem()
    inputs = problem.inputs(np.array([100.0, 3000.0]))
    _, rolling, _ = problem.forces(inputs, np.array([10.0, 12.0]))
    assert_allclose(rolling, [4.0 + 3.0, 4.0 + 3.6])


def test_head_and_tail_wind_change_the_drag_but_not_the_rest() -> None:
    still = paper_problem()
    x, v = np.array([20_000.0]), np.array([11.0])
    for wind, sign in ((-3.0, 1.0), (3.0, -1.0)):
        windy = paper_problem(wind=ov.Wind.along(wind))
        d_still, r_still, w_still = still.forces(still.inputs(x), v)
        d_wind, r_wind, w_wind = windy.forces(windy.inputs(x), v)
        assert sign * (d_wind - d_still)[0] > 0.0
        assert_allclose(d_wind, PAPER_DRAG_KG_PER_M * (v - wind) ** 2)
        assert_allclose(r_wind, r_still)
        assert_allclose(w_wind, w_still)


def test_boundary_floor_defaults_to_the_papers_5_km_h_or_the_lower_speed() -> None:
    assert ov.Boundary(10.0, 12.0).floor_mps == pytest.approx(DEFAULT_MIN_SPEED_MPS)
    assert pytest.approx(5.0 / 3.6) == DEFAULT_MIN_SPEED_MPS
    assert ov.Boundary(1.0, 12.0).floor_mps == 1.0
    assert ov.Boundary(10.0, 12.0, min_speed_mps=2.0).floor_mps == 2.0


def test_a_new_start_or_finish_below_the_floor_lowers_it_to_that_speed() -> None:
    standing = ov.Boundary(0.0, 12.0, min_speed_mps=2.0)
    hair = 2.0 * (1.0 - 1e-12)
    with pytest.raises(ov.InputError, match=r"boundary\.min_speed_mps"):
        ov.Boundary(hair, 12.0, min_speed_mps=2.0)  # the floor left as it was
    assert standing.with_start(hair) == ov.Boundary(hair, 12.0, min_speed_mps=hair)
    assert standing.with_start(3.0) == ov.Boundary(3.0, 12.0, min_speed_mps=2.0)
    rolling = ov.Boundary(10.0, 12.0, min_speed_mps=2.0)
    assert rolling.with_finish(hair) == ov.Boundary(10.0, hair, min_speed_mps=hair)
    assert rolling.with_finish(7.0) == ov.Boundary(10.0, 7.0, min_speed_mps=2.0)
    default = ov.Boundary(10.0, 12.0)  # the paper's 5 km/h floor, set when built
    assert default.with_finish(9.0).floor_mps == pytest.approx(DEFAULT_MIN_SPEED_MPS)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"start_speed_mps": -0.1, "end_speed_mps": 5.0}, "boundary.start_speed_mps"),
        ({"start_speed_mps": 5.0, "end_speed_mps": math.nan}, "boundary.end_speed_mps"),
        ({"start_speed_mps": 5.0, "end_speed_mps": 6.0, "min_speed_mps": 5.5}, "boundary.min_speed_mps"),
    ],
)
def test_bad_boundaries_name_the_key(kwargs: dict[str, float], key: str) -> None:
    with pytest.raises(ov.InputError, match=key):
        ov.Boundary(**kwargs)


def test_objectives() -> None:
    assert ov.Objective.min_energy(3600.0).target == 3600.0
    assert ov.Objective.min_time(5e5).target == 5e5
    assert ov.Objective.min_time().target == math.inf
    with pytest.raises(ov.InputError, match=r"objective\.time_s"):
        ov.Objective.min_energy(-1.0)
    with pytest.raises(ov.InputError, match=r"objective\.energy_j"):
        ov.Objective("min-time", time_s=3600.0)
    with pytest.raises(ov.InputError, match=r"objective\.kind"):
        ov.Objective("fastest")  # type: ignore[arg-type]
    with pytest.raises(ov.InputError, match=r"objective\.energy_j"):
        ov.Objective("min-energy", time_s=3600.0, energy_j=1e5)


def test_min_time_without_energy_needs_a_w_prime_rider() -> None:
    objective = ov.Objective.min_time()
    with pytest.raises(ov.InputError, match=r"objective\.energy_j"):
        objective.check_rider(ov.Rider(75.0, 900.0))
    objective.check_rider(ov.Rider(75.0, 900.0, critical_power_w=300.0, w_prime_j=20_000.0))


@pytest.mark.parametrize("gravity", [9.6, 10.0, math.nan])
def test_gravity_on_earth_only(gravity: float) -> None:
    with pytest.raises(ov.InputError, match=r"resistance\.gravity_mps2"):
        check_gravity(gravity)
    with pytest.raises(ov.InputError, match=r"resistance\.gravity_mps2"):
        dataclasses.replace(paper_problem(), gravity_mps2=gravity)


def test_speed_limit_below_a_boundary_speed_names_the_key() -> None:
    """A limit under v_B = 55 km/h at B cannot be kept (eq. 29 against eq. 9)."""
    course = dataclasses.replace(ov.maronski1994_fig2(), speed_limit_mps=ov.Field.constant(12.0))
    with pytest.raises(ov.InputError, match=r"course\.speed_limit_mps"):
        paper_problem(course=course)
    free = ov.Objective.min_energy(3600.0, free_end_speed=True)
    assert paper_problem(course=course, objective=free).course.speed_limit_mps is not None
