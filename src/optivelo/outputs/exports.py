"""A plan in the files riders and their tools use: CSV, JSON, GeoJSON, GPX, FIT and an HTML report.

Every writer builds the whole file in memory first, then writes it through a
temporary file in the target's folder and :func:`os.replace`, so that an error
leaves no half-written file behind. :func:`write_outputs` renders every requested
file before writing any.

Positions
---------
GeoJSON, GPX and a FIT course need latitudes and longitudes. They come, in this
order, from the ``positions`` argument (latitudes and longitudes [deg] at the
course's distances ``course.distance_m``), from the course's own
``latitude_deg`` and ``longitude_deg`` columns (on ``course.columns["distance_m"]``,
as a route file gives them), or else are made up by dead reckoning: the route
is walked from ``origin_deg`` (by default Warsaw, where the paper was written)
along the course's heading (north when it has none) on a sphere of the Earth's
mean radius. Such a track has the right length, profile and turns, not the right
place, and every file says so.

FIT
---
:func:`fit_bytes` writes by default a FIT *workout*: one step per segment,
ended by distance, with a power target (the segment's average power plus or
minus a band) and a secondary speed target. A workout is what Garmin and Wahoo
head units follow with power alerts, and it needs no positions. A FIT *course*
(``kind="course"``: the track with a time at every point, so that the head
unit's virtual partner rides the plan, a course point at the start of each
segment of the pace card named by its targets, and one lap) is the
alternative; ``write_outputs(fit_course=...)`` writes one beside the workout.
Both are built from the pace card (:mod:`optivelo.outputs.pacecard`). Files are encoded
with Garmin's own FIT SDK (``garmin-fit-sdk``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal
from xml.etree import ElementTree

import numpy as np
from numpy.typing import ArrayLike

from optivelo import __version__
from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.outputs.pacecard import pace_card
from optivelo.outputs.segments import DEFAULT_POWER_TOLERANCE_W, DEFAULT_SPEED_TOLERANCE_MPS
from optivelo.ride.plan import PROFILE_KEYS, Plan, write_atomically
from optivelo.units import format_duration

if TYPE_CHECKING:  # pandas: only the tables of segments handed in; Garmin's SDK: only FIT exports
    import pandas as pd
    from garmin_fit_sdk import Encoder

__all__ = [
    "DEFAULT_ORIGIN_DEG",
    "EARTH_RADIUS_M",
    "PROFILE_UNITS",
    "Track",
    "csv_text",
    "dead_reckoning",
    "fit_bytes",
    "geojson_dict",
    "gpx_text",
    "route_track",
    "write_csv",
    "write_fit",
    "write_geojson",
    "write_gpx",
    "write_json",
    "write_outputs",
]

PathLike = str | os.PathLike[str]
FitKind = Literal["workout", "course"]

EARTH_RADIUS_M = 6_371_008.8
"""Mean radius of the Earth (IUGG) [m], for dead reckoning."""
DEFAULT_ORIGIN_DEG = (52.2206, 21.0108)
"""Start of a made-up track: latitude and longitude [deg] of the Warsaw University of Technology."""

PROFILE_UNITS = {
    "distance_m": "m",
    "speed_mps": "m/s",
    "time_s": "s",
    "power_w": "W",
    "power_setting": "-",
    "elevation_m": "m",
    "grade": "-",
    "energy_j": "J",
    "drag_work_j": "J",
    "rolling_work_j": "J",
    "potential_energy_j": "J",
    "kinetic_energy_j": "J",
    "drag_coefficient_kg_per_m": "kg/m",
    "rolling_force_n": "N",
    "wind_tail_mps": "m/s",
    "wind_cross_mps": "m/s",
}
"""Unit of each column of the profile CSV; its name ends in it, except the dimensionless ones."""

GPX_NAMESPACE = "http://www.topografix.com/GPX/1/1"
TRACK_POINT_NAMESPACE = "http://www.garmin.com/xmlschemas/TrackPointExtension/v2"
POWER_NAMESPACE = "http://www.garmin.com/xmlschemas/PowerExtension/v1"
"""XML namespaces of GPX 1.1 and of Garmin's extensions for speed and power (read by Garmin, Strava and others)."""


