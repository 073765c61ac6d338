"""Property-based fuzzing of the readers: broken GPX, CSV, FIT and TOML files give an InputError or a sound result.

Hypothesis makes the files -- truncations, bit flips, absurd and non-finite values, duplicated and
missing elements, huge sizes -- from a valid seed of each format; every reader must answer each one
with a value (a course, a track, a problem) or an :class:`~optivelo.errors.InputError`, never another
exception, within the deadline. The runs are derandomised (the same examples every run) and bounded
(``max_examples``); the huge files and the plans solved from damaged files are marked slow.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from optivelo import InputError
from optivelo.bounds import ELEVATION_M, MAX_GRID_POINTS
from optivelo.errors import OptiveloError
from optivelo.io import import_course, read_track
from optivelo.io.rides import read_ride
from optivelo.model.course import Course
from optivelo.model.problem import Objective
from optivelo.scenario.loader import load_scenario
from optivelo.scenario.planning import plan_course
from optivelo.studies.calibrate import calibrate

SEED_FIT = (Path(__file__).parent.parent / "data" / "garmin-fenix-5-bike.fit").read_bytes()
WORK = Path(tempfile.mkdtemp(prefix="optivelo-fuzz-"))

FAST = settings(
    max_examples=120,
    deadline=timedelta(seconds=3),
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
SLOW = settings(FAST, max_examples=6, deadline=timedelta(seconds=90))

ABSURD = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    91.0,
    -91.0,
    181.5,
    -181.5,
    1e6,
    -1e6,
    8.848e6,
    0.0,
    -0.0,
    1e-300,
]

absurd_floats = st.sampled_from(ABSURD) | st.floats(allow_nan=True, allow_infinity=True)


damage_rates = st.sampled_from([0.0, 0.0, 0.01, 0.05, 0.3])
"""How much of a file is damaged: undamaged files, one value in a hundred, ... (so that some files are read)."""


def damaged(draw: st.DrawFn, rate: float, usual: st.SearchStrategy[Any], damage: st.SearchStrategy[Any]) -> Any:
    """A usual value, or with probability ``rate`` a damaged one."""
    return draw(damage) if rate and draw(st.floats(0.0, 1.0)) < rate else draw(usual)


# Byte-level damage, shared by every format


@st.composite
def damaged_bytes(draw: st.DrawFn, content: bytes) -> bytes:
    """``content`` truncated, with bits flipped, bytes deleted or runs duplicated, or re-encoded as UTF-16."""
    data = bytearray(content)
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3]))):
        if not data:
            break
        operation = draw(st.sampled_from(["truncate", "flip", "delete", "duplicate", "junk", "utf-16"]))
        at = draw(st.integers(0, len(data) - 1))
        if operation == "truncate":
            del data[at:]
        elif operation == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif operation == "delete":
            del data[at : at + draw(st.integers(1, 16))]
        elif operation == "duplicate":
            data[at:at] = data[at : at + draw(st.integers(1, 64))]
        elif operation == "junk":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:
            data = bytearray(
                bytes(data).decode("utf-8", errors="replace").encode(draw(st.sampled_from(["utf-16", "utf-16-le"])))
            )
    return bytes(data)


def write(name: str, content: bytes) -> Path:
    """Write a fuzzed file (one at a time: the examples run one after the other)."""
    path = WORK / name
    path.write_bytes(content)
    return path


def input_error_or(call: Callable[[], Any]) -> Any:
    """The value of ``call``, or ``None`` for an InputError; any other exception fails the test."""
    try:
        value = call()
    except InputError as error:
        event(f"refused: {str(error).split(': ', 2)[1][:40]}")
        return None
    event("read")
    return value


def check_course(course: Course) -> None:
    """A course read from a damaged file is still a course: finite, increasing, bounded."""
    x = course.distance_m
    assert x.size <= MAX_GRID_POINTS
    assert np.all(np.isfinite(x))
    assert np.all(np.diff(x) > 0.0)
    h = course.elevation_m(x)
    assert np.all(np.isfinite(h))
    assert np.all(np.abs(h) < 10 * ELEVATION_M.high)  # cleaning may overshoot a little, never by orders


# GPX


@st.composite
def gpx_files(
    draw: st.DrawFn, max_points: int = 60, rates: st.SearchStrategy[float] = damage_rates, byte_damage: bool = True
) -> bytes:
    """A GPX track along a road east from 45.8 N 14.2 E, with absurd values, missing and duplicated elements."""
    count = draw(st.integers(0, max_points))
    rate = draw(rates)
    segments: list[list[str]] = [[]]
    for i in range(count):
        latitude = damaged(draw, rate, st.floats(45.799, 45.801), absurd_floats)
        longitude = damaged(draw, rate, st.just(14.2 + 0.0003 * i), absurd_floats)
        elevation = damaged(draw, rate, st.floats(290.0, 310.0), absurd_floats)
        shape = damaged(
            draw, rate, st.just("full"), st.sampled_from(["no-ele", "no-lat", "junk-ele", "twice", "break"])
        )
        ele = {"no-ele": "", "junk-ele": "<ele>high</ele>"}.get(shape, f"<ele>{elevation!r}</ele>")
        lat = "" if shape == "no-lat" else f' lat="{latitude!r}"'
        point = f'<trkpt{lat} lon="{longitude!r}">{ele}</trkpt>'
        if shape == "break":
            segments.append([])
        segments[-1].extend([point, point] if shape == "twice" else [point])
    body = "".join("<trkseg>" + "".join(points) + "</trkseg>" for points in segments)
    text = f'<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><trk>{body}</trk></gpx>'
    return draw(damaged_bytes(text.encode())) if byte_damage else text.encode()


@FAST
@given(content=gpx_files(), flat=st.booleans())
def test_gpx(content: bytes, flat: bool) -> None:
    imported = input_error_or(lambda: import_course(write("fuzz.gpx", content), 10.0, flat_if_missing=flat))
    if imported is not None:
        check_course(imported.course)


# TCX


@st.composite
def tcx_files(draw: st.DrawFn, max_points: int = 60) -> bytes:
    """A TCX activity with the file's own distances, absurd values, missing and duplicated elements."""
    rate = draw(damage_rates)
    points = []
    for i in range(draw(st.integers(0, max_points))):
        values = {
            "Position/LatitudeDegrees": damaged(draw, rate, st.just(45.8), absurd_floats),
            "Position/LongitudeDegrees": damaged(draw, rate, st.just(14.2 + 0.0003 * i), absurd_floats),
            "AltitudeMeters": damaged(draw, rate, st.floats(290.0, 310.0), absurd_floats),
            "DistanceMeters": damaged(draw, rate, st.just(23.3 * i), absurd_floats),
        }
        cells = {
            key: damaged(draw, rate, st.just(repr(value)), st.sampled_from(["", "x", None]))
            for key, value in values.items()
        }
        position = "".join(
            f"<{key.split('/')[1]}>{cell}</{key.split('/')[1]}>"
            for key, cell in cells.items()
            if "/" in key and cell is not None
        )
        rest = "".join(f"<{key}>{cell}</{key}>" for key, cell in cells.items() if "/" not in key and cell is not None)
        point = f"<Trackpoint><Position>{position}</Position>{rest}</Trackpoint>"
        points.extend([point, point] if damaged(draw, rate, st.just(False), st.just(True)) else [point])
    text = (
        '<?xml version="1.0"?><TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/'
        'TrainingCenterDatabase/v2"><Activities><Activity Sport="Biking"><Lap><Track>'
        + "".join(points)
        + "</Track></Lap></Activity></Activities></TrainingCenterDatabase>"
    )
    return draw(damaged_bytes(text.encode()))


