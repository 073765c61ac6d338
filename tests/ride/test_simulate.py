"""Forward simulation of a power program (``optivelo.ride.simulate``) against closed forms of eq. 8."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad

import optivelo as ov
from optivelo.ride.simulate import PowerProgram, ProgramSegment, integrate_state, program_w_prime_balance, simulate

MASS_KG, D, F = 80.0, 0.2, 4.0  # rider and bicycle [kg], d [kg/m], F [N]


def _flat(length_m: float = 2000.0, power_w: float = 400.0, start_mps: float = 12.0, wind: float = 0.0) -> ov.Problem:
    x = np.linspace(0.0, length_m, 201)
    return ov.Problem(
        course=ov.Course(x, ov.Field.constant(0.0)),
        rider=ov.Rider(MASS_KG, power_w),
        resistance=ov.Resistance.constant(D, F),
        boundary=ov.Boundary(start_mps, 5.0),
        objective=ov.Objective.min_energy(600.0),
        wind=ov.Wind.along(wind),
    )


def _coasting_speed(x: np.ndarray, v0: float) -> np.ndarray:
    """Closed form of eq. 8 with P = 0 on a flat in still air: m v dv/dx = -(d v^2 + F), so
    v(x)^2 = (v0^2 + F/d) exp(-2 d x / m) - F/d.
    """
    return np.sqrt((v0**2 + F / D) * np.exp(-2.0 * D * x / MASS_KG) - F / D)


def _coasting_time(v: np.ndarray, v0: float) -> np.ndarray:
    """dt = dx / v = -m dv / (d v^2 + F): t = m / sqrt(d F) (atan(v0 a) - atan(v a)), a = sqrt(d / F)."""
    a = math.sqrt(D / F)
    return MASS_KG / math.sqrt(D * F) * (math.atan(v0 * a) - np.arctan(v * a))


def test_coasting_on_a_flat_in_still_air_follows_the_closed_form() -> None:
    problem = _flat(length_m=400.0)  # short of the stop at 421 m
    x = problem.course.distance_m
    trajectory = simulate(problem, PowerProgram.from_samples(x, np.zeros(x.size)))
    assert trajectory.stalled_at_m is None
    speed = _coasting_speed(x, 12.0)
    assert_allclose(trajectory.speed_mps, speed, rtol=1e-9)
    assert_allclose(trajectory.time_s, _coasting_time(speed, 12.0), rtol=1e-9, atol=1e-9)
    assert_allclose(trajectory.energy_j, 0.0, atol=1e-12)
    # Work and energy: what drag and rolling took is the kinetic energy lost; rolling's is F x.
    assert_allclose(trajectory.rolling_work_j, F * x, rtol=1e-9)
    kinetic_lost = 0.5 * MASS_KG * (12.0**2 - speed**2)
    assert_allclose(trajectory.drag_work_j + trajectory.rolling_work_j, kinetic_lost, rtol=1e-8, atol=1e-8)


def test_coasting_stalls_where_the_closed_form_reaches_zero() -> None:
    """v = 0 at x* = m / (2 d) ln(1 + d v0^2 / F); the simulation stops at STALL_SPEED_MPS just before."""
    v0 = 6.0
    problem = _flat(length_m=5000.0, start_mps=v0)
    x = problem.course.distance_m
    trajectory = simulate(problem, PowerProgram.from_samples(x, np.zeros(x.size)))
    stop = MASS_KG / (2 * D) * math.log(1 + D * v0**2 / F)
    assert trajectory.stalled_at_m is not None
    assert trajectory.stalled_at_m == pytest.approx(stop, abs=1.0)
    assert trajectory.stalled_at_m < stop


def test_constant_power_on_a_flat_follows_the_quadrature() -> None:
    """m v^2 dv/dx = P - (d v^2 + F) v: x(v) = ∫ m v^2 / (P - d v^3 - F v) dv, t(v) = ∫ m v / (...) dv."""
    power, v0 = 400.0, 5.0
    problem = _flat(power_w=power, start_mps=v0)
    x = problem.course.distance_m
    trajectory = simulate(problem, PowerProgram.from_samples(x, np.ones(x.size)))
    for i in (5, 20, 60):  # well short of the terminal speed, where the integrands blow up
        v = trajectory.speed_mps[i]
        distance, _ = quad(lambda u: MASS_KG * u**2 / (power - D * u**3 - F * u), v0, v, epsabs=1e-12, epsrel=1e-12)
        time, _ = quad(lambda u: MASS_KG * u / (power - D * u**3 - F * u), v0, v, epsabs=1e-12, epsrel=1e-12)
        assert distance == pytest.approx(x[i], rel=1e-8)
        assert time == pytest.approx(trajectory.time_s[i], rel=1e-8)
    assert_allclose(np.diff(trajectory.energy_j) / np.diff(trajectory.time_s), power, rtol=1e-3)
    # The energy balance (eq. 12): E = ΔKE + W_D + W_F on a flat.
    kinetic = 0.5 * MASS_KG * (trajectory.speed_mps**2 - v0**2)
    assert_allclose(trajectory.energy_j, kinetic + trajectory.drag_work_j + trajectory.rolling_work_j, rtol=1e-8)


def test_steady_speed_under_a_head_wind_is_the_force_balance() -> None:
    """At the speed where P = (d (v - w)^2 + F) v the ride stays at it; a head wind lowers that speed."""
    power = 300.0
    steady = {}
    for wind in (0.0, -4.0):
        v = float(np.roots([D, -2 * D * wind, D * wind**2 + F, -power]).real.max())
        problem = _flat(power_w=power, start_mps=v, wind=wind)
        x = problem.course.distance_m
        trajectory = simulate(problem, PowerProgram.from_samples(x, np.ones(x.size)))
        assert_allclose(trajectory.speed_mps, v, rtol=1e-9)
        assert_allclose(trajectory.time_s, x / v, rtol=1e-9)
        steady[wind] = v
    assert steady[-4.0] < steady[0.0]


def test_a_climb_at_constant_speed_costs_the_potential_energy() -> None:
    """On a constant grade s the speed holding power is (d v^2 + F + m g s) v; the extra energy is m g Δh."""
    grade, v = 0.04, 6.0
    x = np.linspace(0.0, 1000.0, 101)
    power = (D * v**2 + F + MASS_KG * 9.81 * grade) * v
    problem = ov.Problem(
        course=ov.Course(x, ov.Field.from_function(lambda s: grade * s, lambda s: np.full(np.shape(s), grade))),
        rider=ov.Rider(MASS_KG, power),
        resistance=ov.Resistance.constant(D, F),
        boundary=ov.Boundary(v, v),
        objective=ov.Objective.min_energy(600.0),
    )
    trajectory = simulate(problem, PowerProgram.from_samples(x, np.ones(x.size)))
    assert_allclose(trajectory.speed_mps, v, rtol=1e-9)
    lifted = MASS_KG * 9.81 * grade * x
    assert_allclose(trajectory.energy_j, lifted + trajectory.drag_work_j + trajectory.rolling_work_j, rtol=1e-9)


def test_a_brake_force_decelerates_as_work_and_energy_say() -> None:
    """Coasting with a constant brake B: the kinetic energy lost is W_D + W_F + B x; E stays 0."""
    problem = _flat()
    x = problem.course.distance_m[:11]
    segment = ProgramSegment(0.0, float(x[-1]), x, np.zeros(x.size), brake_force_n=np.full(x.size, 10.0))
    trajectory = simulate(problem, PowerProgram((segment,)))
    lost = 0.5 * MASS_KG * (12.0**2 - trajectory.speed_mps**2)
    assert_allclose(lost, trajectory.drag_work_j + trajectory.rolling_work_j + 10.0 * x, rtol=1e-8, atol=1e-8)
    assert_allclose(trajectory.energy_j, 0.0, atol=1e-12)


def test_integrate_state_backwards_retraces_the_forward_ride() -> None:
    problem = _flat()

    def coast(x: float, v: float) -> float:
        return 0.0

    forward, stop, reason, _, _ = integrate_state(problem, 0.0, 300.0, [12.0, 0, 0, 0, 0], coast)
    assert reason == "end"
    assert stop == 300.0
    end = forward(300.0)
    assert end[0] == pytest.approx(_coasting_speed(np.array(300.0), 12.0), rel=1e-9)
    backward, _, _, _, _ = integrate_state(problem, 300.0, 0.0, end, coast)
    assert_allclose(backward(0.0), [12.0, 0, 0, 0, 0], atol=1e-7)


def test_integrate_state_stops_at_the_cap() -> None:
    """Full power from 5 m/s stops where the speed reaches the cap, at the quadrature's distance."""
    problem = _flat(power_w=400.0, start_mps=5.0)

    def full(x: float, v: float) -> float:
        return 400.0

    _, stop, reason, _, _ = integrate_state(problem, 0.0, 2000.0, [5.0, 0, 0, 0, 0], full, cap_mps=10.0)
    expected, _ = quad(lambda u: MASS_KG * u**2 / (400.0 - D * u**3 - F * u), 5.0, 10.0, epsrel=1e-12)
    assert reason == "cap"
    assert stop == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize(
    ("distance", "setting"),
    [([0.0], [0.5]), ([0.0, 1.0], [0.5]), ([0.0, 0.0], [0.5, 0.5]), ([0.0, 1.0], [0.5, 1.2])],
)
def test_bad_segments_are_refused(distance: list[float], setting: list[float]) -> None:
    with pytest.raises(ov.InputError, match="power_setting"):
        ProgramSegment(0.0, 1.0, np.array(distance), np.array(setting))


