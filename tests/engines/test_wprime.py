"""The critical-power rider: plans that keep the balance of W' (Skiba et al. 2015) non-negative."""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import optivelo
from optivelo import (
    Boundary,
    Course,
    Field,
    InfeasibleError,
    InputError,
    NotAdmissibleError,
    Objective,
    Plan,
    Problem,
    Resistance,
    Rider,
    load_scenario,
)
from optivelo.engines.collocation import W_PRIME_RTOL, CollocationOptions, solve_collocation
from optivelo.engines.collocation import solve as collocation_solve
from optivelo.engines.collocation.options import FASTEST_COARSE_SHARE
from optivelo.model.course import uniform_grid
from optivelo.ride.simulate import PowerProgram, simulate

FloatArray = NDArray[np.float64]

MAX_POWER_W = 906.0
CRITICAL_POWER_W = 250.0
W_PRIME_J = 15_000.0
RIDER = Rider(76.45, MAX_POWER_W, critical_power_w=CRITICAL_POWER_W, w_prime_j=W_PRIME_J)
RESISTANCE = Resistance.constant(0.189, 5.0)
START_MPS = 5.0 / 3.6
OPTIONS = CollocationOptions(intervals=200, refinements=1)
"""Steps of at most 20 m (the default for a critical-power rider; 40 m on 8 km otherwise), graded to
2 cm at A, B and the switching points; one refinement."""

HILLY_GAIN_S = 30.0
"""Measured 36.8 s (855.8 s against 892.6 s at a constant 266.8 W) on the 8 km of :func:`hilly`."""


def cosine_course(length_m: float, hills: tuple[tuple[float, int], ...], name: str) -> Course:
    """Elevation ``sum a (cos(2 pi n x / L) - 1)`` [m] over ``length_m``, for ``(a [m], n)`` in ``hills``."""
    k = 2.0 * np.pi / length_m

    def elevation(x: FloatArray) -> FloatArray:
        return sum((a * (np.cos(n * k * x) - 1.0) for a, n in hills), np.zeros_like(x))

    def grade(x: FloatArray) -> FloatArray:
        return sum((-a * n * k * np.sin(n * k * x) for a, n in hills), np.zeros_like(x))

    return Course(uniform_grid(0.0, length_m, 10.0), Field.from_function(elevation, grade), Field.constant(0.0), name)


def hilly() -> Course:
    """8 km over two hills 60 m high with a smaller wave on them; grades up to 7.7 %."""
    return cosine_course(8000.0, ((30.0, 2), (8.0, 5)), "hilly")


def flat() -> Course:
    return cosine_course(2000.0, (), "flat")


def one_hill() -> Course:
    """4 km over one hill 40 m high; grades up to 3.1 %."""
    return cosine_course(4000.0, ((20.0, 1),), "one hill")


def time_trial(course: Course, rider: Rider = RIDER, objective: Objective | None = None) -> Problem:
    """From 5 km/h to a free finishing speed, as fast as the rider's W' allows."""
    return Problem(course, rider, RESISTANCE, Boundary(START_MPS, START_MPS),
                   objective or Objective.min_time(free_end_speed=True))


@pytest.fixture(scope="module")
def fastest() -> Plan:
    return solve_collocation(time_trial(hilly()), OPTIONS)


def resimulated_balance(plan: Plan) -> tuple[FloatArray, FloatArray]:
    """Distance [m] and W'_bal [J]: ``(v, t, W'_bal)`` integrated together through the plan's program.

    Independent of the engine's own check: Skiba's equation as stated, with its
    switch at CP, in distance form, by DOP853 at 5 points per program interval.
    """
    problem = plan.problem
    m = problem.rider.mass_kg
    cp, w0 = CRITICAL_POWER_W, W_PRIME_J
    state = np.array([START_MPS, 0.0, w0])
    distances, balances = [], []
    for segment in plan.program.segments:
        setting = segment.setting()

        def rate(x: float, y: FloatArray, setting: Callable[[float], float] = setting) -> list[float]:
            v, _, balance = y
            power = setting(x) * MAX_POWER_W
            drag, rolling, weight = problem.point_forces(x, v)
            recovery = -(power - cp) if power >= cp else (w0 - balance) * (cp - power) / w0
            return [(power / v - drag - rolling - weight) / (m * v), 1.0 / v, recovery / v]

        nodes = np.linspace(segment.start_m, segment.end_m, 5 * (segment.distance_m.size - 1) + 1)
        result = solve_ivp(rate, (segment.start_m, segment.end_m), state, method="DOP853", t_eval=nodes,
                           rtol=1e-10, atol=[1e-10, 1e-8, 1e-6])
        assert result.success
        distances.append(result.t)
        balances.append(result.y[2])
        state = result.y[:, -1]
    return np.concatenate(distances), np.concatenate(balances)