def _mesg_num(name: str) -> int:
    """The global number of a FIT message (``"FILE_ID"``, ``"RECORD"``...) in Garmin's profile."""
    from garmin_fit_sdk import Profile  # here: the SDK's profile takes a while to load, only FIT exports need it

    return int(Profile["mesg_num"][name])

_FIT_ABSOLUTE_WATTS = 1000
"""FIT workout power targets above this are watts plus it; below, percent of FTP."""


@dataclass(frozen=True)
class Track:
    """Where the plan's points lie on the Earth.

    Build it with :func:`route_track`.

    Attributes
    ----------
    distance_m : ndarray
        The plan's distance grid [m].
    latitude_deg, longitude_deg : ndarray
        Position at each distance [deg] (WGS 84; longitude in [-180, 180)).
    synthetic : bool
        Whether the positions were made up by dead reckoning.
    """

    distance_m: FloatArray
    latitude_deg: FloatArray
    longitude_deg: FloatArray
    synthetic: bool


def route_track(
    plan: Plan,
    positions: tuple[ArrayLike, ArrayLike] | None = None,
    origin_deg: tuple[float, float] = DEFAULT_ORIGIN_DEG,
) -> Track:
    """The plan's points on the map: given positions, the course's own, or dead reckoning (see the module).

    Parameters
    ----------
    plan : Plan
        The ride.
    positions : (array_like, array_like), optional
        Latitudes and longitudes [deg] at the course's distances ``course.distance_m``.
    origin_deg : (float, float)
        Latitude and longitude of the start [deg] of a made-up track.

    Raises
    ------
    InputError
        For positions of the wrong shape or outside the globe.
    """
    course = plan.problem.course
    distance = plan.profile["distance_m"]
    if positions is not None:
        return _interpolated_track(distance, course.distance_m, positions[0], positions[1], "positions")
    if "latitude_deg" in course.columns and "longitude_deg" in course.columns:
        columns = course.columns
        return _interpolated_track(
            distance, columns["distance_m"], columns["latitude_deg"], columns["longitude_deg"], "course.columns"
        )
    heading = np.zeros_like(distance) if course.heading_deg is None else course.heading_deg(distance)
    latitude, longitude = dead_reckoning(distance, heading, origin_deg)
    return Track(distance, latitude, longitude, synthetic=True)


def _interpolated_track(
    distance_m: FloatArray, at_m: ArrayLike, latitude_deg: ArrayLike, longitude_deg: ArrayLike, field: str
) -> Track:
    at = np.asarray(at_m, dtype=float)
    latitude = np.asarray(latitude_deg, dtype=float)
    longitude = np.asarray(longitude_deg, dtype=float)
    if latitude.shape != at.shape or longitude.shape != at.shape:
        raise InputError(
            field,
            f"needs one latitude and one longitude per course distance ({at.size}), "
            f"got {latitude.size} and {longitude.size}",
        )
    if not (np.all(np.abs(latitude) <= 90.0) and np.all(np.isfinite(longitude))):
        raise InputError(field, "latitudes must lie in [-90, 90] deg and longitudes be finite numbers of degrees")
    unwrapped = np.unwrap(longitude, period=360.0)
    return Track(
        distance_m,
        np.interp(distance_m, at, latitude),
        _wrap_longitude(np.interp(distance_m, at, unwrapped)),
        synthetic=False,
    )


