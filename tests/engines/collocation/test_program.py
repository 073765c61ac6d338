"""A collocation solution's power program: its laws on arrays are the speed-holding laws of eq. (8), point by point.

The reference is written here from the model's point forces (``Problem.point_forces``)
and a PCHIP of the solution's speed: ``eta = (R + m v v') v / N(v)`` and
``B = -(R + m v v')``, clipped to their bounds, evaluated one point at a time.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

import optivelo as ov
from optivelo.engines.collocation.program import build_program
from optivelo.engines.collocation.transcription import Solution
from optivelo.model.problem import Problem
from optivelo.ride.simulate import ControlLaw

MASS_KG = 80.0
MAX_BRAKE_N = MASS_KG * 3.0


def rolling_windy() -> Problem:
    """A rolling course (grades to 3 %), a wind on a varying heading, a varying drag, a rider with brakes."""
    x = np.linspace(0.0, 2_000.0, 41)
    course = ov.Course(
        x, ov.Field.from_samples(x, 10.0 * np.sin(x / 300.0)), ov.Field.from_samples(x, 40.0 * np.cos(x / 700.0)), "r"
    )
    return Problem(
        course,
        ov.Rider(MASS_KG, 900.0, brake_deceleration_mps2=3.0),
        ov.Resistance(ov.Field.from_samples(x, 0.17 + 0.02 * np.sin(x / 300.0)), ov.Field.constant(4.0)),
        ov.Boundary(9.0, 9.0),
        ov.Objective.min_energy(230.0),
        wind=ov.Wind.vector(2.0, 30.0),
    )


def solution() -> Solution:
    """A cruise, then a stretch of gentle braking, then a cruise again: intervals whose laws hold the speed."""
    x = np.linspace(0.0, 2_000.0, 201)
    speed = 9.0 + 0.6 * np.sin(x / 200.0)
    intervals = x.size - 1
    brake = np.zeros(intervals)
    brake[80:100] = 0.4  # braking below B_max: the brake law holds the speed there
    setting = np.where(brake > 0.0, 0.0, 0.4)
    return Solution(
        distance_m=x,
        speed_mps=speed,
        time_s=np.zeros(x.size),
        energy_j=np.zeros(x.size),
        power_setting=setting,
        multiplier=1.0,
        iterations=1,
        status="Solve_Succeeded",
        brake_setting=brake,
        max_brake_force_n=MAX_BRAKE_N,
    )


def point_law(
    problem: Problem, solved: Solution, start_m: float, end_m: float, braking: bool
) -> Callable[[float], float]:
    """The law holding the speed on one segment, one point at a time, from the point forces."""
    x, v = solved.distance_m, solved.speed_mps
    inside = (x >= start_m) & (x <= end_m)
    speed = ov.Field.from_samples(x[inside], v[inside])

    def law(s: float) -> float:
        u = speed.at(s)
        net = sum(problem.point_forces(s, u)) + MASS_KG * u * speed.derivative_at(s)
        if braking:
            return min(max(-net, 0.0), MAX_BRAKE_N)
        return min(max(net * u / problem.rider.max_power_at(u), 0.0), 1.0)

    return law


def test_the_programs_laws_on_arrays_are_the_point_laws_of_eq_8() -> None:
    problem, solved = rolling_windy(), solution()
    _, program = build_program(problem, solved)
    kinds = {(s.setting_function is not None, s.brake_function is not None) for s in program.segments}
    assert kinds == {(True, False), (False, True)}  # cruises held by pushing, and a stretch held by braking
    for segment in program.segments:
        inner = np.linspace(segment.start_m, segment.end_m, 397)
        for law, braking in ((segment.setting_function, False), (segment.brake_function, True)):
            if law is None:
                continue
            reference = point_law(problem, solved, segment.start_m, segment.end_m, braking)
            expected = np.array([reference(s) for s in inner.tolist()])
            assert isinstance(law, ControlLaw)  # evaluated on arrays by the re-simulation, not point by point
            np.testing.assert_allclose(law.array(inner), expected, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose([law(s) for s in inner.tolist()], expected, rtol=1e-9, atol=1e-9)


CRUISE_MPS = 7.25
"""The speed of the near-coasting cruise below [m/s]."""
TINY_SETTING = 5e-4
"""A setting inside the bound tolerance of coasting: 0.45 W of 900 W [-]."""
DRAG_KG_PER_M = 0.18
ROLLING_N = 3.14


def gentle_descent(length_m: float) -> Problem:
    """A steady descent on which ``eta = TINY_SETTING`` holds ``CRUISE_MPS``, in still air, without brakes.

    From (8) at a constant speed: ``eta N / v = d v^2 + F + m g h'``, so
    ``h' = (eta N / v - d v^2 - F) / (m g)`` (about -1.6 %).
    """
    gravity = 9.80665
    push_n = TINY_SETTING * 900.0 / CRUISE_MPS
    grade = (push_n - DRAG_KG_PER_M * CRUISE_MPS**2 - ROLLING_N) / (MASS_KG * gravity)
    x = np.linspace(0.0, length_m, round(length_m) + 1)  # 1 m steps
    course = ov.Course(x, ov.Field.from_samples(x, grade * x), None, "descent")
    return Problem(
        course,
        ov.Rider(MASS_KG, 900.0, brake_deceleration_mps2=3.0),
        ov.Resistance(ov.Field.constant(DRAG_KG_PER_M), ov.Field.constant(ROLLING_N)),
        ov.Boundary(CRUISE_MPS, CRUISE_MPS),
        ov.Objective.min_energy(length_m / CRUISE_MPS),
        gravity_mps2=gravity,
    )


def near_coasting(problem: Problem) -> Solution:
    """The exact solution of the trapezoidal rule (and of (8)) on the descent: a constant speed at ``TINY_SETTING``.

    The brakes are at a barrier's distance from 0 on every interval, their force
    (2.4e-5 N) added to the setting so that the net force is the same.
    """
    x = problem.course.distance_m
    time_s = x / CRUISE_MPS
    brake = 1e-7
    return Solution(
        distance_m=x,
        speed_mps=np.full(x.size, CRUISE_MPS),
        time_s=time_s,
        energy_j=TINY_SETTING * 900.0 * time_s,
        power_setting=np.full(x.size - 1, TINY_SETTING + brake * MAX_BRAKE_N * CRUISE_MPS / 900.0),
        multiplier=1.0,
        iterations=1,
        status="Solve_Succeeded",
        brake_setting=np.full(x.size - 1, brake),
        max_brake_force_n=MAX_BRAKE_N,
    )


def test_a_long_run_labelled_coasting_is_ridden_at_the_settings_optimised() -> None:
    # Issue 13 (Edge 810 at 1:30:15): 480 m at eta ~ 5e-4, ridden at 0, fell 0.022 m/s below the plan.
    # Ridden at 0, this 1 km would settle ~ eta N / v / (2 d v) = 0.024 m/s below the plan's speed.
    from optivelo.engines.collocation.options import ENERGY_RTOL, SPEED_TOLERANCE_MPS
    from optivelo.ride.resimulate import resimulate

    problem = gentle_descent(1_000.0)
    solved = near_coasting(problem)
    phases, program = build_program(problem, solved)
    assert [phase.kind for phase in phases] == ["coast"]
    for segment in program.segments:  # never pushing and braking at once
        brake = segment.brake_force_n
        assert brake is None or np.all(np.asarray(segment.power_setting) * np.asarray(brake) == 0.0)
    ride = resimulate(problem, program)
    assert np.max(np.abs(ride.speed_mps - CRUISE_MPS)) < 0.01 * SPEED_TOLERANCE_MPS
    energy_j = float(solved.energy_j[-1])
    assert abs(float(ride.energy_j[-1]) - energy_j) < 0.01 * ENERGY_RTOL * energy_j


def test_a_short_run_inside_the_bound_tolerance_is_ridden_at_the_bound() -> None:
    # 5 m at eta = 5e-4 move the speed by at most 5e-4 m/s: coasting, one segment at 0 as before
    problem = gentle_descent(5.0)
    _, program = build_program(problem, near_coasting(problem))
    assert len(program.segments) == 1
    assert np.all(program.segments[0].power_setting == 0.0)


SWITCH_START_MPS = 6.1
"""The speed from which full power reaches ``CRUISE_MPS`` late in an interval of 1 m (mixed setting 0.985) [m/s]."""


def flat_start(length_m: float) -> Problem:
    """A flat course on a 1 m grid, in still air, from ``SWITCH_START_MPS`` (a rider without brakes)."""
    x = np.linspace(0.0, length_m, round(length_m) + 1)
    return Problem(
        ov.Course(x, ov.Field.constant(0.0), None, "flat"),
        ov.Rider(MASS_KG, 900.0),
        ov.Resistance(ov.Field.constant(DRAG_KG_PER_M), ov.Field.constant(ROLLING_N)),
        ov.Boundary(SWITCH_START_MPS, CRUISE_MPS),
        ov.Objective.min_energy(length_m / CRUISE_MPS),
    )


def trapezoidal_defect(e0: float, setting: float, step_m: float) -> Callable[[float], float]:
    """The transcription's defect of (8) in ``e = v^2 / 2`` over one interval at a constant setting [N]."""

    def defect(e1: float) -> float:
        v0, v1 = np.sqrt(2.0 * e0), np.sqrt(2.0 * e1)
        push = 0.5 * 900.0 * (1.0 / v0 + 1.0 / v1)
        return MASS_KG * (e1 - e0) / step_m - setting * push + DRAG_KG_PER_M * 0.5 * (v0**2 + v1**2) + ROLLING_N

    return defect


