"""The paper's Fig. 5 track as a real loop on the map: a GPX file read back rides like the built-in track."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pyproj import Geod

import optivelo as ov
from optivelo.engines.exact.cruise import cruise_speed
from optivelo.io import read_course
from optivelo.studies.examples import (
    FIG5_AVERAGE_SPEED_MPS,
    FIG5_LAP_LENGTH_M,
    FIG5_WIND_FROM_DEG,
    maronski1994_fig5_problem,
)

CENTRE_DEG = (52.2297, 21.0122)  # latitude, longitude: Warsaw
POINTS_PER_LAP = 400


def write_circle_gpx(path: Path, lap_length_m: float = FIG5_LAP_LENGTH_M, elevation_m: float = 50.0) -> Path:
    """A clockwise circle starting due west of the centre, heading north, closed on its first point."""
    radius = lap_length_m / (2.0 * np.pi)
    azimuth = 270.0 + 360.0 * np.arange(POINTS_PER_LAP + 1) / POINTS_PER_LAP
    n = azimuth.size
    longitude, latitude, _ = Geod(ellps="WGS84").fwd(
        np.full(n, CENTRE_DEG[1]), np.full(n, CENTRE_DEG[0]), azimuth, np.full(n, radius)
    )
    points = "\n".join(
        f'<trkpt lat="{lat:.9f}" lon="{lon:.9f}"><ele>{elevation_m}</ele></trkpt>'
        for lat, lon in zip(latitude, longitude, strict=True)
    )
    path.write_text(
        '<?xml version="1.0"?>\n<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">'
        f"<trk><name>circle</name><trkseg>\n{points}\n</trkseg></trk></gpx>\n",
        encoding="utf-8",
    )
    return path


@pytest.fixture(scope="module")
def circle_course(tmp_path_factory: pytest.TempPathFactory) -> ov.Course:
    return read_course(write_circle_gpx(tmp_path_factory.mktemp("circle") / "circle.gpx"))


def test_circle_reads_back_as_the_track(circle_course: ov.Course) -> None:
    # a 400-gon inscribed in the circle is 1e-5 shorter than it
    assert circle_course.length_m == pytest.approx(FIG5_LAP_LENGTH_M, rel=2e-5)
    x = circle_course.distance_m
    delta = 360.0 * x / circle_course.length_m
    assert circle_course.heading_deg is not None
    assert_allclose(circle_course.heading_deg(x), delta, atol=0.05)
    assert_allclose(circle_course.grade(x), 0.0, atol=1e-9)


@pytest.mark.parametrize("wind_speed_mps", [2.0, 5.0])
def test_fig5_cruise_speeds_from_a_gpx_loop(circle_course: ov.Course, wind_speed_mps: float) -> None:
    builtin = maronski1994_fig5_problem(wind_speed_mps)
    from_file = ov.Problem(
        course=circle_course,
        rider=builtin.rider,
        resistance=builtin.resistance,
        boundary=builtin.boundary,
        objective=ov.Objective.min_energy(circle_course.length_m / FIG5_AVERAGE_SPEED_MPS),
        wind=ov.Wind.vector(wind_speed_mps, FIG5_WIND_FROM_DEG),
    )
    delta = np.linspace(0.0, 360.0, 73)
    speeds = []
    for problem in (builtin, from_file):
        plan = ov.solve(problem, "exact")
        x = delta / 360.0 * problem.course.length_m
        speeds.append(cruise_speed(problem, problem.inputs(x), plan.lagrange_multiplier))
    assert_allclose(speeds[1], speeds[0], rtol=1e-3)
    assert np.ptp(speeds[0]) > 0.05 * wind_speed_mps  # the wind does change the cruise speed round the lap