def dead_reckoning(
    distance_m: ArrayLike, heading_deg: ArrayLike, origin_deg: tuple[float, float] = DEFAULT_ORIGIN_DEG
) -> tuple[FloatArray, FloatArray]:
    """Positions reached by riding the given distances on the given headings from an origin.

    Each step between two distances is ridden on the mean of the headings at
    its ends, on a sphere of radius :data:`EARTH_RADIUS_M`.

    Parameters
    ----------
    distance_m : array_like
        Distances along the route [m], increasing.
    heading_deg : array_like
        Compass bearing of travel at each distance [deg] (0 = north, 90 = east), unwrapped.
    origin_deg : (float, float)
        Latitude and longitude of the first point [deg].

    Returns
    -------
    latitude_deg, longitude_deg : ndarray
        Position at each distance [deg].

    Examples
    --------
    >>> latitude, longitude = dead_reckoning([0.0, 1000.0], [90.0, 90.0], (0.0, 0.0))
    >>> round(float(latitude[-1]), 9), round(float(longitude[-1]) * EARTH_RADIUS_M * np.pi / 180.0, 6)
    (0.0, 1000.0)
    """
    latitude0, longitude0 = origin_deg
    if not (np.isfinite(latitude0) and abs(latitude0) < 90.0 and np.isfinite(longitude0)):
        raise InputError("origin_deg", f"must be a latitude in (-90, 90) and a longitude [deg], got {origin_deg!r}")
    step = np.diff(np.asarray(distance_m, dtype=float))
    heading = np.radians(np.asarray(heading_deg, dtype=float))
    mean_heading = 0.5 * (heading[1:] + heading[:-1])
    latitude = np.radians(latitude0) + np.concatenate([[0.0], np.cumsum(step * np.cos(mean_heading))]) / EARTH_RADIUS_M
    mean_latitude = 0.5 * (latitude[1:] + latitude[:-1])
    east = np.cumsum(step * np.sin(mean_heading) / np.cos(mean_latitude)) / EARTH_RADIUS_M
    longitude = np.radians(longitude0) + np.concatenate([[0.0], east])
    return np.degrees(latitude), _wrap_longitude(np.degrees(longitude))


def _wrap_longitude(longitude_deg: FloatArray) -> FloatArray:
    return (longitude_deg + 180.0) % 360.0 - 180.0


def csv_text(plan: Plan) -> str:
    """The plan's profile as CSV: one row per point, one column per quantity, the unit in its name.

    The columns are those of :data:`~optivelo.ride.plan.PROFILE_KEYS`, then any
    further arrays of the profile (such as ``w_prime_balance_j``) by name; every
    number is written in full, so that reading it back gives the same floats.
    """
    extra = sorted(set(plan.profile) - set(PROFILE_KEYS))
    keys = (*PROFILE_KEYS, *extra)
    table = np.column_stack([np.asarray(plan.profile[key], dtype=float) for key in keys])
    number = _csv_number if np.isnan(table).any() else repr  # repr alone where no number is missing: faster
    lines = [",".join(keys), *(",".join(map(number, row)) for row in table.tolist())]
    return "\n".join(lines) + "\n"


def _csv_number(value: float) -> str:
    """A number in full (its shortest repr, which reads back to the same float), as pandas writes it; NaN empty."""
    return "" if value != value else repr(value)


def geojson_dict(plan: Plan, segments: pd.DataFrame | None = None, track: Track | None = None) -> dict[str, Any]:
    """The route as a GeoJSON FeatureCollection (RFC 7946): the whole line, then one line per segment.

    Parameters
    ----------
    plan : Plan
        The ride.
    segments : pandas.DataFrame, optional
        A table of :func:`~optivelo.outputs.segments.segments_frame`; the pace card when omitted.
    track : Track, optional
        Positions of the plan's points; :func:`route_track` when omitted.

    Returns
    -------
    dict
        The FeatureCollection. The route's properties hold the plan's time [s],
        energy [J] and whether the positions are made up; each segment's hold its
        row of the table (SI units in the names) and a ``label`` in people's units.
    """
    frame = pace_card(plan) if segments is None else segments
    where = route_track(plan) if track is None else track
    elevation = plan.profile["elevation_m"]
    route: dict[str, Any] = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": _coordinates(where, elevation)},
        "properties": {
            "kind": "route",
            "name": plan.problem.course.name,
            "length_m": plan.problem.course.length_m,
            "time_s": plan.time_s,
            "energy_j": plan.energy_j,
            "average_power_w": plan.average_power_w,
            "synthetic_positions": where.synthetic,
        },
    }
    features = [route]
    for row in frame.to_dict("records"):
        piece = _piece(where, elevation, row["start_m"], row["end_m"])
        properties = {"kind": "segment", **{key: _plain(value) for key, value in row.items()}, "label": _label(row)}
        features.append(
            {"type": "Feature", "geometry": {"type": "LineString", "coordinates": piece}, "properties": properties}
        )
    return {"type": "FeatureCollection", "features": features}