def best_constant_power(problem: Problem) -> tuple[float, float]:
    """The highest constant power whose W' balance stays >= 0 [W], and its time [s].

    Bracketed between CP and N and found by Brent's method (bisection where the
    secant would leave the bracket) on the lowest balance of the simulated ride.
    """

    def ride(power_w: float) -> tuple[float, float]:
        setting = power_w / MAX_POWER_W
        course = problem.course
        trajectory = simulate(problem, PowerProgram.from_samples([course.start_m, course.end_m], [setting, setting]),
                              rtol=1e-9)
        balance = problem.rider.w_prime_balance(trajectory.time_s, np.full(trajectory.time_s.shape, power_w))
        return float(balance.min()), float(trajectory.time_s[-1])

    power_w = float(brentq(lambda p: ride(p)[0], CRITICAL_POWER_W + 1.0, MAX_POWER_W, xtol=1e-6))
    return power_w, ride(power_w)[1]


@pytest.mark.slow  # collocation on the 8 km W' course: about 5 s of CPU
def test_resimulated_balance_stays_non_negative(fastest: Plan) -> None:
    distance, balance = resimulated_balance(fastest)
    assert distance[-1] == pytest.approx(8000.0)
    assert balance.min() >= -W_PRIME_RTOL * W_PRIME_J
    assert fastest.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J
    # The fastest ride leaves nothing: W' is spent by B (to what the mesh resolves).
    assert balance[-1] < 0.01 * W_PRIME_J
    profile = fastest.profile["w_prime_balance_j"]
    assert profile[0] == W_PRIME_J
    assert np.interp(fastest.profile["distance_m"], distance, balance) == pytest.approx(profile, abs=0.002 * W_PRIME_J)


@pytest.mark.slow  # collocation on the 8 km W' course: about 5 s of CPU
def test_hilly_plan_is_clearly_faster_than_the_best_constant_power(fastest: Plan) -> None:
    power_w, time_s = best_constant_power(fastest.problem)
    assert CRITICAL_POWER_W < power_w < 300.0
    assert fastest.time_s < time_s - HILLY_GAIN_S
    # It rides above CP on the climbs and below on the descents: the power is far from constant.
    power = fastest.profile["power_w"]
    assert power.max() > power_w + 100.0
    assert power.min() < CRITICAL_POWER_W - 100.0


def test_flat_plan_is_never_slower_than_the_best_constant_power() -> None:
    problem = time_trial(flat())
    plan = solve_collocation(problem, OPTIONS)
    _, time_s = best_constant_power(problem)
    assert plan.time_s <= time_s


@pytest.mark.slow  # collocation on the 8 km W' course: about 5 s of CPU
def test_plan_reports_the_balance_in_its_json(fastest: Plan) -> None:
    data = json.loads(fastest.to_json())
    assert len(data["profile"]["w_prime_balance_j"]) == len(data["profile"]["distance_m"])
    assert data["objective"] == {"kind": "min-time", "target": None}
    assert data["solver"]["method"] == "collocation"
    assert data["solver"]["w_prime"]["largest_overlap_w"] < 1.0  # the split of the power is exact where W' is left
    assert data["solver"]["w_prime"]["program_balance_error_j"] < 0.005 * W_PRIME_J
    assert "lagrange_multiplier_w" not in data["solver"]  # no energy budget: nothing to price


