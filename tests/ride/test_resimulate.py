"""The verification's own re-simulation (RK4 with step doubling on the raw course) against closed forms,
against scipy's DOP853 (:func:`~optivelo.ride.simulate.simulate`), and its compiled kernel against its plain loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import optivelo as ov
from optivelo.model.problem import Problem
from optivelo.model.rider import PowerTable
from optivelo.ride.resimulate import resimulate
from optivelo.ride.simulate import ControlLaw, PowerProgram, ProgramSegment, simulate
from optivelo.ride.verify import Tolerances, verify_plan
from optivelo.studies.examples import maronski1994_fig3_problem

MASS_KG = 750.0 / 9.81
POWER_W = 906.0
DRAG = 0.189
ROLLING_N = 5.0


def flat(length_m: float = 2_000.0, start_speed_mps: float = 2.0, **rider: object) -> Problem:
    """The paper's rider on a flat course (drag 0.189 kg/m, F = 5 N)."""
    return Problem(
        ov.Course.from_samples([0.0, length_m], [0.0, 0.0]),
        ov.Rider(MASS_KG, POWER_W, **rider),  # type: ignore[arg-type]
        ov.Resistance.constant(DRAG, ROLLING_N),
        ov.Boundary(start_speed_mps, 10.0),
        ov.Objective.min_energy(300.0),
    )


def hilly_windy(max_power: float | PowerTable = POWER_W) -> Problem:
    """A sampled, rolling course with a wind vector on a varying heading and a drag coefficient varying along it."""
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
        ov.Resistance(ov.Field.from_samples(x, 0.18 + 0.02 * np.sin(x / 500.0)), ov.Field.constant(ROLLING_N)),
        ov.Boundary(8.0, 10.0),
        ov.Objective.min_energy(600.0),
        wind=ov.Wind.vector(3.0, 45.0),
    )


def program_on(x: np.ndarray, setting: np.ndarray, breaks: tuple[float, ...] = ()) -> PowerProgram:
    return PowerProgram.from_samples(x, setting, breaks)


def test_full_power_on_the_flat_follows_the_quadrature_dx_equals_m_v2_dv_over_n_minus_v_r() -> None:
    """Closed form: at full power on a uniform flat course x(v) = int m v^2 / (N - v R(v)) dv, t = int m v / (..)."""
    problem = flat()
    x = np.linspace(0.0, 2_000.0, 21)
    ride = resimulate(problem, program_on(x, np.ones(x.shape)))

    def resistance(v: float) -> float:
        return DRAG * v * v + ROLLING_N

    def distance(v: float) -> float:
        return quad(lambda u: MASS_KG * u**2 / (POWER_W - u * resistance(u)), 2.0, v, epsrel=1e-13)[0]

    terminal = brentq(lambda v: POWER_W - v * resistance(v), 10.0, 20.0, xtol=1e-15)
    for xi, vi, ti in zip(x[1:], ride.speed_mps[1:], ride.time_s[1:], strict=True):
        expected_v = brentq(lambda v, xi=xi: distance(v) - xi, 2.0, terminal * (1.0 - 1e-9), xtol=1e-14)
        assert vi == pytest.approx(expected_v, rel=1e-10)
        expected_t = quad(lambda u: MASS_KG * u / (POWER_W - u * resistance(u)), 2.0, expected_v, epsrel=1e-13)[0]
        assert ti == pytest.approx(expected_t, rel=1e-9)
    assert ride.energy_j[-1] == pytest.approx(POWER_W * ride.time_s[-1], rel=1e-10)  # E = N t at full power