def _coordinates(track: Track, elevation_m: FloatArray) -> list[list[float]]:
    """``[longitude, latitude, elevation]`` per point, to about a centimetre."""
    return [
        [round(float(lon), 7), round(float(lat), 7), round(float(h), 2)]
        for lon, lat, h in zip(track.longitude_deg, track.latitude_deg, elevation_m, strict=True)
    ]


def _piece(track: Track, elevation_m: FloatArray, start_m: float, end_m: float) -> list[list[float]]:
    """The coordinates of the track from ``start_m`` to ``end_m`` [m], both ends interpolated."""
    x = track.distance_m
    inside = (x > start_m) & (x < end_m)
    at = np.concatenate([[start_m], x[inside], [end_m]])
    longitude = _wrap_longitude(np.interp(at, x, np.unwrap(track.longitude_deg, period=360.0)))
    piece = Track(at, np.interp(at, x, track.latitude_deg), longitude, track.synthetic)
    return _coordinates(piece, np.interp(at, x, elevation_m))


def _plain(value: object) -> object:
    """A numpy scalar as the Python number JSON takes."""
    return value.item() if isinstance(value, np.generic) else value


def _label(row: Mapping[Hashable, Any]) -> str:
    """A segment in one line of people's units."""
    grade_percent = round(row["grade"] * 100.0, 1) + 0.0  # no "-0.0"
    return (
        f"{row['start_m'] / 1000.0:.2f}-{row['end_m'] / 1000.0:.2f} km: {row['power_w']:.0f} W, "
        f"{row['speed_mps'] * 3.6:.1f} km/h, {grade_percent:+.1f} %, {format_duration(row['split_s'])}"
    )


def gpx_text(plan: Plan, track: Track | None = None, start_time: datetime | None = None) -> str:
    """The plan as a GPX 1.1 track: position, elevation and planned time at every point, target speed and power.

    The target speed [m/s] is in Garmin's ``TrackPointExtension/v2`` ``speed``,
    the target power [W] in Garmin's ``PowerExtension/v1`` ``PowerInWatts``.

    Parameters
    ----------
    plan : Plan
        The ride.
    track : Track, optional
        Positions of the plan's points; :func:`route_track` when omitted.
    start_time : datetime, optional
        When the ride starts (UTC if naive); now when omitted.
    """
    where = route_track(plan) if track is None else track
    start = _start(start_time)
    ElementTree.register_namespace("", GPX_NAMESPACE)
    ElementTree.register_namespace("gpxtpx", TRACK_POINT_NAMESPACE)
    ElementTree.register_namespace("pwr", POWER_NAMESPACE)
    root = ElementTree.Element(_gpx("gpx"), {"version": "1.1", "creator": f"optivelo {__version__}"})
    metadata = _child(root, "metadata")
    _child(metadata, "name", plan.problem.course.name)
    _child(metadata, "desc", _description(plan, where))
    _child(metadata, "time", _iso(start))
    trk = _child(root, "trk")
    _child(trk, "name", plan.problem.course.name)
    segment = _child(trk, "trkseg")
    profile = plan.profile
    rows = zip(
        where.latitude_deg,
        where.longitude_deg,
        profile["elevation_m"],
        profile["time_s"],
        profile["speed_mps"],
        profile["power_w"],
        strict=True,
    )
    points = [
        (latitude, longitude, elevation, _iso(start + timedelta(seconds=float(time))), speed, round(power))
        for latitude, longitude, elevation, time, speed, power in rows
    ]
    _track_point(segment, *points[0])
    ElementTree.indent(root, space=" ")
    text = ElementTree.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
    begin = text.index(GPX_POINT_INDENT + "<trkpt ")
    end = text.index("</trkpt>\n", begin) + len("</trkpt>\n")
    if text[begin:end] != GPX_POINT.format(*points[0]):  # ElementTree writes otherwise: let it write them all
        for point in points[1:]:
            _track_point(segment, *point)
        ElementTree.indent(root, space=" ")
        return ElementTree.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
    return text[:begin] + "".join(GPX_POINT.format(*point) for point in points) + text[end:]