def test_a_first_plan_that_passes_its_check_is_the_plan_and_a_finer_mesh_agrees() -> None:
    """The default options: the coarse start, one solve on the course grid, no refined re-solve, and the time of
    half the step."""
    problem = time_trial(one_hill())
    plan = solve_collocation(problem)
    assert [sorted(solve) for solve in plan.solver["solves"]] == [
        ["coarse", "cpu_seconds", "intervals", "iterations", "seconds", "status"],
        ["cpu_seconds", "intervals", "iterations", "seconds", "status"],
    ]
    assert plan.solver["solves"][1]["intervals"] == plan.solver["intervals"]
    assert plan.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J
    finer = solve_collocation(problem, CollocationOptions(max_step_m=5.0))
    assert finer.solver["intervals"] > 1.5 * plan.solver["intervals"]
    assert plan.time_s == pytest.approx(finer.time_s, rel=1e-4)


def test_the_coarse_start_of_the_fastest_ride_leaves_its_plan_as_the_cold_solve_has_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The fastest ride's first solve warm from the coarse mesh's (a few times fewer intervals) and cold on the
    same mesh: the same time and balance of W' at B, each plan checked."""
    problem = time_trial(one_hill())
    warm = solve_collocation(problem)
    coarse, own = warm.solver["solves"]
    assert coarse["coarse"]
    assert coarse["intervals"] <= FASTEST_COARSE_SHARE * own["intervals"]
    monkeypatch.setattr(collocation_solve, "FASTEST_COARSE_SHARE", 0.0)  # no coarse mesh is coarse enough
    cold = solve_collocation(problem)
    assert [solve["intervals"] for solve in cold.solver["solves"]] == [own["intervals"]]
    assert warm.time_s == pytest.approx(cold.time_s, rel=1e-9)
    assert warm.profile["w_prime_balance_j"][-1] == pytest.approx(cold.profile["w_prime_balance_j"][-1], abs=1.0)


def test_the_program_without_the_setting_as_a_variable_rides_as_the_program_with_it() -> None:
    """A constant ``N`` given as a function of the speed keeps ``eta`` and the row of the power split; the
    same rider given ``N`` as a number has neither (``eta`` is a function of the split): the same problem,
    two programs, the same fastest ride."""
    problem = time_trial(one_hill())
    as_function = Rider(RIDER.mass_kg, lambda speed: np.full(np.shape(speed), MAX_POWER_W),
                        critical_power_w=CRITICAL_POWER_W, w_prime_j=W_PRIME_J)
    without = solve_collocation(problem)
    with_row = solve_collocation(time_trial(one_hill(), as_function))
    assert with_row.solver["intervals"] == without.solver["intervals"]
    assert without.time_s == pytest.approx(with_row.time_s, rel=1e-8)
    assert without.energy_j == pytest.approx(with_row.energy_j, rel=1e-6)
    for plan in (without, with_row):
        assert plan.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J


def test_min_energy_for_a_time_pays_for_the_limit_of_w_prime() -> None:
    """In the time of the best constant power: less energy than it, more than a rider with no W' limit."""
    power_w, target = best_constant_power(time_trial(one_hill()))
    objective = Objective.min_energy(target, free_end_speed=True)
    limited = solve_collocation(time_trial(one_hill(), objective=objective), OPTIONS)
    unlimited = solve_collocation(time_trial(one_hill(), Rider(RIDER.mass_kg, MAX_POWER_W), objective), OPTIONS)
    assert limited.time_s == pytest.approx(target, rel=1e-8)
    assert limited.verification["w_prime_balance_min_j"] >= -W_PRIME_RTOL * W_PRIME_J
    assert limited.energy_j < power_w * target
    assert limited.energy_j > unlimited.energy_j * (1.0 + 1e-3)


