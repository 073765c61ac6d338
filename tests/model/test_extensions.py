"""The model beyond the paper's data: brakes, a rolling force growing with speed (eq. 28), a table N(v)."""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from optivelo.engines.exact.cruise import cruise_speed
from optivelo.model.rider import PowerTable
from optivelo.ride.plan import profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment, simulate

PAPER = {
    "course": {"builtin": "maronski1994-fig2", "resolution_m": 1000},
    "rider": {"weight_n": 750, "max_power_w": 906},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
    "boundary": {"start_speed_mps": 1.389, "end_speed_mps": 15.278},
    "objective": {"kind": "min-energy", "time_s": 3600},
}


def flat_problem(**rider: float) -> ov.Problem:
    return ov.Problem(
        ov.Course.from_samples([0.0, 500.0], [0.0, 0.0]),
        ov.Rider(80.0, 500.0, **rider),  # type: ignore[arg-type]
        ov.Resistance(ov.Field.constant(1e-12), ov.Field.constant(4.0)),
        ov.Boundary(10.0, 5.0),
        ov.Objective.min_energy(60.0),
    )


def test_a_constant_brake_force_decelerates_as_work_and_energy_say() -> None:
    """Coasting with a brake force B on the flat (no drag): v^2 = v_0^2 - 2 (B + F) x / m."""
    problem = flat_problem(brake_deceleration_mps2=3.0)
    x = np.linspace(0.0, 10.0, 11)
    program = PowerProgram((ProgramSegment(0.0, 10.0, x, np.zeros_like(x), brake_force_n=np.full(x.shape, 100.0)),))
    ride = simulate(problem, program)
    expected = np.sqrt(10.0**2 - 2.0 * (100.0 + 4.0) * x / 80.0)
    assert np.max(np.abs(ride.speed_mps - expected)) < 1e-8
    assert ride.energy_j[-1] == 0.0  # the brakes' work is not the rider's


def test_brake_forces_must_be_non_negative() -> None:
    x = np.array([0.0, 1.0])
    with pytest.raises(ov.InputError, match="brake_force_n"):
        ProgramSegment(0.0, 1.0, x, np.zeros(2), brake_force_n=np.array([0.0, -1.0]))


def test_brake_work_closes_the_energy_split() -> None:
    """The profile's brake work is what the brakes took: 0.5 m (v_0^2 - v^2) - F x on the flat."""
    problem = flat_problem(brake_deceleration_mps2=3.0)
    x = np.linspace(0.0, 10.0, 11)
    brake = np.full(x.shape, 100.0)
    ride = simulate(problem, PowerProgram((ProgramSegment(0.0, 10.0, x, np.zeros_like(x), brake_force_n=brake),)))
    table = np.vstack(
        [x, ride.speed_mps, ride.time_s, ride.energy_j, ride.drag_work_j, ride.rolling_work_j, 0 * x, 0 * x]
    )
    profile = profile_from_table(problem, table, brake)
    assert profile["brake_work_j"] == pytest.approx(100.0 * x, abs=1e-6)


@pytest.mark.parametrize("value", [0.0, -1.0, 11.0, float("nan")])
def test_bad_brake_deceleration_names_the_key(value: float) -> None:
    with pytest.raises(ov.InputError, match=r"rider\.brake_deceleration_mps2"):
        ov.Rider(80.0, 500.0, brake_deceleration_mps2=value)


def test_rolling_force_growing_with_speed_enters_the_cruise_condition() -> None:
    """Eq. (28) in still air: 2 d v^3 + F_1 v^2 = lambda, whatever the slope."""
    d, f1, multiplier = 0.189, 0.5, 600.0
    problem = ov.load_scenario(
        {**PAPER, "resistance": {**PAPER["resistance"], "rolling_force_speed_slope_n_s_per_m": f1}}
    )
    assert problem.is_uniform  # constant d, F_0, F_1: corollary 2 still holds
    v = cruise_speed(problem, problem.inputs(problem.course.distance_m), multiplier)
    assert np.max(np.abs(2.0 * d * v**3 + f1 * v**2 - multiplier)) < 1e-9 * multiplier
    paper = ov.load_scenario(PAPER)
    without = cruise_speed(paper, paper.inputs(paper.course.distance_m), multiplier)
    assert np.all(v < without)  # a resistance that grows with speed lowers the cruise


def test_rolling_force_at_speed_in_the_forces() -> None:
    problem = ov.load_scenario(
        {**PAPER, "resistance": {**PAPER["resistance"], "rolling_force_speed_slope_n_s_per_m": 0.25}}
    )
    inputs = problem.inputs(np.array([100.0, 200.0]))
    _, rolling, _ = problem.forces(inputs, np.array([10.0, 20.0]))
    assert rolling.tolist() == pytest.approx([5.0 + 2.5, 5.0 + 5.0])
    assert problem.point_forces(100.0, 10.0)[1] == pytest.approx(7.5)
    assert problem.point_resistance_speed_derivative(100.0, 10.0) == pytest.approx(
        float(problem.resistance_speed_derivative(inputs, np.array([10.0, 10.0]))[0])
    )


def test_negative_rolling_slope_is_refused() -> None:
    with pytest.raises(ov.InputError, match=r"resistance\.rolling_force_speed_slope_n_s_per_m"):
        ov.load_scenario({**PAPER, "resistance": {**PAPER["resistance"], "rolling_force_speed_slope_n_s_per_m": -1}})


@pytest.mark.parametrize(
    "table",
    [
        {"speed_mps": [0.0, 10.0, 20.0], "power_w": [700.0, 906.0, 800.0]},
        [[0.0, 700.0], [10.0, 906.0], [20.0, 800.0]],
    ],
)
def test_power_table_in_a_scenario(table: object) -> None:
    problem = ov.load_scenario({**PAPER, "rider": {"weight_n": 750, "max_power_w": table}})
    power = problem.rider.max_power(np.array([0.0, 5.0, 10.0, 20.0, 30.0]))
    assert power[[0, 2, 3, 4]].tolist() == [700.0, 906.0, 800.0, 800.0]  # the samples, held beyond the ends
    assert 700.0 < power[1] < 906.0  # monotone between samples


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"speed_mps": [0.0, 10.0], "power_w": [700.0]}, "as many powers as speeds"),
        ({"speed_mps": [10.0, 0.0], "power_w": [700.0, 800.0]}, "strictly increasing"),
        ({"speed_mps": [0.0, 10.0], "power_w": [700.0, -1.0]}, "positive powers"),
        ({"speed_mps": [0.0, 10.0]}, "exactly the keys"),
        ([[0.0, 700.0], [10.0]], "pairs"),
    ],
)
def test_bad_power_tables_name_the_key(table: object, message: str) -> None:
    with pytest.raises(ov.InputError, match=message) as error:
        ov.load_scenario({**PAPER, "rider": {"weight_n": 750, "max_power_w": table}})
    assert error.value.field == "rider.max_power_w"


def test_power_table_equals_its_function() -> None:
    table = PowerTable.from_samples([0.0, 10.0, 20.0], [700.0, 906.0, 800.0])
    rider = ov.Rider(76.45, table)
    assert rider.max_power_at(10.0) == 906.0
    assert rider.max_power_slope_at(10.0) == pytest.approx(0.0, abs=1.0)  # the peak: PCHIP is flat there
