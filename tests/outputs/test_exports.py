"""Exports: CSV and JSON round trips, FIT decoded by fitdecode, GPX reparsed by gpxpy, GeoJSON, atomic writes."""

from __future__ import annotations

import dataclasses
import json
import os
from datetime import UTC, datetime, timedelta

import fitdecode
import gpxpy
import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import optivelo as ov
from optivelo import InputError
from optivelo.outputs.exports import (
    DEFAULT_ORIGIN_DEG,
    EARTH_RADIUS_M,
    POWER_NAMESPACE,
    TRACK_POINT_NAMESPACE,
    csv_text,
    dead_reckoning,
    fit_bytes,
    geojson_dict,
    gpx_text,
    route_track,
    write_outputs,
)
from optivelo.outputs.segments import segments_frame
from optivelo.ride.plan import PROFILE_KEYS, write_atomically
from optivelo.studies.examples import maronski1994_fig5_problem
from tests.helpers import paper_problem

START = datetime(2024, 5, 1, 8, 0, tzinfo=UTC)


@pytest.fixture(scope="module")
def plan():
    """A short hilly course in the paper's setting, on few points to keep the parsers quick."""
    course = ov.maronski1994_fig2(length_m=5000.0, hill_height_m=20.0, resolution_m=50.0)
    return ov.solve(paper_problem(course=course, objective=ov.Objective.min_energy(450.0)), "exact")


@pytest.fixture(scope="module")
def steady(plan):
    return segments_frame(plan, by="steady")