def test_a_constant_brake_force_decelerates_as_the_closed_form_says() -> None:
    """Coasting with a brake force B and no drag: v^2 = v_0^2 - 2 (B + F) x / m."""
    problem = Problem(
        ov.Course.from_samples([0.0, 10.0], [0.0, 0.0]),
        ov.Rider(80.0, 500.0, brake_deceleration_mps2=3.0),
        ov.Resistance(ov.Field.constant(1e-12), ov.Field.constant(4.0)),
        ov.Boundary(10.0, 5.0),
        ov.Objective.min_energy(60.0),
    )
    x = np.linspace(0.0, 10.0, 11)
    segment = ProgramSegment(0.0, 10.0, x, np.zeros_like(x), brake_force_n=np.full(x.shape, 100.0))
    ride = resimulate(problem, PowerProgram((segment,)))
    assert np.max(np.abs(ride.speed_mps - np.sqrt(100.0 - 2.0 * 104.0 * x / 80.0))) < 1e-9
    assert ride.energy_j[-1] == 0.0  # the brakes' work is not the rider's


@pytest.mark.parametrize("max_power", [POWER_W, PowerTable.from_samples([0.0, 8.0, 12.0, 20.0], [700, 900, 950, 800])])
def test_the_resimulation_agrees_with_scipys_dop853_on_a_rolling_windy_course(max_power: float | PowerTable) -> None:
    problem = hilly_windy(max_power)
    x = np.linspace(0.0, 6_000.0, 301)
    setting = np.clip(0.6 + 0.4 * np.sin(x / 400.0), 0.0, 1.0)
    program = program_on(x, setting, breaks=(3_000.0,))
    ours = resimulate(problem, program)
    theirs = simulate(problem, program, rtol=1e-13)
    assert np.array_equal(ours.distance_m, theirs.distance_m)
    # DOP853 steps across the kinks of the sampled fields' slopes and of N(v)'s table (measured: 5e-8 m/s at
    # rtol 1e-13, 2e-6 at 1e-12, where the RK4 cells, aligned with the nodes, converge to 1e-11: see below)
    assert np.max(np.abs(ours.speed_mps - theirs.speed_mps)) < 5e-7
    for name in ("time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        assert getattr(ours, name)[-1] == pytest.approx(getattr(theirs, name)[-1], rel=1e-8)


def test_the_resimulation_converges_as_its_tolerance_tightens() -> None:
    """RK4 cells aligned with the program's nodes: a hundredfold tolerance changes the ride by less than 1e-9."""
    problem = hilly_windy()
    x = np.linspace(0.0, 6_000.0, 301)
    program = program_on(x, np.clip(0.6 + 0.4 * np.sin(x / 400.0), 0.0, 1.0), breaks=(3_000.0,))
    loose, tight = resimulate(problem, program, rtol=1e-11), resimulate(problem, program, rtol=1e-13)
    assert np.max(np.abs(loose.speed_mps - tight.speed_mps)) < 1e-9
    assert loose.time_s[-1] == pytest.approx(tight.time_s[-1], rel=1e-12)
    assert loose.energy_j[-1] == pytest.approx(tight.energy_j[-1], rel=1e-12)


def test_the_compiled_kernel_and_its_plain_loop_give_the_same_ride() -> None:
    problem = hilly_windy(PowerTable.from_samples([0.0, 8.0, 12.0, 20.0], [700, 900, 950, 800]))
    x = np.linspace(0.0, 6_000.0, 121)
    program = program_on(x, np.clip(0.7 + 0.3 * np.cos(x / 300.0), 0.0, 1.0))
    compiled = resimulate(problem, program)
    plain = resimulate(problem, program, compiled=False)
    for name in ("speed_mps", "time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(plain, name), rtol=1e-12, atol=1e-9)


def test_the_compiled_and_plain_verifications_of_an_exact_plan_agree() -> None:
    plan = ov.solve(maronski1994_fig3_problem(), method="exact")
    compiled = resimulate(plan.problem, plan.program)
    plain = resimulate(plan.problem, plan.program, compiled=False)
    assert compiled.time_s[-1] == pytest.approx(plain.time_s[-1], rel=1e-12)
    assert compiled.energy_j[-1] == pytest.approx(plain.energy_j[-1], rel=1e-12)
    assert compiled.time_s[-1] == pytest.approx(plan.time_s, rel=1e-9)
    assert compiled.energy_j[-1] == pytest.approx(plan.energy_j, rel=1e-9)


def test_a_cruise_law_read_from_the_weight_column_rides_as_the_law_on_distances(fig3_plan: ov.Plan) -> None:
    """The uniform cruise's ``of_weight`` (the verification's own ``m g h'(x)``) is its law on distances, to the bit."""
    cruise = next(s for s in fig3_plan.program.segments if isinstance(s.setting_function, ControlLaw))
    law = cruise.setting_function
    assert isinstance(law, ControlLaw)
    assert law.of_weight is not None
    problem = fig3_plan.problem
    x = np.linspace(cruise.start_m, cruise.end_m, 1001)
    weight = problem.rider.mass_kg * problem.gravity_mps2 * problem.course.grade(x)
    np.testing.assert_array_equal(law.of_weight(weight), law.array(x))
    on_distances = PowerProgram(tuple(
        replace(s, setting_function=replace(law, of_weight=None)) if s is cruise else s
        for s in fig3_plan.program.segments
    ))  # fmt: skip
    expected = (fig3_plan.profile["distance_m"], fig3_plan.profile["speed_mps"])
    ride = resimulate(problem, fig3_plan.program, expected=expected)
    reference = resimulate(problem, on_distances, expected=expected)
    for name in ("speed_mps", "time_s", "energy_j", "drag_work_j", "rolling_work_j"):
        np.testing.assert_array_equal(getattr(ride, name), getattr(reference, name))


def test_the_inputs_come_from_the_raw_course_not_from_the_problems_evaluators(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = hilly_windy()
    x = np.linspace(0.0, 6_000.0, 61)
    program = program_on(x, np.full(x.shape, 0.8))
    expected = simulate(problem, program, rtol=1e-13)
    before = resimulate(problem, program)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the re-simulation must not use the engines' evaluators")

    for name in ("inputs", "forces", "point_forces", "point_resistance", "resistance_n"):
        monkeypatch.setattr(Problem, name, refuse)
    ride = resimulate(problem, program)
    np.testing.assert_array_equal(ride.speed_mps, before.speed_mps)
    assert ride.time_s[-1] == pytest.approx(expected.time_s[-1], rel=1e-8)  # DOP853 at kinks: see above


def test_a_stall_on_a_climb_without_power_is_reported() -> None:
    problem = replace(flat(), course=ov.maronski1994_fig2(length_m=5_000.0, hill_height_m=-200.0))
    x = np.array([0.0, 5_000.0])
    ride = resimulate(problem, program_on(x, np.zeros(2)), start_speed_mps=5.0)
    reference = simulate(problem, program_on(x, np.zeros(2)), start_speed_mps=5.0)
    assert ride.stalled_at_m is not None
    assert reference.stalled_at_m is not None
    assert ride.stalled_at_m == pytest.approx(reference.stalled_at_m, abs=0.01)


def test_a_rider_whose_power_is_a_python_function_is_still_resimulated() -> None:
    problem = replace(flat(), rider=ov.Rider(MASS_KG, lambda v: 906.0 - 2.0 * np.asarray(v)))
    x = np.linspace(0.0, 2_000.0, 11)
    ride = resimulate(problem, program_on(x, np.ones(x.shape)))
    assert ride.time_s[-1] == pytest.approx(simulate(problem, program_on(x, np.ones(x.shape))).time_s[-1], rel=1e-9)


def test_each_engine_passes_its_tolerances_and_a_tighter_record_fails(fig3_plan: ov.Plan) -> None:
    assert verify_plan(fig3_plan)["time_error_s"] <= 1e-6 * fig3_plan.time_s
    tampered = replace(fig3_plan, time_s=fig3_plan.time_s * (1 + 1e-5))
    with pytest.raises(ov.VerificationError, match="time"):
        verify_plan(tampered)
    verify_plan(tampered, tolerances=Tolerances(time_rtol=1e-4))  # a coarser engine's record lets it through
    with pytest.raises(ov.VerificationError, match="time"):
        verify_plan(tampered, time_rtol=1e-6, tolerances=Tolerances(time_rtol=1e-4))  # a number overrides the record
