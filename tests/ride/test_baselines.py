"""What pacing buys: the plan against constant power and constant speed, each checked by an independent integration."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import optivelo as ov
from optivelo.ride.baselines import pacing_summary, with_baselines
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_MAX_POWER_W, PAPER_ROLLING_N, PAPER_START_MPS, paper_problem

MASS_KG = 750.0 / 9.81
GRAVITY = 9.81
LENGTH_M, VALLEY_M, TIME_S = 10_000.0, 150.0, 1000.0
AVERAGE_MPS = LENGTH_M / TIME_S


@pytest.fixture(scope="module")
def plan() -> ov.Plan:
    """The Fig. 2 cosine valley shortened to 10 km (4.7 % at its steepest), finishing at the average speed."""
    problem = paper_problem(
        course=ov.maronski1994_fig2(LENGTH_M, VALLEY_M),
        boundary=ov.Boundary(PAPER_START_MPS, AVERAGE_MPS),
        objective=ov.Objective.min_energy(TIME_S),
    )
    return with_baselines(ov.solve(problem, "exact"))


def fig2_grade(x: float) -> float:
    """h'(x) of the course: h = (h_m / 2) (cos(2 pi x / L) - 1) [m]."""
    k = 2.0 * np.pi / LENGTH_M
    return -0.5 * VALLEY_M * k * np.sin(k * x)


def reference_ride(power_w: float | None, speed_mps: float | None) -> tuple[float, float, float]:
    """Time [s], energy [J] and peak power [W] by solve_ivp in time on the course.

    At a constant power from 5 km/h, or at a constant speed (power R v where positive, braking the rest).
    """

    def resistance(x: float, v: float) -> float:
        return PAPER_DRAG_KG_PER_M * v**2 + PAPER_ROLLING_N + MASS_KG * GRAVITY * fig2_grade(x)

    def rate(t: float, y: np.ndarray) -> list[float]:  # (x, v, E, peak)
        x, v = y[0], y[1]
        if power_w is not None:
            return [v, (min(power_w, PAPER_MAX_POWER_W) / v - resistance(x, v)) / MASS_KG, power_w, 0.0]
        return [v, 0.0, max(resistance(x, v) * v, 0.0), 0.0]

    def finish(t: float, y: np.ndarray) -> float:
        return y[0] - LENGTH_M

    finish.terminal = True  # type: ignore[attr-defined]
    start = PAPER_START_MPS if power_w is not None else speed_mps
    result = solve_ivp(rate, (0.0, 20_000.0), [0.0, start, 0.0, 0.0], events=finish, rtol=1e-11, atol=1e-9,
                       method="DOP853", dense_output=True)  # fmt: skip
    time_s = float(result.t_events[0][0])
    energy = float(result.y_events[0][0][2])
    if power_w is not None:
        return time_s, energy, power_w
    x = np.linspace(0.0, LENGTH_M, 10_001)
    assert speed_mps is not None
    peak = float(np.max([max(resistance(s, speed_mps) * speed_mps, 0.0) for s in x]))
    return time_s, energy + 0.5 * MASS_KG * (speed_mps**2 - PAPER_START_MPS**2), peak


def test_the_plan_beats_constant_power_and_constant_speed(plan: ov.Plan) -> None:
    power = plan.baselines["constant_power"]
    speed = plan.baselines["constant_speed"]
    assert power["energy_j"] == pytest.approx(plan.energy_j, rel=1e-7)  # the same energy (Problem 2 sense) ...
    assert power["time_s"] > plan.time_s + 10.0  # ... takes longer at constant power
    assert speed["time_s"] == pytest.approx(plan.time_s, rel=1e-9)  # the same time ...
    assert speed["energy_j"] > plan.energy_j + 1000.0  # ... costs more at constant speed
    climb = plan.profile["distance_m"] > LENGTH_M / 2.0  # the plan's steady climb power (after the start arc)
    assert speed["peak_power_w"] > float(np.median(plan.profile["power_w"][climb]))


def test_the_baselines_match_an_independent_integration(plan: ov.Plan) -> None:
    power = plan.baselines["constant_power"]
    time_s, energy_j, _ = reference_ride(power["power_w"], None)
    assert power["time_s"] == pytest.approx(time_s, rel=1e-6)
    assert power["energy_j"] == pytest.approx(energy_j, rel=1e-6)
    speed = plan.baselines["constant_speed"]
    assert speed["speed_mps"] == pytest.approx(AVERAGE_MPS, rel=1e-12)
    time_s, energy_j, peak_w = reference_ride(None, speed["speed_mps"])
    assert speed["time_s"] == pytest.approx(time_s, rel=1e-6)
    assert speed["energy_j"] == pytest.approx(energy_j, rel=1e-5)
    assert speed["peak_power_w"] == pytest.approx(peak_w, rel=1e-4)


