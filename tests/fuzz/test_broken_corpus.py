"""The corpus of broken files (tests/data/broken, see SOURCES.md there): one regression test per case of issue 19.

Each case was a traceback, a hang, an absurd value planned without a word, or a vague refusal;
each is now an InputError naming the file or key and what is wrong, or a course read with a note.
"""

from __future__ import annotations

import tracemalloc
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from garmin_fit_sdk import Encoder, Profile

from optivelo import InputError
from optivelo.bounds import MAX_GRID_POINTS
from optivelo.cli import EXIT_INTERNAL, main
from optivelo.io import import_course, read_course, read_track
from optivelo.io.elevation import clean_elevation, hampel_filter, trend_filter
from optivelo.io.rides import read_ride
from optivelo.model.course import uniform_grid
from optivelo.scenario.loader import load_scenario
from optivelo.scenario.planning import read_rider_file
from optivelo.studies.calibrate import calibrate

BROKEN = Path(__file__).parent.parent / "data" / "broken"
SEED_FIT = Path(__file__).parent.parent / "data" / "garmin-fenix-5-bike.fit"

RIDER = """
[rider]
weight_n = 750
max_power_w = 906

[resistance]
drag_coefficient_kg_per_m = 0.189
rolling_force_n = 5
"""


def refused(call: object, *parts: str) -> str:
    """Run ``call`` expecting an InputError whose message holds every part; give the message."""
    with pytest.raises(InputError) as caught:
        call()  # type: ignore[operator]
    message = str(caught.value)
    for part in parts:
        assert part in message, message
    return message


# Tracebacks


@pytest.mark.parametrize(
    ("name", "parts"),
    [
        ("longitude-181.5.gpx", ["point 6", "longitude 181.5 deg", "-180 to 180"]),
        ("longitude-1e308.gpx", ["point 6", "longitude 1e+308 deg"]),
        ("latitude-91.gpx", ["point 18", "latitude 91 deg", "-90 to 90"]),
        ("elevations-1e308.gpx", ["point 1", "elevation 1e+308 m", "-450 to 9000 m"]),
        ("elevations-minus-1000km.gpx", ["point 1", "elevation -1e+06 m"]),
        ("elevations-8848km.gpx", ["point 1", "elevation 8.848e+06 m"]),
    ],
)
def test_positions_and_elevations_out_of_range_name_the_point(name: str, parts: list[str]) -> None:
    refused(lambda: read_course(BROKEN / name), name, *parts)


def test_a_teleport_splits_the_track_into_parts() -> None:
    message = refused(
        lambda: read_course(BROKEN / "teleport-4000km.gpx"), "holds 2 parts", "points 1-20", "points 21-40"
    )
    assert "--part" in message
    part = import_course(BROKEN / "teleport-4000km.gpx", part=1)
    assert part.course.length_m == pytest.approx(19 * 25.0, rel=2e-3)  # along the road: a little over the map
    assert any("split the track" in note for note in part.notes)


def test_the_trend_filter_refuses_non_finite_input_and_keeps_absurd_input_finite() -> None:
    grid = np.linspace(0.0, 1000.0, 101)
    refused(lambda: trend_filter(grid, np.full(101, np.inf)), "finite elevations")
    wild = np.where(np.arange(101) % 2 == 0, 9000.0, -450.0)  # the bounds' extremes, alternating every 10 m
    assert np.all(np.isfinite(trend_filter(grid, wild)))