GPX_POINT_INDENT = "   "
"""The indentation of a track point in the GPX file: under ``gpx``, ``trk``, ``trkseg``, one space each."""

GPX_POINT = (
    '   <trkpt lat="{0:.7f}" lon="{1:.7f}">\n'
    "    <ele>{2:.2f}</ele>\n"
    "    <time>{3}</time>\n"
    "    <extensions>\n"
    "     <gpxtpx:TrackPointExtension>\n"
    "      <gpxtpx:speed>{4:.3f}</gpxtpx:speed>\n"
    "     </gpxtpx:TrackPointExtension>\n"
    "     <pwr:PowerInWatts>{5:d}</pwr:PowerInWatts>\n"
    "    </extensions>\n"
    "   </trkpt>\n"
)
"""A track point as ElementTree writes it (numbers and times need no escaping): formatted for each point, as
ElementTree takes too long on thousands; checked against ElementTree's own text of the first point."""


def _track_point(
    segment: ElementTree.Element,
    latitude: float,
    longitude: float,
    elevation: float,
    time: str,
    speed: float,
    power: int,
) -> None:
    """Add a track point to a GPX ``trkseg``: position, elevation, planned time, target speed and power."""
    point = _child(segment, "trkpt", lat=f"{latitude:.7f}", lon=f"{longitude:.7f}")
    _child(point, "ele", f"{elevation:.2f}")
    _child(point, "time", time)
    extensions = _child(point, "extensions")
    tpx = ElementTree.SubElement(extensions, f"{{{TRACK_POINT_NAMESPACE}}}TrackPointExtension")
    ElementTree.SubElement(tpx, f"{{{TRACK_POINT_NAMESPACE}}}speed").text = f"{speed:.3f}"
    ElementTree.SubElement(extensions, f"{{{POWER_NAMESPACE}}}PowerInWatts").text = f"{power:d}"


def _gpx(tag: str) -> str:
    return f"{{{GPX_NAMESPACE}}}{tag}"


def _child(parent: ElementTree.Element, tag: str, text: str | None = None, **attributes: str) -> ElementTree.Element:
    element = ElementTree.SubElement(parent, _gpx(tag), attributes)
    element.text = text
    return element


def _description(plan: Plan, track: Track) -> str:
    where = "positions made up by dead reckoning from the course's headings" if track.synthetic else "positions given"
    return (
        f"optivelo plan: {plan.problem.course.length_m / 1000.0:.2f} km in {format_duration(plan.time_s)}, "
        f"{plan.energy_j / 1000.0:.1f} kJ, average {plan.average_power_w:.0f} W; {where}"
    )


def _weather_start(plan: Plan) -> datetime | None:
    """The start of a plan made in a forecast's weather (``solver["weather"]``), ``None`` for another plan."""
    weather = plan.solver.get("weather")
    return datetime.fromtimestamp(float(weather["start_unix_s"]), UTC) if weather else None


def _start(start_time: datetime | None) -> datetime:
    if start_time is None:
        return datetime.now(UTC).replace(microsecond=0)
    return start_time if start_time.tzinfo is not None else start_time.replace(tzinfo=UTC)