@FAST
@given(content=tcx_files(), source=st.sampled_from(["auto", "file", "geodesic"]))
def test_tcx(content: bytes, source: str) -> None:
    imported = input_error_or(
        lambda: import_course(write("fuzz.tcx", content), 10.0, flat_if_missing=True, distance_source=source)
    )
    if imported is not None:
        check_course(imported.course)


# CSV


@st.composite
def csv_files(draw: st.DrawFn, max_rows: int = 60) -> bytes:
    """A course CSV with shuffled, missing, repeated or unknown columns, absurd cells and repeated rows."""
    columns = ["distance_m", "elevation_m"]
    extra = ["heading_deg", "speed_limit_mps", "drag_coefficient_kg_per_m", "rolling_force_n"]
    columns += draw(st.lists(st.sampled_from(extra), max_size=2, unique=True))
    if draw(st.integers(0, 19)) == 0:
        columns.append(draw(st.sampled_from(["power_w", "distance_m"])))  # unknown, or twice
    columns = draw(st.permutations(columns))
    if draw(st.integers(0, 19)) == 0:
        columns = columns[1:]
    usual = {
        "elevation_m": st.floats(250.0, 350.0),
        "heading_deg": st.floats(0.0, 360.0),
        "speed_limit_mps": st.floats(5.0, 20.0),
        "drag_coefficient_kg_per_m": st.floats(0.1, 0.3),
        "rolling_force_n": st.floats(0.0, 10.0),
        "power_w": st.floats(0.0, 500.0),
    }
    lines = [",".join(columns)]
    rate = draw(damage_rates)
    for i in range(draw(st.integers(0, max_rows))):
        cells = []
        for column in columns:
            value = damaged(draw, rate, st.just(25.0 * i) if column == "distance_m" else usual[column], absurd_floats)
            cells.append(damaged(draw, rate, st.just(repr(value)), st.sampled_from(["", "abc", f"{value:g} m"])))
        line = ",".join(cells)
        lines.extend([line, line] if damaged(draw, rate, st.just(False), st.just(True)) else [line])
    return draw(damaged_bytes(("\n".join(lines) + "\n").encode()))


