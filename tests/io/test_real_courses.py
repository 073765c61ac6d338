"""The bundled real recordings: plausible cleaned profiles, and plans on them.

Measured (10 m grid, default cleaning): ``korita-zbevnica.gpx`` part 1 (8.6 km loop)
ascent 552 m raw -> 332 m cleaned, part 2 (6.3 km out and back) 361 m -> 257 m; gpxpy's
own smoothed count for the whole file is 704 m against 902 m raw and 589 m cleaned.
``4078723797.fit`` (barometric): 1340 m raw -> 1229 m cleaned, the Garmin Edge 1000
itself reports 1254 m (its session message); steepest cleaned grade 11.7 %.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import optivelo as ov
from optivelo.io import Track, bundled_course_path, course_from_track, read_track
from optivelo.io.courses import ImportedCourse
from optivelo.model.atmosphere import air_density_at_altitude, drag_coefficient_field

DEVICE_ASCENT_M = 1254.0
"""Total ascent the Garmin Edge 1000 reports in the FIT file's session message [m]."""


@pytest.fixture(scope="module")
def fit_track() -> Track:
    return read_track(bundled_course_path("4078723797.fit"))


@pytest.fixture(scope="module")
def korita() -> list[ImportedCourse]:
    path = bundled_course_path("korita-zbevnica.gpx")
    return [course_from_track(read_track(path, part=part)) for part in (1, 2)]


def test_whole_korita_file_asks_for_a_part() -> None:
    with pytest.raises(ov.InputError, match="holds 2 parts more than 500 m apart"):
        read_track(bundled_course_path("korita-zbevnica.gpx"))


def korita_file_lengths_m() -> tuple[float, float]:
    """The two parts' lengths [m] from the file itself: its points parsed by gpxpy, geodesics on WGS84 (pyproj).

    Part 1 is the file's second track segment (a loop); part 2 its third and fourth, 20 m apart, bridged by a
    straight line; the first segment is empty.
    """
    import gpxpy
    from pyproj import Geod

    with bundled_course_path("korita-zbevnica.gpx").open(encoding="utf-8") as stream:
        segments = [segment.points for track in gpxpy.parse(stream).tracks for segment in track.segments]
    geod = Geod(ellps="WGS84")

    def length(points: list) -> float:
        return float(geod.line_length([p.longitude for p in points], [p.latitude for p in points]))

    return length(segments[1]), length(segments[2] + segments[3])


def test_korita_profiles_are_plausible(korita: list[ImportedCourse]) -> None:
    (loop, out_and_back) = korita
    loop_m, out_and_back_m = korita_file_lengths_m()  # 8643.7 m and 6291.1 m on the map
    for imported, map_m in zip((loop, out_and_back), (loop_m, out_and_back_m), strict=True):
        assert imported.track is not None
        assert imported.track.length_m == pytest.approx(map_m, abs=1e-3)  # on the map
        # along the road: longer by about the sum of dh^2 / (2 dx), at most by the grade limit's sqrt(1 + 0.25^2)
        assert map_m < imported.course.length_m < map_m * math.hypot(1.0, 0.25)
    for imported, (low, high) in zip(korita, [(290.0, 380.0), (230.0, 290.0)], strict=True):
        report = imported.elevation
        assert report is not None
        assert report.raw_max_grade > 0.5  # raw GPS: tens of percent between grid points
        assert report.max_grade <= 0.25 + 1e-9  # the plausibility limit
        assert low < report.ascent_m < high
        assert report.ascent_m < 0.8 * report.raw_ascent_m
        x = imported.course.distance_m
        elevation = imported.course.elevation_m(x)
        assert elevation.min() > 715.0  # SOURCES.md: 722-1051 m
        assert elevation.max() < 1055.0


def test_fit_profile_matches_the_device(fit_track: Track) -> None:
    imported = course_from_track(fit_track)
    report = imported.elevation
    assert report is not None
    assert report.ascent_m == pytest.approx(DEVICE_ASCENT_M, rel=0.05)
    assert report.descent_m == pytest.approx(report.ascent_m, rel=0.02)  # it ends 12 m above its start
    assert report.max_grade < 0.2
    assert report.limited_m == 0.0


def test_fit_headings_follow_the_roads(fit_track: Track) -> None:
    course = course_from_track(fit_track).course
    assert course.heading_deg is not None
    heading = course.heading_deg(course.distance_m)
    turn = np.abs(np.diff(heading)) / np.diff(course.distance_m)
    assert np.percentile(turn, 90) < 1.0  # deg per m: smooth, bar the sharpest bends


def test_real_korita_profile_is_too_steep_for_the_paper_engine(korita: list[ImportedCourse]) -> None:
    coarse = course_from_track(korita[1].track, 50.0)  # type: ignore[arg-type]
    course = coarse.course
    problem = ov.Problem(
        course,
        ov.Rider(80.0, 900.0),
        ov.Resistance(drag_coefficient_field(0.3, course), ov.Field.constant(0.004 * 80.0 * 9.81)),
        ov.Boundary(5.0 / 3.6, 15.0 / 3.6),
        ov.Objective.min_energy(course.length_m / (15.0 / 3.6)),
    )
    with pytest.raises(ov.NotAdmissibleError, match="steep section"):
        ov.solve(problem, "exact")


def gentle_variant(imported: ImportedCourse, speed_mps: float) -> ov.Problem:
    """The real route flattened at its mean altitude, the air density of its real altitudes: what the engine can ride.

    The drag coefficient varies along the course with the real profile (about 4 %
    on the FIT ride), so the cruise speed varies too; still air.
    """
    course = imported.course
    x = course.distance_m
    flat = dataclasses.replace(course, elevation_m=ov.Field.constant(float(np.mean(course.elevation_m(x)))))
    return ov.Problem(
        flat,
        ov.Rider(80.0, 900.0),
        ov.Resistance(drag_coefficient_field(0.3, course), ov.Field.constant(0.004 * 80.0 * 9.81)),
        ov.Boundary(5.0 / 3.6, speed_mps),
        ov.Objective.min_energy(course.length_m / speed_mps),
    )