def test_from_samples_splits_at_breaks() -> None:
    x = np.linspace(0.0, 100.0, 11)
    program = PowerProgram.from_samples(x, np.r_[np.ones(5), np.zeros(6)], breaks_m=[40.0])
    assert [(s.start_m, s.end_m) for s in program.segments] == [(0.0, 40.0), (40.0, 100.0)]
    assert program.segments[0].setting()(20.0) == 1.0


def test_program_balance_of_w_prime_is_skibas_equation_segment_by_segment() -> None:
    """One pass over the joined segments gives, to the bit, Skiba's equation integrated segment by segment.

    The reference starts each segment from the balance where the last ended, its power
    jumping there (one segment per interval at its own setting, as a critical-power
    rider's program, then a segment of several nodes).
    """
    rng = np.random.default_rng(7)
    rider = ov.Rider(MASS_KG, 900.0, critical_power_w=300.0, w_prime_j=20_000.0)
    problem = dataclasses.replace(_flat(), rider=rider)
    x = np.linspace(0.0, 2000.0, 41)
    cuts = [*range(0, 31), 35, 40]  # intervals 0-29 each a segment, then 30-34 and 35-39
    settings = rng.uniform(0.0, 1.0, len(cuts) - 1)
    segments = tuple(
        ProgramSegment(float(x[i]), float(x[j]), x[i : j + 1], np.full(j - i + 1, setting))
        for i, j, setting in zip(cuts[:-1], cuts[1:], settings, strict=True)
    )
    time_s = np.cumsum(rng.uniform(1.0, 6.0, x.size)) - 1.0
    speed_mps = rng.uniform(5.0, 15.0, x.size)
    reference = np.empty(x.size)
    reference[0] = rider.w_prime_j
    for (i, j), segment in zip(itertools.pairwise(cuts), segments, strict=True):
        power = segment.power_setting * rider.max_power(speed_mps[i : j + 1])
        reference[i : j + 1] = rider.w_prime_balance(time_s[i : j + 1], power, start_j=float(reference[i]))
    balance = program_w_prime_balance(problem, PowerProgram(segments), time_s, speed_mps)
    assert np.array_equal(balance, reference)
    assert balance.min() < 0.5 * rider.w_prime_j  # the settings above CP/N drain W' over the ride