@FAST
@given(content=csv_files(), resolution=st.sampled_from([None, 10.0]))
def test_csv(content: bytes, resolution: float | None) -> None:
    imported = input_error_or(lambda: import_course(write("fuzz.csv", content), resolution))
    if imported is not None:
        check_course(imported.course)


# FIT


@st.composite
def fit_files(draw: st.DrawFn) -> bytes:
    """The seed FIT file with its header edited (sizes, CRC) and its bytes damaged."""
    data = bytearray(SEED_FIT)
    if draw(st.booleans()):
        at = draw(st.integers(0, 13))
        data[at] = draw(st.integers(0, 255))
    return draw(damaged_bytes(bytes(data)))


@FAST
@given(content=fit_files(), ignore_crc=st.booleans())
def test_fit(content: bytes, ignore_crc: bool) -> None:
    imported = input_error_or(
        lambda: import_course(write("fuzz.fit", content), 5.0, flat_if_missing=True, ignore_crc=ignore_crc)
    )
    if imported is not None:
        check_course(imported.course)
        assert imported.track is not None
        if not ignore_crc:
            assert len(imported.track.distance_m) <= 19  # never more records than the seed holds


# TOML scenarios


SCENARIO: dict[str, dict[str, Any]] = {
    "course": {"builtin": "maronski1994-fig2", "resolution_m": 400.0},
    "rider": {"weight_n": 750.0, "max_power_w": 906.0},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
    "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 55 / 3.6},
    "objective": {"kind": "min-energy", "time_s": 3600.0},
}

toml_values = st.recursive(
    st.one_of(absurd_floats, st.integers(-(2**63), 2**63 - 1), st.booleans(), st.text(max_size=8)),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.sampled_from(["speed_mps", "power_w", "x"]), inner, max_size=2)
    ),
    max_leaves=5,
)


def toml_value(value: Any) -> str:
    """A value in TOML syntax (inline tables for dicts)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{key} = {toml_value(v)}" for key, v in value.items()) + "}"


@st.composite
def scenario_files(draw: st.DrawFn) -> bytes:
    """The paper's scenario with keys set to absurd values, dropped, misspelled, or sections dropped or added."""
    sections = {name: dict(keys) for name, keys in SCENARIO.items()}
    for _ in range(draw(st.sampled_from([0, 1, 1, 1, 2, 3]))):
        name = draw(st.sampled_from([*sections, "wind", "extra"]))
        keys = sections.setdefault(name, {})
        operation = draw(st.sampled_from(["scale", "scale", "scale", "set", "drop", "misspell", "drop-section"]))
        known = ["along_mps", "speed_mps", "from_deg"] if name == "wind" else list(SCENARIO.get(name, {"key": 0}))
        key = draw(st.sampled_from([*known, "length_m", "mass_kg", "critical_power_w", "w_prime_j", "crr", "cda_m2"]))
        if operation == "scale" and isinstance(SCENARIO.get(name, {}).get(key), float):
            keys[key] = SCENARIO[name][key] * draw(st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, 10.0, -1.0]))
        elif operation == "set":
            keys[key] = draw(toml_values)
        elif operation == "drop":
            keys.pop(key, None)
        elif operation == "misspell" and keys:
            first = next(iter(keys))
            keys[first[:-1]] = keys.pop(first)
        elif operation == "drop-section":
            sections.pop(name)
    text = "".join(
        f"[{name}]\n" + "".join(f"{key} = {toml_value(value)}\n" for key, value in keys.items()) + "\n"
        for name, keys in sections.items()
    )
    return draw(damaged_bytes(text.encode()))


@FAST
@given(content=scenario_files())
def test_scenario(content: bytes) -> None:
    problem = input_error_or(lambda: load_scenario(write("fuzz.toml", content)))
    if problem is not None:
        check_course(problem.course)
        assert 0.0 < problem.rider.mass_kg <= 500.0


# Rides (calibrate)