def full_power_then_cruise(problem: Problem) -> Solution:
    """The trapezoidal rule's exact solution: full power up to ``CRUISE_MPS``, reached inside an interval, then held.

    The interval of the switch has the setting that ends it at the cruise speed
    (the mix of full power and the cruise's setting), solved from its defect.
    """
    from scipy.optimize import brentq

    x = problem.course.distance_m
    cruise_e = 0.5 * CRUISE_MPS**2
    cruise_setting = (DRAG_KG_PER_M * CRUISE_MPS**2 + ROLLING_N) * CRUISE_MPS / 900.0
    kinetic, settings = [0.5 * SWITCH_START_MPS**2], []
    for step in np.diff(x).tolist():
        e0 = kinetic[-1]
        full = trapezoidal_defect(e0, 1.0, step)
        if e0 >= cruise_e:
            settings.append(cruise_setting)
            kinetic.append(cruise_e)
        elif full(cruise_e) > 0.0:  # full power ends the interval below the cruise speed
            settings.append(1.0)
            kinetic.append(brentq(full, e0, cruise_e, xtol=1e-14))
        else:
            mixed = functools.partial(lambda u, e, h: trapezoidal_defect(e, u, h)(cruise_e), e=e0, h=step)
            settings.append(brentq(mixed, 0.0, 1.0, xtol=1e-14))
            kinetic.append(cruise_e)
    v = np.sqrt(2.0 * np.array(kinetic))
    time_s = np.concatenate([[0.0], np.cumsum(np.diff(x) * 0.5 * (1.0 / v[1:] + 1.0 / v[:-1]))])
    return Solution(x, v, time_s, np.zeros(x.size), np.array(settings), 1.0, 1, "Solve_Succeeded")


def test_the_interval_of_a_switch_from_full_power_to_a_cruise_is_ridden_at_its_own_setting() -> None:
    # The law holding the PCHIP of the speeds cannot follow the kink at the switch (it asks for more than full
    # power early in the interval and is clipped): ridden so, the speed after it misses the plan's by 0.034 m/s.
    from optivelo.engines.collocation.options import SPEED_TOLERANCE_MPS
    from optivelo.ride.resimulate import resimulate

    problem = flat_start(60.0)
    solved = full_power_then_cruise(problem)
    mixed = solved.power_setting[(solved.power_setting < 0.999) & (solved.power_setting > 0.2)]
    assert mixed.size == 1  # one interval of the switch
    assert mixed[0] > 0.98  # late in it
    phases, program = build_program(problem, solved)
    assert [phase.kind for phase in phases] == ["max-power", "cruise"]
    ride = resimulate(problem, program)
    assert np.max(np.abs(ride.speed_mps - solved.speed_mps)) < 0.1 * SPEED_TOLERANCE_MPS