def _iso(moment: datetime) -> str:
    return moment.astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def fit_bytes(
    plan: Plan,
    kind: FitKind = "workout",
    segments: pd.DataFrame | None = None,
    track: Track | None = None,
    start_time: datetime | None = None,
    power_band_w: float = DEFAULT_POWER_TOLERANCE_W,
    speed_band_mps: float = DEFAULT_SPEED_TOLERANCE_MPS,
) -> bytes:
    """The plan as a FIT file: a workout of power-target steps, or a course (see the module).

    Parameters
    ----------
    plan : Plan
        The ride.
    kind : {"workout", "course"}
        A workout (one step per segment) or a course (the track, timed).
    segments : pandas.DataFrame, optional
        The steps of a workout, a table of :func:`~optivelo.outputs.segments.segments_frame`;
        the pace card (:func:`~optivelo.outputs.pacecard.pace_card`) when omitted.
    track : Track, optional
        Positions of a course's points; :func:`route_track` when omitted.
    start_time : datetime, optional
        When the file is made and a course starts (UTC if naive); now when omitted.
    power_band_w : float
        A step's power target is its average power plus or minus this [W].
    speed_band_mps : float
        A step's secondary speed target is its average speed plus or minus this [m/s].

    Raises
    ------
    InputError
        For an unknown ``kind``.
    """
    from garmin_fit_sdk import Encoder

    start = _start(start_time)
    encoder = Encoder()
    if kind == "workout":
        frame = pace_card(plan) if segments is None else segments
        _encode_workout(encoder, plan, frame, start, power_band_w, speed_band_mps)
    elif kind == "course":
        card = pace_card(plan) if segments is None else segments
        where = route_track(plan) if track is None else track
        _encode_course(encoder, plan, where, start, card, _course_records(plan, where, start))
    else:
        raise InputError("fit.kind", f'must be "workout" or "course", got {kind!r}')
    return bytes(encoder.close())


def _fit_time(moment: datetime) -> int:
    """Seconds since the FIT epoch (1989-12-31 00:00 UTC)."""
    from garmin_fit_sdk.util import FIT_EPOCH_S

    return int(moment.timestamp()) - FIT_EPOCH_S


def _encode_workout(
    encoder: Encoder, plan: Plan, segments: pd.DataFrame, start: datetime, power_band_w: float, speed_band_mps: float
) -> None:
    encoder.write_mesg(
        {
            "mesg_num": _mesg_num("FILE_ID"),
            "type": "workout",
            "manufacturer": "development",
            "product": 0,
            "time_created": _fit_time(start),
        }
    )
    encoder.write_mesg(
        {
            "mesg_num": _mesg_num("WORKOUT"),
            "wkt_name": plan.problem.course.name,
            "sport": "cycling",
            "num_valid_steps": len(segments),
            "capabilities": "power",
        }
    )
    for index, row in enumerate(segments.to_dict("records")):
        power_w = row.get("target_power_w", row["power_w"])
        speed_mps = row.get("target_speed_kmh", row["speed_mps"] * 3.6) / 3.6
        low_w = max(1, round(power_w - power_band_w))
        high_w = max(low_w, round(power_w + power_band_w))
        low_mps = max(0.0, speed_mps - speed_band_mps)
        encoder.write_mesg(
            {
                "mesg_num": _mesg_num("WORKOUT_STEP"),
                "message_index": index,
                "wkt_step_name": f"{row['start_m'] / 1000.0:.2f}-{row['end_m'] / 1000.0:.2f} km",
                "notes": _label(row) + f" ({row['phase']})",
                "intensity": "active",
                # Sub-fields are written through their main fields: duration_distance [cm],
                # custom_target_power_* [W + 1000], custom_target_speed_* [mm/s].
                "duration_type": "distance",
                "duration_value": round(row["length_m"] * 100.0),
                "target_type": "power",
                "target_value": 0,
                "custom_target_value_low": low_w + _FIT_ABSOLUTE_WATTS,
                "custom_target_value_high": high_w + _FIT_ABSOLUTE_WATTS,
                "secondary_target_type": "speed",
                "secondary_target_value": 0,
                "secondary_custom_target_value_low": round(low_mps * 1000.0),
                "secondary_custom_target_value_high": round((speed_mps + speed_band_mps) * 1000.0),
            }
        )


def _semicircles(degrees: float) -> int:
    return round(degrees * 2**31 / 180.0)