def test_hampel_filter_of_a_million_points_in_linear_memory() -> None:
    n = 1_000_000
    x = np.linspace(0.0, 2400.0, n)  # 2.4 mm apart: the 100 m window would hold 40,000 points
    h = 300.0 + np.sin(x / 50.0)
    h[n // 2] += 50.0
    tracemalloc.start()
    cleaned, outliers = hampel_filter(x, h)
    peak_bytes = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak_bytes < 200e6  # the n x window matrix was 305 GiB
    assert outliers[n // 2]
    assert cleaned[n // 2] == pytest.approx(h[n // 2 - 1], abs=0.01)


@pytest.mark.parametrize(
    ("name", "parts"),
    [
        ("elevation-1e308.csv", ["row 12", "column elevation_m", "1e+308 m"]),
        ("elevation-minus-1e308.csv", ["row 12", "column elevation_m", "-1e+308 m"]),
        ("elevations-1000km.csv", ["row 2", "column elevation_m", "1e+06 m"]),
        ("elevations-minus-10km.csv", ["row 2", "column elevation_m", "-10000 m"]),
        ("last-distance-1e308.csv", ["row 41", "column distance_m", "1e+308 m", "10,000 km"]),
    ],
)
def test_csv_values_out_of_range_name_the_row(name: str, parts: list[str]) -> None:
    refused(lambda: read_course(BROKEN / name), *parts)


def test_csv_distances_not_from_zero_are_shifted_with_a_note() -> None:
    imported = import_course(BROKEN / "distances-from-minus-500.csv")
    assert imported.course.start_m == 0.0
    assert imported.course.length_m == pytest.approx(975.0)
    assert "start at -500 m; shifted to start at 0 m" in imported.summary()


@pytest.mark.parametrize(
    ("name", "key", "shown"),
    [
        ("scenario-time-1e308.toml", "objective.time_s", "1e+308 s"),
        ("scenario-energy-1e308.toml", "objective.energy_j", "1e+308 J"),
        ("scenario-weight-1e308.toml", "rider.weight_n", "1e+308 N"),
        ("scenario-power-1e308.toml", "rider.max_power_w", "1e+308 W"),
        ("scenario-drag-1e308.toml", "resistance.drag_coefficient_kg_per_m", "1e+308 kg/m"),
        ("scenario-resolution-1e-6.toml", "course.resolution_m", "1e-06 m"),
        ("scenario-length-1e12.toml", "course.length_m", "1e+12 m"),
    ],
)
def test_absurd_scenario_values_name_the_key(name: str, key: str, shown: str) -> None:
    message = refused(lambda: load_scenario(BROKEN / name), key, shown)
    assert message.startswith(key)


def test_a_grid_too_fine_is_refused_before_allocation_saying_how_to_coarsen() -> None:
    message = refused(lambda: uniform_grid(0.0, 1e6, 0.1), "10,000,001 grid points", f"{MAX_GRID_POINTS:,}")
    assert "coarsen resolution_m" in message
    assert "--resolution" in message


@pytest.mark.parametrize(
    ("name", "parts"),
    [
        # made for the TypeError of fitdecode's data processor, which the reader does without: a message never defined
        ("flipped-bits-typeerror.fit", ["not a readable FIT file", "near byte", "not defined"]),
        ("flipped-bits-assertion.fit", ["not a readable FIT file", "near byte"]),
        ("flipped-bits-struct-error.fit", ["not a readable FIT file", "near byte"]),
        ("flipped-bits-valueerror.fit", ["not a readable FIT file", "near byte"]),
        ("header-size-255.fit", ["not a readable FIT file"]),
        ("header-data-size.fit", ["fails its checksum (CRC)", "--ignore-crc"]),
        ("header-crc.fit", ["fails its checksum (CRC)", "--ignore-crc"]),
    ],
)
def test_corrupt_fit_files_name_the_file(name: str, parts: list[str]) -> None:
    refused(lambda: read_track(BROKEN / name), name, *parts)


def test_a_wrong_data_size_is_refused_even_when_the_crc_is_ignored() -> None:
    refused(
        lambda: read_track(BROKEN / "header-data-size.fit", ignore_crc=True), "not a readable FIT file", "near byte"
    )


def test_a_bad_crc_is_read_with_ignore_crc_and_a_note() -> None:
    track = read_track(BROKEN / "header-crc.fit", ignore_crc=True)
    assert track.distance_m.size == read_track(SEED_FIT).distance_m.size
    assert any("without checking its checksum" in note for note in track.notes)


@pytest.mark.parametrize("name", ["scenario-utf16.toml", "scenario-binary.toml"])
def test_a_scenario_that_is_not_utf8_names_the_byte(name: str) -> None:
    refused(lambda: load_scenario(BROKEN / name), name, "is not UTF-8 text", "byte ")


# Absurd input planned without a word, vague refusals


def test_a_fit_file_without_positions_says_so(tmp_path: Path) -> None:
    refused(lambda: read_track(BROKEN / "no-positions.fit"), "has 0 points with a position")  # nor distances all along
    blind = activity_fit(tmp_path / "blind.fit", [("cycling", 10.0, 0.5)], positions=False)
    imported = import_course(blind)
    assert imported.track is not None
    assert imported.track.distance_source == "file"
    assert "no positions: the course has no heading" in imported.summary()


def test_utf16_gpx_without_a_bom_is_read() -> None:
    course = read_course(BROKEN / "utf16-no-bom.gpx")
    assert course.length_m == pytest.approx(39 * 25.0, rel=2e-3)  # along the road: a little over the map


def test_a_ride_without_altitude_names_the_field() -> None:
    ride = read_ride(BROKEN / "ride-no-altitude.csv")
    refused(lambda: calibrate(ride, 80.0), "elevation_m", "none of the ride's 400 samples has an altitude")


# Inputs real files bring (issue 15)


def test_a_paused_recording_is_joined_by_max_gap() -> None:
    message = refused(lambda: read_course(BROKEN / "paused-recording.gpx"), "holds 3 parts", "gaps of 1225, 2525 m")
    assert "--max-gap 2525" in message
    assert "course.max_gap_m" in message
    course = read_course(BROKEN / "paused-recording.gpx", max_gap_m=2525.0)
    assert course.length_m == pytest.approx(299 * 25.0, rel=2e-3)  # along the road: a little over the map


def test_max_gap_scenario_key(tmp_path: Path) -> None:
    scenario = (BROKEN / "scenario-time-1e308.toml").read_text().replace("time_s = 1e308", "time_s = 1500.0")
    course = f'[course]\nfile = "{(BROKEN / "paused-recording.gpx").as_posix()}"\nmax_gap_m = 3000.0\n'
    path = tmp_path / "paused.toml"
    path.write_text(course + scenario.split("\n", 3)[3])
    assert load_scenario(path).course.length_m == pytest.approx(299 * 25.0, rel=2e-3)


def test_a_truncated_fit_is_read_up_to_the_break() -> None:
    track = read_track(BROKEN / "activity-unexpected-eof.fit")
    assert track.distance_source == "file"
    assert track.length_m == pytest.approx(5.73 - 0.02)
    notes = " ".join(track.notes)
    assert "cut short at byte 768 of 768" in notes
    assert "after record 14 of 2012-04-09 21:22:39" in notes


def activity_fit(path: Path, legs: list[tuple[str, float, float]], positions: bool = True) -> Path:
    """An activity of 100 records per leg (sport, speed [m/s], climb [m/s]), one session each, along one road north."""
    mesg = Profile["mesg_num"]
    start = datetime(2024, 6, 1, 8, 0, tzinfo=UTC)
    fit_epoch = datetime(1989, 12, 31, tzinfo=UTC)

    def stamp(seconds: float) -> int:
        return int((start + timedelta(seconds=seconds) - fit_epoch).total_seconds())

    encoder = Encoder()
    encoder.write_mesg({"mesg_num": mesg["FILE_ID"], "type": "activity", "manufacturer": "development",
                        "product": 0, "time_created": stamp(0)})  # fmt: skip
    distance, second = 0.0, 0
    for sport, speed, rise in legs:
        first = second
        for _ in range(100):
            record = {"mesg_num": mesg["RECORD"], "timestamp": stamp(second), "distance": distance,
                      "altitude": 300.0 + rise * (second - first)}  # fmt: skip
            if positions:
                record["position_lat"] = round((45.8 + distance / 111_132.0) * 2**31 / 180.0)
                record["position_long"] = round(14.2 * 2**31 / 180.0)
            encoder.write_mesg(record)
            distance += speed
            second += 1
        encoder.write_mesg({"mesg_num": mesg["SESSION"], "timestamp": stamp(second - 1), "start_time": stamp(first),
                            "total_elapsed_time": float(second - 1 - first), "sport": sport})  # fmt: skip
        second += 30  # the transition
    path.write_bytes(bytes(encoder.close()))
    return path


def multisport_fit(path: Path) -> Path:
    """A triathlon: a run, a ride climbing 50 m, and a run, along one road."""
    return activity_fit(path, [("running", 3.0, 0.0), ("cycling", 10.0, 0.5), ("running", 3.0, 0.0)])


def test_a_multisport_fit_plans_its_cycling_leg(tmp_path: Path) -> None:
    imported = import_course(multisport_fit(tmp_path / "triathlon.fit"), 10.0)
    assert imported.course.length_m == pytest.approx(99 * 10.0, rel=1e-3)
    assert "session 1 running, session 2 cycling, session 3 running" in imported.summary()
    assert imported.course.elevation_m(np.array([imported.course.length_m]))[0] > 340.0  # the ride climbs 50 m


def test_a_flat_course_takes_its_altitude(tmp_path: Path) -> None:
    text = (BROKEN / "utf16-no-bom.gpx").read_bytes().decode("utf-16-le")
    path = tmp_path / "no-elevations.gpx"
    path.write_text(text.replace("UTF-16", "UTF-8").replace("<ele>", "<!--").replace("</ele>", "-->"))
    refused(lambda: read_course(path), "no elevations", "--flat", "--altitude")
    imported = import_course(path, flat_if_missing=True, altitude_m=1500.0)
    assert imported.course.elevation_m(np.array([0.0, 500.0])) == pytest.approx([1500.0, 1500.0])
    assert "a flat course at 1500 m" in imported.summary()
    assert "--altitude" in import_course(path, flat_if_missing=True).summary()
    refused(lambda: import_course(path, flat_if_missing=True, altitude_m=1e5), "altitude_m")


def test_a_rider_file_with_several_mistakes_reports_them_all_at_once() -> None:
    message = refused(
        lambda: read_rider_file(BROKEN / "rider-typos.toml"),
        "rider.mas_kg, rider.max_powr_w, resistance.cr, [boundry]",
        "4 unknown names",
        "did you mean rider.mass_kg?",
        "did you mean rider.max_power_w?",
        "did you mean resistance.crr?",
        "did you mean [boundary]?",
    )
    assert "valid keys of [rider]" in message


def test_the_plan_command_checks_the_rider_file_before_the_course(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(["plan", str(tmp_path / "absent.gpx"), "--rider", str(BROKEN / "rider-typos.toml"), "--time", "1:00:00"])
        == 2
    )
    assert "did you mean rider.mass_kg?" in capsys.readouterr().err


# None of the corpus reaches the last-resort handler


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.name for p in BROKEN.iterdir() if p.suffix in (".gpx", ".csv", ".fit")))
def test_no_broken_course_reaches_the_internal_error(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rider = tmp_path / "rider.toml"
    rider.write_text(RIDER)
    code = main(["plan", str(BROKEN / name), "--rider", str(rider), "--time", "0:05:00", "--flat",
                 "--resolution", "5", "--max-seconds", "10"])  # fmt: skip
    err = capsys.readouterr().err
    assert code != EXIT_INTERNAL
    assert "internal error" not in err
    assert "Traceback" not in err
    assert code in (0, 1, 2)


@pytest.mark.parametrize(
    "name", sorted(p.name for p in BROKEN.iterdir() if p.suffix == ".toml" and "rider" not in p.name)
)
def test_no_broken_scenario_reaches_the_internal_error(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", str(BROKEN / name), "--max-seconds", "60"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert "internal error" not in err


def test_an_internal_error_is_reported_without_a_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import optivelo.scenario.loader as loader

    def broken(source: object, method: str) -> None:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(loader, "solve_scenario", broken)
    assert main(["solve", str(BROKEN / "scenario-time-1e308.toml")]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.startswith("internal error: ZeroDivisionError: a bug")
    assert "please report it" in err
    assert "scenario-time-1e308.toml" in err
    assert "Traceback" not in err


def test_the_time_budget_ends_a_long_run_with_a_clear_answer(capsys: pytest.CaptureFixture[str]) -> None:
    scenario = BROKEN / "scenario-time-1e308.toml"
    text = scenario.read_text().replace("time_s = 1e308", "time_s = 3600.0").replace("400.0", "0.025")
    path = Path(pytest.importorskip("tempfile").mkdtemp()) / "fine.toml"
    path.write_text(text)  # 1,600,001 grid points: the exact engine took 5.6 s uncut (measured 2026-12-17, idle)
    assert main(["solve", str(path), "--max-seconds", "1"]) == 1  # 800,001 points now plan in under 2 s
    err = capsys.readouterr().err
    assert "exceeded --max-seconds=1" in err
    assert "coarsen resolution_m" in err


def test_clean_elevation_of_a_dense_record_stays_finite() -> None:
    x = np.linspace(0.0, 100.0, 20_001)
    h = 300.0 + np.where(np.arange(x.size) % 2 == 0, 8000.0, -400.0)
    grid = uniform_grid(0.0, 100.0, 1.0)
    assert np.all(np.isfinite(clean_elevation(x, h, grid).elevation_m))


def test_a_ride_whose_times_are_blank_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "blank-times.csv"  # found by the fuzz suite: an IndexError in np.gradient
    path.write_text("time_s,distance_m,speed_mps,power_w,elevation_m\n,,,,\n,,,,\n")
    refused(lambda: read_ride(path), "fewer than two timed samples")


def test_a_ride_with_an_absurd_elevation_names_the_sample(tmp_path: Path) -> None:
    path = tmp_path / "absurd.csv"
    path.write_text("time_s,distance_m,speed_mps,power_w,elevation_m\n0,0,8,200,300\n1,8,8,200,1e308\n")
    refused(lambda: read_ride(path), "elevation_m", "sample 2 (t = 1 s)", "1e+308 m")


def test_the_plan_says_a_file_was_read_without_its_checksum(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rider = tmp_path / "rider.toml"
    rider.write_text(RIDER)
    main(["plan", str(BROKEN / "header-crc.fit"), "--rider", str(rider), "--time", "0:02:00", "--ignore-crc",
          "--resolution", "5", "--max-seconds", "30"])  # fmt: skip
    assert "note: read without checking its checksum (--ignore-crc)" in capsys.readouterr().out


def test_the_altitude_of_a_flat_course_sets_the_air_density(tmp_path: Path) -> None:
    from optivelo.model.problem import Objective
    from optivelo.scenario.planning import build_problem

    text = (BROKEN / "utf16-no-bom.gpx").read_bytes().decode("utf-16-le")
    path = tmp_path / "no-elevations.gpx"
    path.write_text(text.replace("UTF-16", "UTF-8").replace("<ele>", "<!--").replace("</ele>", "-->"))
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "rolling_force_n": 5.0}}
    drag = []
    for altitude in (0.0, 1500.0):
        imported = import_course(path, flat_if_missing=True, altitude_m=altitude)
        problem = build_problem(imported, rider, Objective.min_energy(600.0))
        drag.append(float(problem.resistance.drag_coefficient_kg_per_m(np.array([100.0]))[0]))
    assert drag[1] / drag[0] == pytest.approx(0.86, abs=0.02)  # the standard atmosphere: rho(1500 m) / rho(0)