def test_too_short_a_time_for_the_rider_is_infeasible() -> None:
    problem = time_trial(flat(), objective=Objective.min_energy(150.0, free_end_speed=True))
    with pytest.raises(InfeasibleError, match=r"too short for rider\.critical_power_w = 250 W") as caught:
        solve_collocation(problem, OPTIONS)
    assert caught.value.limit is not None
    # The rider's fastest ride: measured 181.6 s, against 184.3 s at the best constant power; full power
    # throughout (no W' limit) would take 128.1 s, so 150 s is infeasible only for this fitness.
    assert 175.0 < caught.value.limit < 184.0


def test_exact_engine_refuses_the_critical_power_rider() -> None:
    problem = time_trial(flat(), objective=Objective.min_energy(400.0))
    with pytest.raises(NotAdmissibleError, match=r'critical-power rider.*use method = "collocation"'):
        optivelo.solve(problem, "exact")


def test_min_time_needs_an_energy_or_a_w_prime_budget() -> None:
    problem = time_trial(flat(), Rider(76.45, MAX_POWER_W), Objective.min_time())
    for method in ("exact", "collocation", "auto"):
        with pytest.raises(InputError, match=r"objective\.energy_j"):
            optivelo.solve(problem, method)


SCENARIO = {
    "course": {"builtin": "maronski1994-fig2", "length_m": 4000.0, "hill_height_m": 40.0},
    "rider": {"mass_kg": 76.45, "max_power_w": MAX_POWER_W, "critical_power_w": CRITICAL_POWER_W,
              "w_prime_j": W_PRIME_J},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
    "boundary": {"start_speed_mps": START_MPS},
    "objective": {"kind": "min-time"},
}


def test_scenario_with_a_critical_power_rider() -> None:
    problem = load_scenario(SCENARIO)
    assert problem.rider.critical_power_w == CRITICAL_POWER_W
    assert problem.rider.w_prime_j == W_PRIME_J
    assert problem.objective.free_end_speed
    assert problem.objective.energy_j is None


@pytest.mark.parametrize(
    ("section", "changes", "key"),
    [
        ("rider", {"w_prime_j": None}, "rider.critical_power_w"),
        ("rider", {"critical_power_w": 1000.0}, "rider.critical_power_w"),
        ("rider", {"w_prime_j": -1.0}, "rider.w_prime_j"),
        ("rider", {"critical_power_w": None, "w_prime_j": None}, "boundary.end_speed_mps"),
    ],
)
def test_scenario_errors_name_the_key(section: str, changes: dict[str, float | None], key: str) -> None:
    scenario = {name: dict(table) for name, table in SCENARIO.items()}
    for name, value in changes.items():
        if value is None:
            del scenario[section][name]
        else:
            scenario[section][name] = value
    with pytest.raises(InputError) as caught:
        load_scenario(scenario)
    assert key in str(caught.value)


def test_scenario_without_w_prime_needs_an_energy() -> None:
    scenario = {name: dict(table) for name, table in SCENARIO.items()}
    del scenario["rider"]["critical_power_w"], scenario["rider"]["w_prime_j"]
    scenario["boundary"]["end_speed_mps"] = 30.0 / 3.6
    with pytest.raises(InputError, match=r"objective\.energy_j"):
        load_scenario(scenario)


def test_a_rider_s_balance_of_w_prime_at_a_is_w_prime_0_unless_given() -> None:
    fresh = Rider(75.0, 900.0, critical_power_w=300.0, w_prime_j=20_000.0)
    assert fresh.w_prime_at_start_j == 20_000.0
    rider = Rider(75.0, 900.0, critical_power_w=300.0, w_prime_j=20_000.0, w_prime_start_j=10_000.0)
    # 100 s at CP - 100 W from 10 kJ: the deficit of 10 kJ shrinks by exp(-100 * 100 / 20000)
    expected = 20_000.0 - 10_000.0 * np.exp(-0.5)
    assert rider.w_prime_balance([0.0, 100.0], [200.0, 200.0]).tolist() == pytest.approx([10_000.0, expected])
    for start in (-1.0, 20_001.0, float("nan")):
        with pytest.raises(InputError, match=r"rider\.w_prime_start_j"):
            Rider(75.0, 900.0, critical_power_w=300.0, w_prime_j=20_000.0, w_prime_start_j=start)