def _course_records(plan: Plan, track: Track, start: datetime) -> list[dict[str, Any]]:
    """The course's ``record`` messages: the plan's points, timed, with their targets."""
    profile = plan.profile
    begin = _fit_time(start)
    origin = float(profile["distance_m"][0])
    rows = zip(
        track.latitude_deg,
        track.longitude_deg,
        profile["elevation_m"],
        profile["distance_m"],
        profile["time_s"],
        profile["speed_mps"],
        profile["power_w"],
        strict=True,
    )
    return [
        {
            "mesg_num": _mesg_num("RECORD"),
            "timestamp": begin + round(time),
            "position_lat": _semicircles(latitude),
            "position_long": _semicircles(longitude),
            "altitude": float(elevation),
            "distance": float(distance) - origin,
            "speed": float(speed),
            "power": round(power),
        }
        for latitude, longitude, elevation, distance, time, speed, power in rows
    ]


def _encode_course(
    encoder: Encoder,
    plan: Plan,
    track: Track,
    start: datetime,
    card: pd.DataFrame,
    records: Sequence[Mapping[str, Any]],
) -> None:
    begin = _fit_time(start)
    end = begin + round(plan.time_s)
    first = {
        "start_position_lat": _semicircles(track.latitude_deg[0]),
        "start_position_long": _semicircles(track.longitude_deg[0]),
    }
    encoder.write_mesg(
        {
            "mesg_num": _mesg_num("FILE_ID"),
            "type": "course",
            "manufacturer": "development",
            "product": 0,
            "time_created": begin,
        }
    )
    encoder.write_mesg({"mesg_num": _mesg_num("COURSE"), "name": plan.problem.course.name, "sport": "cycling"})
    encoder.write_mesg(
        {
            "mesg_num": _mesg_num("LAP"),
            "timestamp": end,
            "start_time": begin,
            **first,
            "end_position_lat": _semicircles(track.latitude_deg[-1]),
            "end_position_long": _semicircles(track.longitude_deg[-1]),
            "total_elapsed_time": plan.time_s,
            "total_timer_time": plan.time_s,
            "total_distance": plan.problem.course.length_m,
        }
    )
    encoder.write_mesg(
        {"mesg_num": _mesg_num("EVENT"), "timestamp": begin, "event": "timer", "event_type": "start", "event_group": 0}
    )
    for record in records:
        encoder.write_mesg(dict(record))
    _encode_course_points(encoder, plan, track, begin, card)
    encoder.write_mesg(
        {
            "mesg_num": _mesg_num("EVENT"),
            "timestamp": end,
            "event": "timer",
            "event_type": "stop_disable_all",
            "event_group": 0,
        }
    )


def _encode_course_points(encoder: Encoder, plan: Plan, track: Track, begin: int, card: pd.DataFrame) -> None:
    """A course point at the start of each segment of the card, named by its targets (at most 16 characters)."""
    profile = plan.profile
    origin = float(profile["distance_m"][0])
    for index, row in enumerate(card.to_dict("records")):
        at = float(row["start_m"])
        kind = "segment_start" if index else "generic"
        power = row.get("target_power_w", round(row["power_w"]))
        speed = row.get("target_speed_kmh", round(row["speed_mps"] * 3.6, 1))
        encoder.write_mesg(
            {
                "mesg_num": _mesg_num("COURSE_POINT"),
                "message_index": index,
                "timestamp": begin + round(float(np.interp(at, profile["distance_m"], profile["time_s"]))),
                "position_lat": _semicircles(float(np.interp(at, track.distance_m, track.latitude_deg))),
                "position_long": _semicircles(float(np.interp(at, track.distance_m, track.longitude_deg))),
                "distance": at - origin,
                "type": kind,
                "name": f"{power:.0f}W {speed:.1f}kmh"[:16],
            }
        )


def write_csv(plan: Plan, path: PathLike) -> Path:
    """Write the profile CSV of :func:`csv_text` to ``path``, atomically."""
    return write_atomically(path, csv_text(plan).encode("utf-8"))


def write_json(plan: Plan, path: PathLike) -> Path:
    """Write the plan's JSON (:meth:`~optivelo.ride.plan.Plan.to_json`, docs/reference/plan-json.rst), atomically."""
    return write_atomically(path, plan.to_json().encode("utf-8"))