@st.composite
def ride_csv_files(draw: st.DrawFn, max_rows: int = 300) -> bytes:
    """A ride CSV: a steady ride at about 8 m/s and 200 W with absurd cells, blank cells and repeated rows."""
    rate = draw(damage_rates)
    lines = ["time_s,distance_m,speed_mps,power_w,elevation_m,latitude_deg,longitude_deg"]
    for i in range(draw(st.integers(0, max_rows))):
        speed = damaged(draw, rate, st.floats(6.0, 10.0), absurd_floats)
        power = damaged(draw, rate, st.floats(100.0, 300.0), absurd_floats)
        elevation = damaged(draw, rate, st.just(300.0 + 0.01 * i), absurd_floats)
        latitude = damaged(draw, rate, st.just(45.8 + 8.0 * i / 111_132.0), absurd_floats)
        cells = [float(i), 8.0 * i, speed, power, elevation, latitude, 14.2]
        line = ",".join(damaged(draw, rate, st.just(repr(c)), st.sampled_from(["", "x"])) for c in cells)
        lines.append(line)
    return draw(damaged_bytes(("\n".join(lines) + "\n").encode()))


@settings(FAST, max_examples=40)
@given(content=ride_csv_files())
def test_ride_csv(content: bytes) -> None:
    ride = input_error_or(lambda: read_ride(write("ride.csv", content)))
    if ride is None:
        return
    try:
        fit = calibrate(ride, 80.0, wind="still", bootstrap_resamples=20, min_duration_s=60.0)
    except OptiveloError as error:  # too little usable, parameters not told apart: an answer
        event(f"not calibrated: {type(error).__name__}")
        return
    event("calibrated")
    assert math.isfinite(fit.cda_m2)
    assert math.isfinite(fit.crr)


@FAST
@given(content=fit_files())
def test_ride_fit(content: bytes) -> None:
    ride = input_error_or(lambda: read_ride(write("ride.fit", content)))
    if ride is not None:
        assert np.all(np.diff(ride.time_s) > 0.0)


# Huge sizes, and plans of damaged but usable files (slow)


@pytest.mark.slow
@settings(SLOW, max_examples=3)
@given(count=st.integers(50_000, 150_000), step_m=st.sampled_from([0.01, 1.0, 25.0]))
def test_huge_csv_is_read_or_refused_up_front(count: int, step_m: float) -> None:
    rows = "".join(f"{step_m * i!r},{300.0 + math.sin(i / 100.0)!r}\n" for i in range(count))
    path = write("huge.csv", ("distance_m,elevation_m\n" + rows).encode())
    for resolution in (None, 0.01):
        imported = input_error_or(lambda: import_course(path, resolution))  # noqa: B023
        if imported is not None:
            check_course(imported.course)


@pytest.mark.slow
@SLOW
@given(count=st.integers(20_000, 100_000), spacing_deg=st.sampled_from([1e-7, 1e-5, 3e-4]), data=st.data())
def test_huge_gpx(count: int, spacing_deg: float, data: st.DataObject) -> None:
    points = "".join(
        f'<trkpt lat="45.8" lon="{14.2 + spacing_deg * i!r}"><ele>{300.0 + math.sin(i / 50.0)!r}</ele></trkpt>'
        for i in range(count)
    )
    text = f'<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{points}</trkseg></trk></gpx>'
    content = data.draw(damaged_bytes(text.encode()))
    imported = input_error_or(lambda: import_course(write("huge.gpx", content), 10.0, flat_if_missing=True))
    if imported is not None:
        check_course(imported.course)


RIDER = {
    "rider": {"weight_n": 750.0, "max_power_w": 906.0},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
}


@pytest.mark.slow
@settings(SLOW, max_examples=8)
@given(content=gpx_files(80, st.sampled_from([0.0, 0.01]), byte_damage=False), minutes=st.integers(2, 10))
def test_damaged_but_usable_gpx_is_planned_and_verified(content: bytes, minutes: int) -> None:
    imported = input_error_or(lambda: import_course(write("plan.gpx", content), 10.0, flat_if_missing=True))
    if imported is None:
        return
    try:
        plan = plan_course(imported, RIDER, Objective.min_energy(60.0 * minutes), max_seconds=10.0)
    except OptiveloError as error:  # infeasible, not admissible, over budget: an answer, not a traceback
        event(f"not planned: {type(error).__name__}")
        return
    event("planned")
    assert plan.time_s == pytest.approx(60.0 * minutes, rel=1e-3)


def test_the_fuzz_reader_of_a_track_sees_every_seed_record() -> None:
    assert read_track(write("seed.fit", SEED_FIT)).distance_m.size == 19