def test_gentle_korita_plan_solves_and_resimulates(korita: list[ImportedCourse]) -> None:
    plan = ov.solve(gentle_variant(korita[1], 30.0 / 3.6), "exact")
    assert plan.time_s == pytest.approx(korita[1].course.length_m / (30.0 / 3.6), rel=1e-6)
    assert plan.verification["time_error_s"] < 1e-6 * plan.time_s
    assert [p.kind for p in plan.phases][:2] == ["max-power", "cruise"]
    drag = plan.profile["drag_coefficient_kg_per_m"]
    low, high = air_density_at_altitude([1051.0, 722.0])  # the extremes of the file's elevations
    assert 1.0 < drag.max() / drag.min() < high / low


def test_gentle_fit_plan_solves_and_resimulates(fit_track: Track) -> None:
    imported = course_from_track(fit_track)
    plan = ov.solve(gentle_variant(imported, 30.0 / 3.6), "exact")
    assert plan.verification["energy_error_j"] < 1e-6 * plan.energy_j
    cruise = plan.phase("cruise")[0]
    assert cruise.end_m - cruise.start_m > 0.99 * imported.course.length_m


def braked_plan_problem(imported: ImportedCourse, time_s: float, brakes: bool = True) -> ov.Problem:
    """The rider of ``optivelo plan`` on a real course: 80 kg, 900 W, 3 m/s^2 brakes; from 5 km/h to the average."""
    course = imported.course
    return ov.Problem(
        course,
        ov.Rider(80.0, 900.0, brake_deceleration_mps2=3.0 if brakes else None),
        ov.Resistance(drag_coefficient_field(0.3, course), ov.Field.constant(0.004 * 80.0 * 9.81)),
        ov.Boundary(5.0 / 3.6, course.length_m / time_s),
        ov.Objective.min_energy(time_s),
    )


def check_braked_plan(plan: ov.Plan, time_s: float) -> None:
    """A verified plan in the time that never pushes and brakes at once, whose brakes only take work."""
    assert plan.time_s == pytest.approx(time_s, rel=1e-4)
    profile = plan.profile
    assert np.all(profile["power_setting"] * profile["brake_force_n"] == 0.0)
    assert np.all(profile["brake_force_n"] <= 80.0 * 3.0)
    assert profile["brake_work_j"][-1] > -1.0  # the split of eq. (12) closes to the trapezoidal rule's error
    assert np.all(profile["speed_mps"] >= plan.problem.boundary.floor_mps - 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(("part", "time_s"), [(1, 25 * 60.0), (2, 20 * 60.0)])
def test_korita_plans_with_brakes_by_collocation(korita: list[ImportedCourse], part: int, time_s: float) -> None:
    """Both parts end down a descent at the average speed: out of reach without brakes, braked into with them."""
    from optivelo.engines.collocation import solve_collocation

    coarse = course_from_track(korita[part - 1].track, 50.0)  # type: ignore[arg-type]
    with pytest.raises(ov.InfeasibleError, match=r"boundary\.end_speed_mps.*rider\.brake_deceleration_mps2"):
        solve_collocation(braked_plan_problem(coarse, time_s, brakes=False))
    plan = solve_collocation(braked_plan_problem(coarse, time_s))
    check_braked_plan(plan, time_s)
    assert plan.phases[0].kind == "max-power"  # out of the standing start
    assert plan.phases[-1].kind == "brake"
    assert plan.profile["brake_work_j"][-1] > 100.0
    # better than riding the whole course at one power in the same time (the paper's corollary 1 turns
    # this into: faster for the same energy; no constant power spends as little as the plan here)
    assert plan.energy_j < 0.95 * constant_power_energy_j(plan.problem, plan.time_s)


def constant_power_energy_j(problem: ov.Problem, time_s: float) -> float:
    """The energy [J] of the ride at the one constant power that takes ``time_s`` from A to B (any finishing speed)."""
    from scipy.optimize import brentq

    from optivelo.ride.simulate import PowerProgram, ProgramSegment, simulate

    x = problem.course.distance_m
    top = float(problem.rider.max_power(np.array(10.0)))

    def ride(power_w: float) -> tuple[float, float]:
        setting = np.full(x.shape, power_w / top)
        trajectory = simulate(problem, PowerProgram((ProgramSegment(x[0], x[-1], x, setting),)))
        assert trajectory.stalled_at_m is None, f"{power_w:.0f} W stalls at {trajectory.stalled_at_m:.0f} m"
        return float(trajectory.time_s[-1]), float(trajectory.energy_j[-1])

    power = brentq(lambda p: ride(p)[0] - time_s, 30.0, top, xtol=1e-3)
    return ride(power)[1]


@pytest.mark.slow
def test_fit_course_plans_with_brakes_by_collocation(fit_track: Track) -> None:
    """57.6 km with 1229 m of climbing: the grade changes faster than the mesh's steps, which the repair resolves."""
    from optivelo.engines.collocation import CollocationOptions, solve_collocation

    time_s = 2 * 3600.0 + 36 * 60.0
    coarse = course_from_track(fit_track, 100.0)
    plan = solve_collocation(braked_plan_problem(coarse, time_s), CollocationOptions(refinements=1))  # to be brief
    check_braked_plan(plan, time_s)
    assert len(plan.phase("coast")) > 5  # coasting down the descents, cruising up and along
    assert plan.verification["speed_error_mps"] < 1e-2