def write_geojson(plan: Plan, path: PathLike, segments: pd.DataFrame | None = None, track: Track | None = None) -> Path:
    """Write the GeoJSON of :func:`geojson_dict` to ``path``, atomically."""
    return write_atomically(path, _geojson_bytes(plan, segments, track))


def _geojson_bytes(plan: Plan, segments: pd.DataFrame | None, track: Track | None) -> bytes:
    return json.dumps(geojson_dict(plan, segments, track), separators=(",", ":")).encode("utf-8")


def write_gpx(plan: Plan, path: PathLike, track: Track | None = None, start_time: datetime | None = None) -> Path:
    """Write the GPX of :func:`gpx_text` to ``path``, atomically."""
    return write_atomically(path, gpx_text(plan, track, start_time).encode("utf-8"))


def write_fit(
    plan: Plan,
    path: PathLike,
    kind: FitKind = "workout",
    segments: pd.DataFrame | None = None,
    track: Track | None = None,
    start_time: datetime | None = None,
) -> Path:
    """Write the FIT file of :func:`fit_bytes` to ``path``, atomically."""
    return write_atomically(path, fit_bytes(plan, kind, segments, track, start_time))


def _report_bytes(plan: Plan, segments: pd.DataFrame | None) -> bytes:
    """The HTML report, its plotting (matplotlib) imported only when a report is asked for."""
    from optivelo.outputs.report import report_html

    return report_html(plan, segments).encode("utf-8")


def write_outputs(
    plan: Plan,
    report: PathLike | None = None,
    fit: PathLike | None = None,
    gpx: PathLike | None = None,
    csv: PathLike | None = None,
    geojson: PathLike | None = None,
    json: PathLike | None = None,
    fit_course: PathLike | None = None,
    *,
    segments: pd.DataFrame | None = None,
    positions: tuple[ArrayLike, ArrayLike] | None = None,
    start_time: datetime | None = None,
    fit_kind: FitKind = "workout",
) -> list[Path]:
    """Write the requested files of a plan: render them all, then write each atomically.

    Parameters
    ----------
    plan : Plan
        The ride.
    report, fit, gpx, csv, geojson, json, fit_course : str or path-like, optional
        Where to write the HTML report, the FIT file (of ``fit_kind``), the GPX
        track, the profile CSV, the route GeoJSON, the plan JSON and a FIT course;
        each omitted one is not written.
    segments : pandas.DataFrame, optional
        The segments of the report, the FIT workout, the FIT course's course points
        and the GeoJSON; the pace card (:func:`~optivelo.outputs.pacecard.pace_card`) when omitted.
    positions : (array_like, array_like), optional
        Latitudes and longitudes [deg] at the course's distances (see :func:`route_track`).
    start_time : datetime, optional
        When the ride starts, for the GPX and FIT files; when omitted, the start of a plan made in a
        forecast's weather (its ``solver["weather"]["start_unix_s"]``), else now.
    fit_kind : {"workout", "course"}
        What the FIT file holds.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of the parameters.
    """
    start_time = start_time or _weather_start(plan)
    with_card = any(path is not None for path in (report, fit, geojson, fit_course))
    frame = pace_card(plan) if segments is None and with_card else segments  # not for JSON, GPX, CSV
    track = route_track(plan, positions) if (gpx or geojson or fit_course or (fit and fit_kind == "course")) else None
    renderers: Sequence[tuple[PathLike | None, Callable[[], bytes]]] = (
        (report, lambda: _report_bytes(plan, frame)),
        (fit, lambda: fit_bytes(plan, fit_kind, frame, track, start_time)),
        (gpx, lambda: gpx_text(plan, track, start_time).encode("utf-8")),
        (csv, lambda: csv_text(plan).encode("utf-8")),
        (geojson, lambda: _geojson_bytes(plan, frame, track)),
        (json, lambda: plan.to_json().encode("utf-8")),
        (fit_course, lambda: fit_bytes(plan, "course", frame, track, start_time)),
    )
    rendered = [(path, render()) for path, render in renderers if path is not None]
    return [write_atomically(path, data) for path, data in rendered]
