"""The boundary arcs by the compiled Dormand-Prince cells against scipy's DOP853 (the pure-Python path kept for a
rider whose N(v) is a Python function), arc by arc and through whole exact plans."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np
import pytest
from scipy.integrate import quad

import optivelo as ov
from optivelo.engines.exact import family
from optivelo.engines.exact.construction import solve_exact
from optivelo.model.course import maronski1994_fig2
from optivelo.model.rider import PowerTable
from optivelo.ride.arcs import BoundaryArc
from optivelo.studies.examples import maronski1994_fig3_problem, maronski1994_fig5_problem


def fig3(resolution_m: float = 100.0) -> ov.Problem:
    return replace(maronski1994_fig3_problem(), course=maronski1994_fig2(resolution_m=resolution_m))


@pytest.mark.parametrize(("forward", "setting"), [(True, 1.0), (True, 0.0), (False, 1.0), (False, 0.0)])
def test_compiled_arcs_agree_with_dop853(forward: bool, setting: float) -> None:
    problem = fig3()
    ours = BoundaryArc(problem, forward, setting).complete()
    scipy = BoundaryArc(problem, forward, setting, compiled=False).complete()
    assert ours.stop_reason == scipy.stop_reason
    assert ours.stop_m == pytest.approx(scipy.stop_m, abs=1e-7)
    grid = problem.course.distance_m
    x = grid[ours.covers(grid) & scipy.covers(grid)]
    x = np.concatenate((x, 0.5 * (x[1:] + x[:-1])))  # nodes and points between them (one step from a cell's start)
    a, b = ours.state(x), scipy.state(x)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-9)  # speed
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, atol=1e-9)  # time
    np.testing.assert_allclose(a[2], b[2], rtol=1e-9, atol=1e-5)  # energy


@pytest.mark.parametrize(
    "problem",
    [
        fig3(10.0),
        replace(fig3(), rider=ov.Rider(76.45, PowerTable.from_samples([0.0, 10.0, 20.0], [950.0, 906.0, 800.0]))),
        maronski1994_fig5_problem(4.0),
    ],
    ids=["fig3", "power-table", "fig5-wind"],
)
def test_compiled_and_scipy_arcs_give_the_same_plans(problem: ov.Problem, monkeypatch: pytest.MonkeyPatch) -> None:
    compiled = solve_exact(problem)
    monkeypatch.setattr(family, "BoundaryArc", partial(BoundaryArc, compiled=False))
    scipy = solve_exact(problem)
    assert compiled.time_s == pytest.approx(scipy.time_s, rel=1e-9)
    assert compiled.energy_j == pytest.approx(scipy.energy_j, rel=1e-9)
    assert compiled.lagrange_multiplier == pytest.approx(scipy.lagrange_multiplier, rel=1e-8)
    for a, b in zip(compiled.phases, scipy.phases, strict=True):
        assert a.kind == b.kind
        assert a.start_m == pytest.approx(b.start_m, abs=1e-6)
        assert a.end_m == pytest.approx(b.end_m, abs=1e-6)


def _standing(problem: ov.Problem) -> ov.Problem:
    return replace(problem, boundary=ov.Boundary(0.0, problem.boundary.end_speed_mps))


def test_full_power_from_standing_matches_the_quadrature() -> None:
    """On the flat, without wind: ``x(v) = int_0^v m u^2 du / (N - u R(u))``, ``t(v) = int_0^v m u du / (...)``."""
    problem = _standing(replace(fig3(10.0), course=maronski1994_fig2(length_m=2000.0, hill_height_m=0.0,
                                                                      resolution_m=10.0)))
    mass, power = problem.rider.mass_kg, 906.0
    drag, rolling = 0.189, 5.0

    def excess(u: float) -> float:
        return power - u * (drag * u * u + rolling)

    arc = BoundaryArc(problem, forward=True, power_setting=1.0).complete()
    assert arc.stop_reason == "end"
    assert arc.steps_m[0] == 0.0
    assert np.all(np.diff(arc.steps_m) > 0.0)
    speeds = np.array([0.5, 0.999, 1.001, 2.0, 5.0, 10.0, 15.0])  # the first inside the launch (3.5 mm)
    x = np.array([quad(lambda u: mass * u**2 / excess(u), 0.0, v, epsabs=0, epsrel=1e-13)[0] for v in speeds])
    t = np.array([quad(lambda u: mass * u / excess(u), 0.0, v, epsabs=0, epsrel=1e-13)[0] for v in speeds])
    assert x[0] < 0.01
    assert x[-1] < 1900.0
    state = arc.state(x)
    after = speeds > 1.0  # inside the launch (in time, its distance to 1e-9 m) v ~ x^(1/3): to 1e-6
    for part, rtol in ((after, 1e-9), (~after, 1e-6)):
        np.testing.assert_allclose(state[0, part], speeds[part], rtol=rtol)
        np.testing.assert_allclose(state[1, part], t[part], rtol=rtol, atol=1e-9)  # the integrator's atol of t
        np.testing.assert_allclose(state[2, part], power * t[part], rtol=rtol, atol=1e-6)  # E = N t; atol of E


@pytest.mark.parametrize("setting", [1.0, 0.0])
def test_compiled_arcs_from_standing_agree_with_dop853(setting: float) -> None:
    problem = _standing(fig3(10.0))
    ours = BoundaryArc(problem, True, setting).complete()
    scipy = BoundaryArc(problem, True, setting, compiled=False).complete()
    assert (ours.stop_reason, ours.stop_m) == (scipy.stop_reason, pytest.approx(scipy.stop_m, abs=1e-7))
    grid = problem.course.distance_m
    x = grid[ours.covers(grid) & scipy.covers(grid)]
    x = np.concatenate((x, 0.5 * (x[1:] + x[:-1]), [1e-4, 1e-3]))
    a, b = ours.state(x), scipy.state(x)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-9)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a[2], b[2], rtol=1e-9, atol=1e-5)


def test_compiled_and_scipy_arcs_give_the_same_plans_from_standing(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = _standing(fig3(10.0))
    compiled = solve_exact(problem)
    monkeypatch.setattr(family, "BoundaryArc", partial(BoundaryArc, compiled=False))
    scipy = solve_exact(problem)
    assert compiled.time_s == pytest.approx(scipy.time_s, rel=1e-9)
    assert compiled.energy_j == pytest.approx(scipy.energy_j, rel=1e-9)
    assert [a.kind for a in compiled.phases] == [b.kind for b in scipy.phases]


def test_a_launch_that_falls_back_below_the_floor_stalls_as_integrate_state() -> None:
    """60 W from standing into a 40 % wall: 1.29 m/s at most, under the floor (5 km/h), then back down to a crawl.

    Below the floor the arc stops where the speed falls back to half the launch speed (0.5 m/s), as scipy's.
    """
    x = np.arange(0.0, 101.0)
    course = ov.Course.from_samples(x, np.concatenate(([0.0, 0.0], 0.4 * np.arange(1.0, 100.0))))
    problem = ov.Problem(course, ov.Rider(80.0, 60.0), ov.Resistance(ov.Field.constant(0.2), ov.Field.constant(4.0)),
                         ov.Boundary(0.0, 10.0), ov.Objective.min_time(free_end_speed=True))
    ours = BoundaryArc(problem, True, 1.0).complete()
    scipy = BoundaryArc(problem, True, 1.0, compiled=False).complete()
    assert ours.stop_reason == scipy.stop_reason == "floor"
    assert ours.stop_m == pytest.approx(scipy.stop_m, abs=1e-8)
    assert float(ours.speed(ours.stop_m)[0]) == pytest.approx(0.5, abs=1e-9)
    assert float(np.max(ours.speed(np.linspace(0.0, ours.stop_m, 200)))) < problem.boundary.floor_mps


def test_full_power_arc_from_standing_agrees_with_the_fixed_law_ride() -> None:
    """The arc a free finish takes its highest finishing speed from, against ``ride_fixed_law``'s full power."""
    from optivelo.ride.fixed_laws import FULL_POWER, ride_fixed_law

    problem = _standing(fig3(10.0))
    arc = BoundaryArc(problem, True, 1.0).complete()
    ride = ride_fixed_law(problem, FULL_POWER, floor_mps=problem.boundary.floor_mps * (1.0 - 1e-9))
    assert arc.stop_reason == ride.reason == "end"
    np.testing.assert_allclose(arc.state(ride.distance_m)[:3], ride.states[:3], rtol=1e-9, atol=1e-9)