def test_per_interval_segments_are_the_segments_built_one_by_one() -> None:
    x = np.array([0.0, 10.0, 25.0, 30.0])
    settings, brakes = np.array([0.2, 1.0, 0.0]), np.array([0.0, 0.0, 40.0])
    segments = ProgramSegment.per_interval(x, settings, brakes)
    assert len(segments) == 3
    for k, segment in enumerate(segments):
        single = ProgramSegment(float(x[k]), float(x[k + 1]), x[k : k + 2], np.full(2, settings[k]),
                                brake_force_n=np.full(2, brakes[k]))  # fmt: skip
        assert (segment.start_m, segment.end_m) == (single.start_m, single.end_m)
        for name in ("distance_m", "power_setting", "brake_force_n"):
            assert np.array_equal(getattr(segment, name), getattr(single, name))
        assert segment.setting()(x[k] + 1.0) == settings[k]
    assert ProgramSegment.per_interval(x, settings)[2].brake() is None


@pytest.mark.parametrize(
    ("distance", "setting", "brake", "key"),
    [([0.0, 1.0, 1.0], [0.5, 0.5], None, "power_setting"), ([0.0, 1.0, 2.0], [0.5, 1.2], None, "power_setting"),
     ([0.0, 1.0, 2.0], [0.5], None, "power_setting"), ([0.0, 1.0, 2.0], [0.5, 0.5], [0.0, -1.0], "brake_force_n")],
)  # fmt: skip
def test_per_interval_refuses_what_a_segment_refuses(
    distance: list[float], setting: list[float], brake: list[float] | None, key: str
) -> None:
    with pytest.raises(ov.InputError, match=key):
        ProgramSegment.per_interval(np.array(distance), np.array(setting), None if brake is None else np.array(brake))
