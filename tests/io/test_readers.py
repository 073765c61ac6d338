"""Reading GPX, TCX, FIT and CSV course files: distances, elevations, headings, parts, laps, and bad files."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pyproj import Geod

from optivelo import InputError
from optivelo.io import bundled_course_path, import_course, read_course, read_track

GEOD = Geod(ellps="WGS84")
Point = tuple[float, float, float | None]  # latitude [deg], longitude [deg], elevation [m] or None


def line(start: tuple[float, float], azimuth_deg: float, step_m: float, count: int, rise_m: float = 1.0) -> list[Point]:
    """Points every ``step_m`` along a geodesic, rising ``rise_m`` per step from 100 m."""
    lon, lat, _ = GEOD.fwd(
        np.full(count, start[1]), np.full(count, start[0]), np.full(count, azimuth_deg), step_m * np.arange(count)
    )
    return [(float(a), float(o), 100.0 + rise_m * i) for i, (a, o) in enumerate(zip(lat, lon, strict=True))]


def gpx(path: Path, segments: Sequence[Sequence[Point]], tag: str = "trk") -> Path:
    """A GPX 1.1 file, one track (or route) segment per list of points."""

    def point(p: Point, name: str) -> str:
        elevation = "" if p[2] is None else f"<ele>{p[2]}</ele>"
        return f'<{name} lat="{p[0]!r}" lon="{p[1]!r}">{elevation}</{name}>'

    if tag == "rte":
        body = "".join("<rte>" + "".join(point(p, "rtept") for p in s) + "</rte>" for s in segments)
    else:
        body = (
            "<trk><name>ride</name>"
            + "".join("<trkseg>" + "".join(point(p, "trkpt") for p in s) + "</trkseg>" for s in segments)
            + "</trk>"
        )
    path.write_text(f'<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">{body}</gpx>')
    return path


def tcx(path: Path, laps: Sequence[Sequence[tuple[Point, float]]]) -> Path:
    """A TCX activity, one lap (with one track) per list of (point, distance [m])."""
    laps_xml = "".join(
        "<Lap><Track>"
        + "".join(
            f"<Trackpoint><Position><LatitudeDegrees>{p[0]!r}</LatitudeDegrees><LongitudeDegrees>{p[1]!r}"
            f"</LongitudeDegrees></Position><AltitudeMeters>{p[2]}</AltitudeMeters>"
            f"<DistanceMeters>{d}</DistanceMeters></Trackpoint>"
            for p, d in lap
        )
        + "</Track></Lap>"
        for lap in laps
    )
    path.write_text(
        '<?xml version="1.0"?><TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/'
        f'TrainingCenterDatabase/v2"><Activities><Activity Sport="Biking">{laps_xml}</Activity></Activities>'
        "</TrainingCenterDatabase>"
    )
    return path


def test_gpx_line_distances_elevations_headings(tmp_path: Path) -> None:
    points = line((45.0, 14.0), 30.0, 20.0, 101)
    course = read_course(gpx(tmp_path / "line.gpx", [points]), resolution_m=10.0, cleaning=None)
    assert course.name == "line"
    road_m = 2000.0 * math.hypot(1.0, 0.05)  # along the road: 2 km on the map rising 100 m
    assert course.length_m == pytest.approx(road_m, abs=1e-6)
    assert course.distance_m[1] - course.distance_m[0] == pytest.approx(road_m / 201, abs=1e-9)
    assert_allclose(course.elevation_m([0.0, road_m / 2.0, road_m]), [100.0, 150.0, 200.0], atol=1e-6)
    assert_allclose(course.grade([road_m / 4.0]), [0.05 / math.hypot(1.0, 0.05)], atol=1e-9)  # sin, not tan
    assert course.heading_deg is not None
    # the forward azimuth of a geodesic drifts slowly with longitude: 30 deg at the start
    assert_allclose(course.heading_deg([0.0, road_m / 2.0]), [30.0, 30.0], atol=0.02)
    assert_allclose(course.columns["latitude_deg"][[0, -1]], [points[0][0], points[-1][0]])


def test_gpx_routes_when_no_tracks(tmp_path: Path) -> None:
    track = read_track(gpx(tmp_path / "route.gpx", [line((45.0, 14.0), 0.0, 50.0, 11)], tag="rte"))
    assert track.length_m == pytest.approx(500.0, abs=1e-6)


def test_close_segments_are_joined_far_ones_are_parts(tmp_path: Path) -> None:
    first = line((45.0, 14.0), 90.0, 20.0, 51)
    second = line((45.0, 14.0 + 0.014), 90.0, 20.0, 51)  # starts about 100 m further east
    joined = read_track(gpx(tmp_path / "joined.gpx", [first, second]))
    gap = GEOD.inv(first[-1][1], first[-1][0], second[0][1], second[0][0])[2]
    assert 90.0 < gap < 110.0
    assert joined.length_m == pytest.approx(2000.0 + gap, rel=1e-9)
    far = gpx(tmp_path / "far.gpx", [first, line((46.0, 14.0), 90.0, 20.0, 51)])
    with pytest.raises(InputError, match=r"far\.gpx: holds 2 parts .* part=N") as error:
        read_track(far)
    assert "part 1: track 1 'ride', segment 1, 51 points, 1.00 km" in str(error.value)
    assert read_track(far, part=2).name == "far part 2"
    with pytest.raises(InputError, match="not a part 3"):
        read_track(far, part=3)
    assert read_track(far, max_gap_m=200_000.0).length_m > 100_000.0


def test_duplicate_points_are_dropped(tmp_path: Path) -> None:
    points = line((45.0, 14.0), 0.0, 25.0, 5)
    doubled = [p for p in points for _ in range(2)]
    track = read_track(gpx(tmp_path / "dup.gpx", [doubled]))
    assert track.dropped_points == 5
    assert_allclose(track.distance_m, 25.0 * np.arange(5), atol=1e-6)
    with pytest.raises(InputError, match="all 4 points are at the same place"):
        read_track(gpx(tmp_path / "still.gpx", [[points[0]] * 4]))


def test_tcx_uses_its_own_distances(tmp_path: Path) -> None:
    points = line((50.0, 6.0), 180.0, 10.0, 21)
    distances = 10.5 * np.arange(21)
    laps = [list(zip(points[:11], distances[:11], strict=True)), list(zip(points[11:], distances[11:], strict=True))]
    path = tcx(tmp_path / "ride.tcx", laps)
    track = read_track(path)
    assert track.distance_source == "file"
    assert track.length_m == pytest.approx(210.0)
    assert read_track(path, distance_source="geodesic").length_m == pytest.approx(200.0, abs=1e-6)
    course = read_course(path, resolution_m=10.0)
    assert course.heading_deg is not None
    assert_allclose(course.heading_deg(course.distance_m), 180.0, atol=1e-3)


def _fit_file_summary(path: Path) -> dict[str, float]:
    """What the device wrote, decoded with fitdecode directly: the session's total distance, the records' distances
    and altitudes (the reference the reader is checked against, not the reader's own output).
    """
    import fitdecode

    distance: list[float] = []
    altitude: list[float] = []
    total = math.nan
    with fitdecode.FitReader(str(path)) as reader:
        for frame in reader:
            if not isinstance(frame, fitdecode.FitDataMessage):
                continue
            if frame.name == "session":
                total = float(frame.get_value("total_distance"))
            elif frame.name == "record":
                distance.append(float(frame.get_value("distance", fallback=math.nan)))
                value = frame.get_value("enhanced_altitude", fallback=None)
                altitude.append(math.nan if value is None else float(value))
    d = np.asarray(distance)
    return {
        "total_distance_m": total,
        "first_distance_m": float(d[0]),
        "repeated": int(np.sum(np.diff(d) <= 0.0)),
        "min_altitude_m": float(np.nanmin(altitude)),
        "max_altitude_m": float(np.nanmax(altitude)),
    }


def test_fit_bundled_ride() -> None:
    """The bundled ride against the file's own fields: the device's session total_distance (57567.24 m) less the
    first record's distance (0.01 m), the records that add no distance (stopped), the records' altitude extremes.
    """
    path = bundled_course_path("4078723797.fit")
    device = _fit_file_summary(path)
    track = read_track(path)
    assert track.distance_source == "file"
    assert track.length_m == pytest.approx(device["total_distance_m"] - device["first_distance_m"], abs=1e-6)
    assert track.dropped_points == device["repeated"]  # records while stopped add no distance
    assert np.nanmin(track.elevation_m) == pytest.approx(device["min_altitude_m"], abs=1e-6)
    assert np.nanmax(track.elevation_m) == pytest.approx(device["max_altitude_m"], abs=1e-6)
    assert track.has_positions


def test_loops_in_laps(tmp_path: Path) -> None:
    side = 250.0
    corners = [(45.0, 14.0)]
    for azimuth in (90.0, 180.0, 270.0):
        lon, lat, _ = GEOD.fwd(corners[-1][1], corners[-1][0], azimuth, side)
        corners.append((lat, lon))
    points = [
        p for (a, b), azimuth in zip(corners, (90.0, 180.0, 270.0, 0.0), strict=True)
        for p in line((a, b), azimuth, 25.0, 10)
    ]  # fmt: skip
    path = gpx(tmp_path / "square.gpx", [points])
    one = import_course(path, resolution_m=5.0)
    three = import_course(path, resolution_m=5.0, laps=3)
    lap = one.track.length_m + one.track.closing_gap_m()  # type: ignore[union-attr]
    assert lap == pytest.approx(4 * side, rel=1e-4)
    assert three.course.length_m == pytest.approx(3 * lap)
    assert three.course.name == "square x 3"
    x = np.array([125.0, 375.0, 625.0, 875.0])  # the middles of the sides
    heading = three.course.heading_deg
    assert heading is not None
    assert_allclose(np.mod(heading(x + lap), 360.0), np.mod(heading(x), 360.0), atol=1e-6)
    open_line = gpx(tmp_path / "open.gpx", [line((45.0, 14.0), 0.0, 100.0, 11)])
    with pytest.raises(InputError, match="is not a loop: its end is 1000 m from its start"):
        import_course(open_line, laps=2)
    with pytest.raises(InputError, match="laps"):
        import_course(path, laps=0)


def test_csv_goes_to_the_csv_reader(tmp_path: Path) -> None:
    path = tmp_path / "route.csv"
    path.write_text("distance_m,elevation_m\n0,100\n500,110\n1000,100\n")
    assert read_course(path).length_m == 1000.0
    with pytest.raises(InputError, match="laps and part apply to GPX"):
        read_course(path, laps=2)


# -- bad files -------------------------------------------------------------------------------------


def test_truncated_xml(tmp_path: Path) -> None:
    text = gpx(tmp_path / "whole.gpx", [line((45.0, 14.0), 0.0, 10.0, 20)]).read_text()
    truncated = tmp_path / "truncated.gpx"
    truncated.write_text(text[: len(text) // 2])
    with pytest.raises(InputError, match=r"truncated\.gpx: is not well-formed XML"):
        read_course(truncated)
    points = line((45.0, 14.0), 0.0, 10.0, 20)
    whole = tcx(tmp_path / "whole.tcx", [[(p, 10.0 * i) for i, p in enumerate(points)]]).read_text()
    (tmp_path / "truncated.tcx").write_text(whole[:-40])
    with pytest.raises(InputError, match=r"truncated\.tcx: is not well-formed XML"):
        read_course(tmp_path / "truncated.tcx")


def test_truncated_fit(tmp_path: Path) -> None:
    path = tmp_path / "cut.fit"
    path.write_bytes(bundled_course_path("4078723797.fit").read_bytes()[:5000])
    whole = read_track(bundled_course_path("4078723797.fit"))
    track = read_track(path)  # read up to the break, saying where
    assert 2 <= track.distance_m.size < whole.distance_m.size
    assert any("cut short at byte 5000 of 5000" in note for note in track.notes)
    (tmp_path / "text.fit").write_text("not a FIT file")
    with pytest.raises(InputError, match=r"text\.fit: is not a readable FIT file"):
        read_course(tmp_path / "text.fit")


def test_a_cut_fit_names_the_last_record_by_the_time_fitdecode_reads_for_it(tmp_path: Path) -> None:
    """The reader converts the timestamps itself: as fitdecode's default data processor does (UTC datetimes)."""
    import fitdecode

    data = bundled_course_path("4078723797.fit").read_bytes()[:5000]
    path = tmp_path / "cut.fit"
    path.write_bytes(data)
    times = []
    with pytest.raises(fitdecode.FitEOFError), fitdecode.FitReader(path) as reader:  # the default processor
        times.extend(frame.get_value("timestamp") for frame in reader
                     if isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record")
    assert times[-1].tzinfo is not None
    (note,) = [note for note in read_track(path).notes if "cut short" in note]
    assert f"after record {len(times)} of {times[-1]:%Y-%m-%d %H:%M:%S}" in note


def test_no_track_points(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"empty\.gpx: has no track points \(2 empty segments\)"):
        read_course(gpx(tmp_path / "empty.gpx", [[], []]))
    with pytest.raises(InputError, match=r"nothing\.gpx: has no track points \(no segments\)"):
        read_course(gpx(tmp_path / "nothing.gpx", []))


def test_no_elevation_unless_flat_is_asked_for(tmp_path: Path) -> None:
    points = [(lat, lon, None) for lat, lon, _ in line((45.0, 14.0), 0.0, 10.0, 30)]
    path = gpx(tmp_path / "noele.gpx", [points])
    with pytest.raises(InputError, match=r"noele\.gpx: has no elevations; .*flat_if_missing=True"):
        read_course(path)
    flat = read_course(path, flat_if_missing=True)
    assert_allclose(flat.grade(flat.distance_m), 0.0)
    zeros = gpx(tmp_path / "zeros.gpx", [[(lat, lon, 0.0) for lat, lon, _ in points]])
    with pytest.raises(InputError, match="only elevations of 0 m"):
        read_course(zeros)


def test_some_missing_elevations_are_interpolated(tmp_path: Path) -> None:
    points = line((45.0, 14.0), 0.0, 10.0, 11, rise_m=2.0)
    points[5] = (points[5][0], points[5][1], None)
    course = read_course(gpx(tmp_path / "gap.gpx", [points]), resolution_m=10.0, cleaning=None)
    assert float(course.elevation_m(5.0 * math.hypot(10.0, 2.0))) == pytest.approx(110.0, abs=1e-6)


def test_distances_going_backwards(tmp_path: Path) -> None:
    points = line((45.0, 14.0), 0.0, 10.0, 5)
    path = tcx(tmp_path / "back.tcx", [[(p, d) for p, d in zip(points, [0.0, 10.0, 20.0, 15.0, 30.0], strict=True)]])
    with pytest.raises(InputError, match=r"back\.tcx: point 4 \(track 1\): distance 15.00 m after 20.00 m"):
        read_course(path)
    assert read_course(path, distance_source="geodesic").length_m == pytest.approx(4.0 * math.hypot(10.0, 1.0))


def test_other_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_course(tmp_path / "missing.gpx")
    (tmp_path / "blank.gpx").write_text("")
    with pytest.raises(InputError, match=r"blank\.gpx: is empty"):
        read_course(tmp_path / "blank.gpx")
    (tmp_path / "route.kml").write_text("<kml/>")
    with pytest.raises(InputError, match=r"unknown kind of course file '\.kml'"):
        read_course(tmp_path / "route.kml")
    (tmp_path / "bad.gpx").write_text('<gpx><trk><trkseg><trkpt lat="north" lon="1"/></trkseg></trk></gpx>')
    with pytest.raises(InputError, match=r"bad\.gpx: is not a valid GPX file"):
        read_course(tmp_path / "bad.gpx")
    bad_tcx = tmp_path / "bad.tcx"
    bad_tcx.write_text("<TrainingCenterDatabase><Track><Trackpoint><AltitudeMeters>high</AltitudeMeters>"
                       "</Trackpoint></Track></TrainingCenterDatabase>")  # fmt: skip
    with pytest.raises(InputError, match=r"bad\.tcx: track 1: AltitudeMeters 'high' is not a number"):
        read_course(bad_tcx)
    with pytest.raises(InputError, match="no bundled file 'nowhere'"):
        bundled_course_path("nowhere")