@pytest.fixture(scope="module")
def written(plan, steady, tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs")
    paths = {kind: folder / f"plan.{kind}" for kind in ("fit", "gpx", "csv", "geojson", "json")}
    result = write_outputs(plan, segments=steady, start_time=START, **paths)
    assert result == [paths[kind] for kind in ("fit", "gpx", "csv", "geojson", "json")]
    return paths


def _messages(path):
    with fitdecode.FitReader(path, check_crc=fitdecode.CrcCheck.RAISE) as reader:
        return [frame for frame in reader if isinstance(frame, fitdecode.FitDataMessage)]


def _great_circle_m(lat1, lon1, lat2, lon2):
    lat1, lon1, lat2, lon2 = map(np.radians, (lat1, lon1, lat2, lon2))
    a = np.sin((lat2 - lat1) / 2) ** 2 + np.cos(lat1) * np.cos(lat2) * np.sin((lon2 - lon1) / 2) ** 2
    return 2.0 * EARTH_RADIUS_M * np.arcsin(np.sqrt(a))


def test_csv_round_trip(plan, written):
    frame = pd.read_csv(written["csv"])
    assert list(frame.columns) == list(PROFILE_KEYS)
    for key in PROFILE_KEYS:
        assert np.array_equal(frame[key].to_numpy(), plan.profile[key]), key


def test_csv_carries_further_profile_arrays(plan):
    profile = {**plan.profile, "w_prime_balance_j": np.linspace(20e3, 5e3, plan.profile["time_s"].size)}
    with_balance = dataclasses.replace(plan, profile=profile)
    header = csv_text(with_balance).splitlines()[0].split(",")
    assert header == [*PROFILE_KEYS, "w_prime_balance_j"]


def test_csv_is_pandas_text(plan):
    """Written without pandas, the CSV is pandas' to_csv of the profile, special numbers included (NaN empty)."""
    profile = {key: np.asarray(value, dtype=float) for key, value in plan.profile.items()}
    profile["w_prime_balance_j"] = np.resize(
        [np.nan, np.inf, -0.0, 1e16, 1e-05, 0.1, 123456789.125, -5.0], profile["distance_m"].size
    )
    odd = dataclasses.replace(plan, profile=profile)
    keys = [*PROFILE_KEYS, "w_prime_balance_j"]
    assert csv_text(odd) == pd.DataFrame({key: profile[key] for key in keys}).to_csv(index=False, lineterminator="\n")
    frame = pd.DataFrame({key: profile[key] for key in PROFILE_KEYS})
    assert csv_text(plan) == frame.to_csv(index=False, lineterminator="\n")  # no number missing


def test_json_round_trip(plan, written):
    data = json.loads(written["json"].read_text(encoding="utf-8"))
    assert data == json.loads(plan.to_json())
    assert data["time_s"] == plan.time_s
    assert data["energy_j"] == plan.energy_j
    assert np.array_equal(data["profile"]["speed_mps"], plan.profile["speed_mps"])


def test_fit_workout_carries_the_power_targets(plan, steady, written):
    messages = _messages(written["fit"])
    names = [m.name for m in messages]
    assert names == ["file_id", "workout", *["workout_step"] * len(steady)]
    file_id, workout, *steps = messages
    assert file_id.get_value("type") == "workout"
    assert file_id.get_value("time_created") == START
    assert workout.get_value("sport") == "cycling"
    assert workout.get_value("num_valid_steps") == len(steady)
    assert workout.get_value("wkt_name") == plan.problem.course.name
    for step, row in zip(steps, steady.itertuples(), strict=True):
        assert step.get_value("duration_type") == "distance"
        assert step.get_value("duration_distance") == pytest.approx(row.length_m, abs=0.005)
        assert step.get_value("target_type") == "power"
        # Absolute power targets are watts plus 1000 (below 1000 they would be percent of FTP).
        low = step.get_value("custom_target_power_low") - 1000
        high = step.get_value("custom_target_power_high") - 1000
        assert low <= row.power_w <= high
        assert high - low == pytest.approx(20.0, abs=1.0)
        assert step.get_value("secondary_target_type") == "speed"
        speed_low = step.get_value("secondary_custom_target_speed_low")
        speed_high = step.get_value("secondary_custom_target_speed_high")
        assert speed_low <= row.speed_mps <= speed_high
    total = sum(step.get_value("duration_distance") for step in steps)
    assert total == pytest.approx(plan.problem.course.length_m, abs=0.005 * len(steps))


def test_fit_course_rides_the_plan(plan, tmp_path):
    path = write_atomically(tmp_path / "course.fit", fit_bytes(plan, "course", start_time=START))
    messages = _messages(path)
    records = [m for m in messages if m.name == "record"]
    assert [m.name for m in messages[:4]] == ["file_id", "course", "lap", "event"]
    assert messages[0].get_value("type") == "course"
    assert messages[-1].name == "event"
    assert messages[-1].get_value("event_type") == "stop_disable_all"
    assert len(records) == plan.profile["distance_m"].size
    assert records[0].get_value("timestamp") == START
    assert records[-1].get_value("timestamp") == START + timedelta(seconds=round(plan.time_s))
    assert records[-1].get_value("distance") == pytest.approx(5000.0, abs=0.01)
    semicircle = 180.0 / 2**31
    assert records[0].get_value("position_lat") * semicircle == pytest.approx(DEFAULT_ORIGIN_DEG[0], abs=1e-6)
    speeds = np.array([r.get_value("speed") for r in records])
    assert_allclose(speeds, plan.profile["speed_mps"], atol=6e-4)
    lap = messages[2]
    assert lap.get_value("total_distance") == pytest.approx(5000.0)
    assert lap.get_value("total_elapsed_time") == pytest.approx(plan.time_s, abs=1e-3)


def test_fit_kind_must_be_known(plan):
    with pytest.raises(InputError) as error:
        fit_bytes(plan, "activity")  # type: ignore[arg-type]
    assert error.value.field == "fit.kind"


def test_gpx_reparses_with_targets(plan, written):
    gpx = gpxpy.parse(written["gpx"].read_text(encoding="utf-8"))
    (track,) = gpx.tracks
    (segment,) = track.segments
    points = segment.points
    profile = plan.profile
    assert len(points) == profile["distance_m"].size
    assert (points[0].latitude, points[0].longitude) == pytest.approx(DEFAULT_ORIGIN_DEG)
    assert points[0].time == START
    assert (points[-1].time - points[0].time).total_seconds() == pytest.approx(plan.time_s, abs=1e-3)
    assert gpx.length_2d() == pytest.approx(5000.0, rel=5e-3)  # gpxpy's own Earth model
    assert_allclose([p.elevation for p in points], profile["elevation_m"], atol=0.006)
    assert "dead reckoning" in gpx.description
    speed = np.array([float(p.extensions[0].find(f"{{{TRACK_POINT_NAMESPACE}}}speed").text) for p in points])
    power = np.array([float(p.extensions[1].text) for p in points])
    assert points[0].extensions[1].tag == f"{{{POWER_NAMESPACE}}}PowerInWatts"
    assert_allclose(speed, profile["speed_mps"], atol=6e-4)
    assert_allclose(power, profile["power_w"], atol=0.5)


def test_gpx_is_elementtrees_text(plan):
    """The track points formatted in bulk are the text ElementTree writes for the whole document."""
    from xml.etree import ElementTree

    from optivelo.outputs import exports

    text = gpx_text(plan, start_time=START)
    root = ElementTree.fromstring(text.encode("utf-8"))
    segment = root.find(f"{{{exports.GPX_NAMESPACE}}}trk/{{{exports.GPX_NAMESPACE}}}trkseg")
    assert segment is not None
    assert len(segment) == plan.profile["distance_m"].size
    for element in root.iter():  # back to the tree before indenting, then indented again
        element.tail = None
        if len(element):
            element.text = None
    ElementTree.indent(root, space=" ")
    assert ElementTree.tostring(root, encoding="unicode", xml_declaration=True) + "\n" == text


def test_geojson_route_and_segments(plan, steady, written):
    data = json.loads(written["geojson"].read_text(encoding="utf-8"))
    assert data["type"] == "FeatureCollection"
    route, *pieces = data["features"]
    assert route["geometry"]["type"] == "LineString"
    assert len(route["geometry"]["coordinates"]) == plan.profile["distance_m"].size
    longitude, latitude, elevation = route["geometry"]["coordinates"][0]  # RFC 7946: longitude first
    assert (latitude, longitude) == pytest.approx(DEFAULT_ORIGIN_DEG)
    assert elevation == pytest.approx(0.0)
    assert route["properties"]["synthetic_positions"] is True
    assert route["properties"]["time_s"] == pytest.approx(plan.time_s)
    assert len(pieces) == len(steady)
    for piece, row in zip(pieces, steady.itertuples(), strict=True):
        assert piece["properties"]["kind"] == "segment"
        assert piece["properties"]["power_w"] == pytest.approx(row.power_w)
        assert piece["properties"]["phase"] == row.phase
        assert f"{row.power_w:.0f} W" in piece["properties"]["label"]
        coordinates = np.array(piece["geometry"]["coordinates"])
        # A straight route north: each piece is as long as its segment.
        length = _great_circle_m(coordinates[0, 1], coordinates[0, 0], coordinates[-1, 1], coordinates[-1, 0])
        assert length == pytest.approx(row.length_m, abs=0.05)
    assert pieces[0]["geometry"]["coordinates"][0] == route["geometry"]["coordinates"][0]
    assert pieces[-1]["geometry"]["coordinates"][-1] == route["geometry"]["coordinates"][-1]


def test_given_positions_are_used(plan):
    course = plan.problem.course
    latitude = np.linspace(45.0, 45.3, course.distance_m.size)
    longitude = np.linspace(179.9, 180.1, course.distance_m.size)  # across the antimeridian
    track = route_track(plan, (latitude, longitude))
    assert not track.synthetic
    on_grid = np.interp(course.distance_m, track.distance_m, track.latitude_deg)
    assert_allclose(on_grid, latitude, atol=1e-9)
    assert np.all((track.longitude_deg >= -180.0) & (track.longitude_deg < 180.0))
    assert track.longitude_deg[-1] == pytest.approx(-179.9)
    assert np.all(np.abs(track.longitude_deg) >= 179.9 - 1e-9)  # the short way, not back across Greenwich
    data = geojson_dict(plan, track=track)
    assert data["features"][0]["properties"]["synthetic_positions"] is False


def test_course_columns_give_positions(plan):
    columns = {
        "distance_m": np.array([0.0, 2500.0, 5000.0]),
        "latitude_deg": np.array([50.0, 50.1, 50.2]),
        "longitude_deg": np.array([10.0, 10.0, 10.0]),
    }
    course = dataclasses.replace(plan.problem.course, columns=columns)
    track = route_track(dataclasses.replace(plan, problem=dataclasses.replace(plan.problem, course=course)))
    assert not track.synthetic
    assert track.latitude_deg[0] == pytest.approx(50.0)
    assert track.latitude_deg[-1] == pytest.approx(50.2)
    assert np.interp(1250.0, track.distance_m, track.latitude_deg) == pytest.approx(50.05)


def test_positions_of_the_wrong_shape(plan):
    with pytest.raises(InputError) as error:
        route_track(plan, (np.zeros(3), np.zeros(3)))
    assert error.value.field == "positions"
    size = plan.problem.course.distance_m.size
    with pytest.raises(InputError):
        route_track(plan, (np.full(size, 91.0), np.zeros(size)))


def test_dead_reckoning_east_and_around_a_track():
    latitude, longitude = dead_reckoning([0.0, 500.0, 1000.0], [90.0, 90.0, 90.0], (45.0, 7.0))
    assert _great_circle_m(latitude[0], longitude[0], latitude[-1], longitude[-1]) == pytest.approx(1000.0, rel=1e-6)
    # The circular track of Fig. 4: a lap ends where it starts, on a circle of circumference 4 km.
    plan = ov.solve(maronski1994_fig5_problem(2.0), "exact")
    track = route_track(plan, origin_deg=(0.0, 0.0))
    start_to_end = _great_circle_m(
        track.latitude_deg[0], track.longitude_deg[0], track.latitude_deg[-1], track.longitude_deg[-1]
    )
    assert start_to_end < 0.5
    across = _great_circle_m(
        track.latitude_deg[0],
        track.longitude_deg[0],
        np.interp(2000.0, track.distance_m, track.latitude_deg),
        np.interp(2000.0, track.distance_m, track.longitude_deg),
    )
    assert across == pytest.approx(4000.0 / np.pi, rel=1e-4)
    with pytest.raises(InputError):
        dead_reckoning([0.0, 1.0], [0.0, 0.0], (90.0, 0.0))


def test_nothing_is_written_when_an_output_fails(plan, tmp_path):
    csv = tmp_path / "plan.csv"
    with pytest.raises(InputError):
        write_outputs(plan, csv=csv, fit=tmp_path / "plan.fit", fit_kind="activity")  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plan.fit"
    target.write_bytes(b"old")

    def broken_replace(source, destination):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_atomically(target, b"new")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.fit"]


def test_atomic_write_makes_folders_and_honours_the_umask(tmp_path):
    target = write_atomically(tmp_path / "a" / "b" / "plan.gpx", b"<gpx/>")
    assert target.read_bytes() == b"<gpx/>"
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


def test_the_files_of_a_plan_in_a_forecast_start_at_its_start(plan, tmp_path):
    """Without ``start_time``, a plan made in a forecast's weather starts its GPX and FIT files at that start."""
    weather = {"forecast": "forecast.json", "start_unix_s": START.timestamp(), "plans": 2, "converged": True}
    in_weather = dataclasses.replace(plan, solver={**plan.solver, "weather": weather})
    gpx, fit = write_outputs(in_weather, gpx=tmp_path / "plan.gpx", fit_course=tmp_path / "course.fit")
    points = gpxpy.parse(gpx.read_text(encoding="utf-8")).tracks[0].segments[0].points
    assert points[0].time == START
    with fitdecode.FitReader(fit) as reader:
        stamps = [frame.get_value("timestamp") for frame in reader
                  if isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record"]  # fmt: skip
    assert stamps[0] == START
