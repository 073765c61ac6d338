"""The course as ridden: distances along the road (3D), and cleaning that leaves a smooth profile alone."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

import optivelo as ov
from optivelo.engines.fastest import solve_fastest
from optivelo.io import import_course
from optivelo.io.elevation import ElevationCleaning, clean_elevation, elevation_noise_m, total_ascent_m

GEOD = Geod(ellps="WGS84")
STEP_M = 10.0
"""Spacing of the synthetic files' points on the map [m]."""


def smooth_grade(x: np.ndarray, climbs: list[tuple[float, float, float, float]]) -> np.ndarray:
    """Grade at map distances ``x`` [-]: per climb (start [m], length [m], grade [-], ramp [m]), cosine ramps."""
    grade = np.zeros_like(x)
    for start, length, top, ramp in climbs:
        s = x - start
        up = (s >= 0.0) & (s < ramp)
        full = (s >= ramp) & (s < length - ramp)
        down = (s >= length - ramp) & (s < length)
        grade[up] += top * 0.5 * (1.0 - np.cos(np.pi * s[up] / ramp))
        grade[full] += top
        grade[down] += top * 0.5 * (1.0 + np.cos(np.pi * (s[down] - length + ramp) / ramp))
    return grade


def profile(x: np.ndarray, climbs: list[tuple[float, float, float, float]]) -> tuple[np.ndarray, float]:
    """Elevation at ``x`` [m] (from 200 m, grades integrated on a 1 cm grid) and the road's length [m]."""
    fine = np.linspace(0.0, float(x[-1]), int(x[-1] * 100.0) + 1)
    grade = smooth_grade(fine, climbs)
    middle = 0.5 * (grade[1:] + grade[:-1])
    elevation = 200.0 + np.concatenate(([0.0], np.cumsum(middle * np.diff(fine))))
    road = float(np.sum(np.hypot(1.0, middle) * np.diff(fine)))
    return np.interp(x, fine, elevation), road


# a 6 km climb at 8 % with 300 m ramps, 1 km of flat on either side
CLIMB = [(1000.0, 6000.0, 0.08, 300.0)]
# the same with a 400 m wall of 10 % more (20 m ramps) in the middle of it
WALL = [*CLIMB, (3800.0, 400.0, 0.10, 20.0)]
LENGTH_M = 8000.0


def gpx_file(path: Path, elevation_m: np.ndarray) -> Path:
    """A GPX track heading north-east from 45 N 14 E, a point every :data:`STEP_M` on the map."""
    count = elevation_m.size
    lon, lat, _ = GEOD.fwd(np.full(count, 14.0), np.full(count, 45.0), np.full(count, 45.0), STEP_M * np.arange(count))
    points = "".join(
        f'<trkpt lat="{a:.10f}" lon="{o:.10f}"><ele>{h:.6f}</ele></trkpt>'
        for a, o, h in zip(lat, lon, elevation_m, strict=True)
    )
    path.write_text(
        '<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">'
        f"<trk><trkseg>{points}</trkseg></trk></gpx>"
    )
    return path


@pytest.fixture(scope="module")
def wall(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, float]:
    x = np.arange(0.0, LENGTH_M + 0.5, STEP_M)
    elevation, road = profile(x, WALL)
    return gpx_file(tmp_path_factory.mktemp("wall") / "wall.gpx", elevation), elevation, road


def test_the_course_is_as_long_as_the_road(wall: tuple[Path, np.ndarray, float]) -> None:
    path, elevation, road_m = wall
    for cleaning in (ElevationCleaning(), None):
        imported = import_course(path, cleaning=cleaning)
        assert imported.track is not None
        assert imported.track.length_m == pytest.approx(LENGTH_M, abs=1e-3)  # on the map
        assert imported.course.length_m == pytest.approx(road_m, rel=1e-4)  # along the road: 22 m more
        assert imported.course.length_m - LENGTH_M > 20.0
        course = imported.course
        assert course.elevation_m.at(course.end_m) - course.elevation_m.at(0.0) == pytest.approx(
            elevation[-1] - elevation[0], abs=0.05
        )


def test_the_plan_rides_the_road_and_the_weight_does_the_climb_work(wall: tuple[Path, np.ndarray, float]) -> None:
    path, elevation, road_m = wall
    course = import_course(path).course
    mass, rolling_n = 80.0, 0.004 * 80.0 * 9.81
    problem = ov.Problem(
        course,
        ov.Rider(mass, 400.0),
        ov.Resistance.constant(0.2, rolling_n),
        ov.Boundary(5.0 / 3.6, 5.0 / 3.6),
        ov.Objective.min_time(free_end_speed=True),
    )
    plan = solve_fastest(problem)
    x = plan.profile["distance_m"]
    assert x[-1] == pytest.approx(road_m, rel=1e-4)
    # rolling resistance is a constant force: its work is that force over the length ridden
    assert plan.profile["rolling_work_j"][-1] == pytest.approx(rolling_n * road_m, rel=1e-4)
    # the rider's work = drag + rolling + m g (h_B - h_A) + kinetic energy: the slope term is sin(theta)
    speed = plan.profile["speed_mps"]
    climb = mass * 9.81 * float(elevation[-1] - elevation[0])
    kinetic = 0.5 * mass * (speed[-1] ** 2 - speed[0] ** 2)
    split = plan.profile["drag_work_j"][-1] + plan.profile["rolling_work_j"][-1] + climb + kinetic
    assert plan.energy_j == pytest.approx(split, rel=1e-5)
    fine = np.linspace(0.0, course.end_m, 200_001)
    weight = mass * 9.81 * course.grade(fine)
    assert float(np.trapezoid(weight, fine)) == pytest.approx(climb, rel=1e-5)


