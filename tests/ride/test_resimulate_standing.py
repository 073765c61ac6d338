"""The verification's re-simulation from a standing start (its launch in the speed, then its RK4 cells).

Checked against closed forms (quadratures of ``dx/dv`` and ``dt/dv``), against the
independent :func:`~optivelo.ride.simulate.simulate` (scipy's DOP853, the launch in
time with ``v^2`` as the state), and its compiled kernel against its plain loop.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import optivelo as ov
from optivelo.model.problem import Problem
from optivelo.model.rider import PowerTable
from optivelo.ride import resimulate as resimulate_module
from optivelo.ride.resimulate import resimulate
from optivelo.ride.simulate import LAUNCH_SPEED_MPS, PowerProgram, ProgramSegment, simulate
from optivelo.ride.verify import verify_plan
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_END_MPS, PAPER_MAX_POWER_W, PAPER_ROLLING_N, paper_problem

MASS_KG = 750.0 / 9.81


def flat_from_standing(length_m: float = 1_000.0, rolling_n: float = PAPER_ROLLING_N) -> Problem:
    """The paper's rider from standing on a flat course."""
    return paper_problem(
        course=ov.Course.from_samples([0.0, length_m], [0.0, 0.0]),
        resistance=ov.Resistance.constant(PAPER_DRAG_KG_PER_M, rolling_n),
        boundary=ov.Boundary(0.0, PAPER_END_MPS),
        objective=ov.Objective.min_time(free_end_speed=True),
    )


def hilly_windy_from_standing(max_power: float | PowerTable = PAPER_MAX_POWER_W) -> Problem:
    """A sampled rolling course (a 3.6 % climb at the start), a wind on a varying heading, a varying drag."""
    x = np.linspace(0.0, 6_000.0, 61)
    course = ov.Course(
        x,
        ov.Field.from_samples(x, 25.0 * np.sin(x / 700.0)),
        ov.Field.from_samples(x, 30.0 * np.cos(x / 900.0)),
        "rolling",
    )
    return Problem(
        course,
        ov.Rider(MASS_KG, max_power),
        ov.Resistance(ov.Field.from_samples(x, 0.18 + 0.02 * np.sin(x / 500.0)), ov.Field.constant(5.0)),
        ov.Boundary(0.0, 10.0),
        ov.Objective.min_energy(600.0),
        wind=ov.Wind.vector(3.0, 45.0),
    )


def test_full_power_from_standing_follows_the_quadrature_of_dx_dv_and_dt_dv() -> None:
    """Closed form on the flat: x(v) = int_0^v m u^2 / (N - u R(u)) du, t(v) = int_0^v m u / (N - u R(u)) du.

    Nodes inside the launch (below 1 m/s: the first micrometres and millimetres) and after it.
    """
    problem = flat_from_standing()
    nodes = np.array([0.0, 1e-6, 1e-4, 1e-3, 0.01, 0.1, 1.0, 10.0, 100.0, 1_000.0])
    ride = resimulate(problem, PowerProgram.from_samples(nodes, np.ones(nodes.size)))

    def denominator(u: float) -> float:
        return PAPER_MAX_POWER_W - u * (PAPER_DRAG_KG_PER_M * u * u + PAPER_ROLLING_N)

    def distance(v: float) -> float:
        return quad(lambda u: MASS_KG * u * u / denominator(u), 0.0, v, epsrel=1e-13, epsabs=0.0, limit=200)[0]

    terminal = brentq(denominator, 10.0, 30.0, xtol=1e-15)
    assert ride.speed_mps[0] == 0.0
    for xi, vi, ti in zip(nodes[1:], ride.speed_mps[1:], ride.time_s[1:], strict=True):
        expected_v = brentq(lambda v, xi=xi: distance(v) - xi, 0.0, terminal * (1.0 - 1e-4), xtol=1e-15)
        assert vi == pytest.approx(expected_v, rel=1e-9)
        expected_t = quad(lambda u: MASS_KG * u / denominator(u), 0.0, expected_v, epsrel=1e-13, epsabs=0.0)[0]
        assert ti == pytest.approx(expected_t, rel=1e-9)
    assert ride.speed_mps[3] < LAUNCH_SPEED_MPS < ride.speed_mps[-1]  # nodes on both sides of the launch
    assert ride.energy_j[-1] == pytest.approx(PAPER_MAX_POWER_W * ride.time_s[-1], rel=1e-10)  # E = N t


TABLE = PowerTable.from_samples([0.0, 8.0, 12.0, 20.0], [700, 900, 950, 800])