def test_the_baselines_are_in_the_json_and_the_summary(plan: ov.Plan) -> None:
    data = plan.to_dict()["baselines"]
    assert set(data) == {"constant_power", "constant_speed"}
    for name in data:
        assert {"power_w", "speed_mps", "time_s", "energy_j"} <= set(data[name])
    text = pacing_summary(plan)
    saved = plan.baselines["constant_power"]["time_s"] - plan.time_s
    assert f"-> optimal 0:16:40.0, {saved:.1f} s saved" in text
    assert "constant speed 36.0 km/h (same time)" in text


def test_a_critical_power_rider_s_constant_power_empties_w_prime() -> None:
    rider = ov.Rider(MASS_KG, PAPER_MAX_POWER_W, critical_power_w=250.0, w_prime_j=15_000.0)
    course = ov.maronski1994_fig2(LENGTH_M, VALLEY_M)
    problem = paper_problem(course=course, rider=rider, objective=ov.Objective.min_time(free_end_speed=True))
    from optivelo.ride.baselines import constant_power_to_empty_w_prime

    baseline = constant_power_to_empty_w_prime(problem)
    assert baseline.power_w is not None
    assert baseline.power_w > 250.0
    # Skiba's balance above CP falls linearly: W'0 = (P - CP) t at the finish
    assert (baseline.power_w - 250.0) * baseline.time_s == pytest.approx(15_000.0, rel=1e-6)
    time_s, _, _ = reference_ride(baseline.power_w, None)
    assert baseline.time_s == pytest.approx(time_s, rel=1e-6)


def test_the_report_shows_what_pacing_buys(plan: ov.Plan) -> None:
    from optivelo.outputs.report import pacing_block

    block = "\n".join(pacing_block(plan))
    assert "<h2>What pacing buys</h2>" in block
    saved = plan.baselines["constant_power"]["time_s"] - plan.time_s
    assert f"{saved:.1f} s saved" in block
    assert pacing_block(dataclasses.replace(plan, baselines={})) == []


@pytest.mark.parametrize("guess_w", [180.0, 320.0], ids=["below", "above"])
def test_the_constant_power_for_an_energy_is_found_from_a_guess_on_either_side(guess_w: float) -> None:
    from optivelo.ride.baselines import constant_power_for_energy, constant_power_ride

    problem = paper_problem(course=ov.maronski1994_fig2(LENGTH_M, VALLEY_M), boundary=ov.Boundary(0.0, AVERAGE_MPS))
    spent = constant_power_ride(problem, 250.0)[0]  # from standing
    found = constant_power_for_energy(problem, spent.energy_j, guess_w)
    assert found is not None
    assert found.power_w == pytest.approx(250.0, rel=1e-8)
    assert found.energy_j == pytest.approx(spent.energy_j, rel=1e-9)
    assert found.time_s == pytest.approx(spent.time_s, rel=1e-8)


@pytest.mark.parametrize("power_w", [120.0, 250.0])
def test_the_search_for_the_constant_power_never_rides_far_below_it(power_w: float) -> None:
    """From a guess three times the root (a plan's average power far above it), no ride below half the root.

    Far below the root the rider crawls up the climbs, where each ride is slow to
    integrate; the earlier doubling steps rode 0.16 of the root here.
    """
    from optivelo.ride import baselines

    problem = paper_problem(course=ov.maronski1994_fig2(LENGTH_M, VALLEY_M), boundary=ov.Boundary(0.0, AVERAGE_MPS))
    spent = baselines.constant_power_ride(problem, power_w)[0]
    ridden: list[float] = []
    ride = baselines.constant_power_ride

    def recorded(problem: ov.Problem, power: float, rule: str = "given") -> tuple[baselines.Baseline, np.ndarray]:
        ridden.append(power)
        return ride(problem, power, rule)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(baselines, "constant_power_ride", recorded)
        found = baselines.constant_power_for_energy(problem, spent.energy_j, 3.0 * power_w)
    assert found is not None
    assert found.power_w == pytest.approx(power_w, rel=1e-8)
    assert min(ridden) >= 0.5 * power_w