def test_a_smooth_profile_passes_the_cleaning_unchanged() -> None:
    x = np.arange(0.0, LENGTH_M + 0.5, STEP_M)
    elevation, _ = profile(x, CLIMB)
    assert elevation_noise_m(x, elevation) < 0.01
    cleaned = clean_elevation(x, elevation, x)
    assert not cleaned.report.trend_filtered
    assert cleaned.report.ascent_m == pytest.approx(total_ascent_m(elevation), rel=0.005)
    grade_change = np.abs(np.diff(cleaned.elevation_m) - np.diff(elevation)) / STEP_M
    assert grade_change.max() < 0.002  # 0.2 percentage points
    assert cleaned.elevation_m.min() >= elevation.min() - 0.01  # no new extrema
    assert cleaned.elevation_m.max() <= elevation.max() + 0.01
    assert np.all(np.diff(cleaned.elevation_m) >= -1e-3)  # a climb stays a climb (to a millimetre)
    assert cleaned.report.largest_change_m < 0.05


def test_trend_filter_on_the_smooth_climb_would_have_changed_it() -> None:
    """The reason for the noise test: the trend filter forced on clean data breaks the tolerances."""
    x = np.arange(0.0, LENGTH_M + 0.5, STEP_M)
    elevation, _ = profile(x, CLIMB)
    forced = clean_elevation(x, elevation, x, ElevationCleaning(noise_threshold_m=0.0))
    assert forced.report.trend_filtered
    assert np.max(np.abs(np.diff(forced.elevation_m) - np.diff(elevation)) / STEP_M) > 0.002


def test_gps_noise_is_still_filtered() -> None:
    rng = np.random.default_rng(3)
    x = np.arange(0.0, LENGTH_M + 0.5, STEP_M)
    elevation, _ = profile(x, CLIMB)
    noisy = elevation + rng.normal(0.0, 1.0, x.size)
    cleaned = clean_elevation(x, noisy, x)
    assert cleaned.report.trend_filtered
    assert cleaned.report.noise_m == pytest.approx(1.0, rel=0.1)  # independent errors: the RMS is sigma
    assert total_ascent_m(noisy) > 1.5 * total_ascent_m(elevation)
    assert cleaned.report.ascent_m == pytest.approx(total_ascent_m(elevation), rel=0.03)


def test_no_cleaning_gives_the_raw_profile(tmp_path: Path) -> None:
    x = np.arange(0.0, 2000.5, STEP_M)
    raw = 100.0 + 0.05 * x + np.where(np.arange(x.size) == 100, 30.0, 0.0)  # a spike of 30 m at 1 km
    path = gpx_file(tmp_path / "spike.gpx", raw)
    imported = import_course(path, cleaning=None)
    assert imported.elevation is None
    road = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(raw)))))
    assert np.allclose(imported.course.elevation_m(road), raw, atol=1e-6)
    cleaned = import_course(path)
    assert cleaned.elevation is not None
    assert cleaned.elevation.largest_change_m == pytest.approx(30.0, abs=0.5)
    assert cleaned.elevation.largest_change_at_m == pytest.approx(1000.0 * math.hypot(1.0, 0.05), abs=STEP_M)
    assert "ascent 130 m -> 100 m" in cleaned.summary()
    assert re.search(r"largest change (29\.[5-9]|30\.[0-4]) m at 1\.00 km", cleaned.summary())


def test_a_scenario_can_leave_the_elevations_raw(tmp_path: Path) -> None:
    x = np.arange(0.0, 2000.5, STEP_M)
    raw = 100.0 + 0.05 * x + np.where(np.arange(x.size) == 100, 30.0, 0.0)
    path = gpx_file(tmp_path / "spike.gpx", raw)
    scenario = {
        "course": {"file": str(path), "clean_elevation": False},
        "rider": {"weight_n": 750, "max_power_w": 906},
        "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
        "boundary": {"start_speed_mps": 0, "end_speed_mps": 10},
        "objective": {"kind": "min-energy", "time_s": 400},
    }
    course = ov.load_scenario(scenario).course
    road = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(raw)))))
    assert np.allclose(course.elevation_m(road), raw, atol=1e-6)
    scenario["course"] = {"file": str(path)}
    assert ov.load_scenario(scenario).course.elevation_m.at(road[100]) < 160.0  # cleaned: the spike is gone
    scenario["course"] = {"file": str(path), "clean_elevation": "no"}
    with pytest.raises(ov.InputError, match=r"course\.clean_elevation: must be true or false"):
        ov.load_scenario(scenario)