@pytest.mark.parametrize("max_power", [PAPER_MAX_POWER_W, TABLE])
def test_from_standing_the_resimulation_agrees_with_scipys_dop853_on_a_rolling_windy_course(
    max_power: float | PowerTable,
) -> None:
    problem = hilly_windy_from_standing(max_power)
    x = np.concatenate([[0.0, 0.002, 0.05, 1.0], np.linspace(10.0, 6_000.0, 300)])
    program = PowerProgram.from_samples(x, np.clip(0.6 + 0.4 * np.sin(x / 400.0), 0.0, 1.0), breaks_m=(3_000.0,))
    ours = resimulate(problem, program)
    theirs = simulate(problem, program, rtol=1e-13)
    assert ours.stalled_at_m is None
    assert np.array_equal(ours.distance_m, theirs.distance_m)
    # DOP853 steps across the kinks of the sampled fields' slopes (see test_resimulate); its launch is located
    # by a root of its dense output (measured: some 1e-5 m/s off the quadrature at the first micrometre)
    assert np.max(np.abs(ours.speed_mps - theirs.speed_mps)) < 5e-6
    for name in ("time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        assert getattr(ours, name)[-1] == pytest.approx(getattr(theirs, name)[-1], rel=1e-8)


def test_fig3_from_standing_the_resimulation_agrees_with_scipys_dop853() -> None:
    """The Fig. 3 course from standing: full power off the line, a constant setting, full power at the end."""
    problem = paper_problem(boundary=ov.Boundary(0.0, PAPER_END_MPS))
    x = problem.course.distance_m
    setting = np.where((x < 300.0) | (x > 39_800.0), 1.0, 0.35)
    program = PowerProgram.from_samples(x, setting, breaks_m=(300.0, 39_800.0))
    ours = resimulate(problem, program)
    theirs = simulate(problem, program, rtol=1e-13)
    assert ours.speed_mps[0] == 0.0
    assert np.max(np.abs(ours.speed_mps - theirs.speed_mps)) < 1e-6
    for name in ("time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        assert getattr(ours, name)[-1] == pytest.approx(getattr(theirs, name)[-1], rel=1e-8)


def test_the_launch_uses_neither_scipy_nor_the_python_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = hilly_windy_from_standing()
    x = np.linspace(0.0, 6_000.0, 61)
    program = PowerProgram.from_samples(x, np.full(x.shape, 0.8))
    expected = simulate(problem, program, rtol=1e-13)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the verification must ride with its own integrator")

    monkeypatch.setattr(resimulate_module, "simulate", refuse)
    monkeypatch.setattr("scipy.integrate.solve_ivp", refuse)  # optivelo.ride.simulate imports it where it integrates
    ride = resimulate(problem, program)
    assert ride.time_s[-1] == pytest.approx(expected.time_s[-1], rel=1e-8)


def test_the_compiled_launch_and_its_plain_loop_give_the_same_ride() -> None:
    problem = hilly_windy_from_standing(TABLE)
    x = np.concatenate([[0.0, 1e-5, 0.003], np.linspace(0.5, 200.0, 9)])
    program = PowerProgram.from_samples(x, np.clip(0.7 + 0.3 * np.cos(x / 30.0), 0.0, 1.0))
    compiled = resimulate(problem, program)
    plain = resimulate(problem, program, compiled=False)
    for name in ("speed_mps", "time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(plain, name), rtol=1e-12, atol=1e-12)


def test_a_rider_who_cannot_reach_the_launch_speed_is_ridden_on_in_distance() -> None:
    """A rolling force of 100 N against 80 W: the steady speed is about 0.8 m/s, below the launch speed."""
    problem = replace(flat_from_standing(20.0, rolling_n=100.0), rider=ov.Rider(MASS_KG, 80.0))
    x = np.linspace(0.0, 20.0, 11)
    program = PowerProgram.from_samples(x, np.ones(x.size))
    ours = resimulate(problem, program)
    theirs = simulate(problem, program, rtol=1e-13)
    assert ours.stalled_at_m is None
    assert 0.7 < ours.speed_mps[-1] < LAUNCH_SPEED_MPS
    np.testing.assert_allclose(ours.speed_mps, theirs.speed_mps, rtol=1e-7, atol=1e-7)
    assert ours.time_s[-1] == pytest.approx(theirs.time_s[-1], rel=1e-8)
    assert ours.energy_j[-1] == pytest.approx(theirs.energy_j[-1], rel=1e-8)


def test_a_rider_who_does_not_push_off_stays_at_the_start() -> None:
    problem = flat_from_standing()
    x = np.array([0.0, 10.0, 1_000.0])
    ride = resimulate(problem, PowerProgram((ProgramSegment(0.0, 1_000.0, x, np.zeros(3)),)))
    assert ride.stalled_at_m == 0.0
    assert simulate(problem, PowerProgram((ProgramSegment(0.0, 1_000.0, x, np.zeros(3)),))).stalled_at_m == 0.0


@pytest.fixture(scope="module")
def standing_plan() -> ov.Plan:
    return ov.solve(paper_problem(boundary=ov.Boundary(0.0, PAPER_END_MPS)), "exact")


@pytest.mark.slow
def test_a_plan_from_standing_passes_and_a_degraded_program_fails(standing_plan: ov.Plan) -> None:
    """The exact engine's plan from standing is verified by the RK4; 0.1 % more power on its cruise is not."""
    report = verify_plan(standing_plan)
    assert report["time_error_s"] <= 1e-6 * standing_plan.time_s
    cruise = max(standing_plan.program.segments, key=lambda s: s.end_m - s.start_m)
    assert cruise.setting_function is not None

    def stronger(x: float) -> float:
        return 1.001 * cruise.setting()(x)

    degraded = replace(cruise, setting_function=stronger)
    segments = tuple(degraded if s is cruise else s for s in standing_plan.program.segments)
    with pytest.raises(ov.VerificationError, match="disagrees"):
        verify_plan(replace(standing_plan, program=PowerProgram(segments)))
