r"""Courses from GPS files: GPX, FIT, TCX (and CSV), resampled, cleaned, with headings and laps.

:func:`read_course` turns a file into a :class:`~optivelo.model.course.Course` on a
uniform distance grid:

* the file's pieces are joined into one track (:func:`~optivelo.io.track.assemble_track`):
  distances on the WGS84 ellipsoid or the file's own, duplicates dropped;
* for ``laps = N >= 2`` the track, a loop, is ridden N times, each lap closed
  by the line from its last point back to its first;
* the elevation is cleaned (:func:`~optivelo.io.elevation.clean_elevation`) onto
  a grid of map distances; a file without elevations is an error unless a flat
  course is asked for, at ``altitude_m`` (sea level unless given: the altitude
  sets the air density);
* the course's distance is measured **along the road**: the length of the 3D
  polyline of the map (geodesic) distances and the cleaned elevations,
  :math:`ds = \sqrt{dx_h^2 + dh^2}` (:func:`road_distance_m`). The paper's ``x``
  (eq. 8) is the distance travelled, so the grade ``h'(x)`` of the weight term
  is the sine of the road's inclination and the plan covers the road's length
  (a 6 km climb at 8 % is 19 m longer than on the map). The course grid, the
  headings, the wind, speed limits, surfaces, the plan's profile and its exports
  are all on this axis. A file's own distances (a wheel sensor's, a device's)
  are taken as measured along the road already, as are CSV courses;
* the heading is the geodesic forward azimuth along the route, taken between
  consecutive grid points and smoothed by a quadratic Savitzky-Golay filter
  over ``heading_smoothing_m`` (which keeps a steady turn, as on a circular
  track, exactly), so that a wind vector can be split into tail and cross
  components (:class:`~optivelo.model.wind.Wind`);
* latitude and longitude on the grid are kept in :attr:`Course.columns`
  (``latitude_deg``, ``longitude_deg``) for writing plans back onto a map.

CSV files go to :func:`~optivelo.io.csv.read_course_csv` as they are: a CSV
course is a prepared profile, not a recording, and is not cleaned.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.bounds import ELEVATION_M
from optivelo.defaults import DEFAULT_RESOLUTION_M
from optivelo.errors import InputError
from optivelo.io.csv import csv_course
from optivelo.io.elevation import ElevationCleaning, ElevationReport, clean_elevation
from optivelo.io.fit import read_fit_pieces
from optivelo.io.gpx import read_gpx_pieces
from optivelo.io.tcx import read_tcx_pieces
from optivelo.io.track import DEFAULT_MAX_GAP_M, DistanceSource, Track, assemble_track, geodesic_steps
from optivelo.model.course import Course, uniform_grid
from optivelo.model.fields import Field

__all__ = [
    "COURSE_SUFFIXES",
    "DEFAULT_CLEANING",
    "DEFAULT_HEADING_SMOOTHING_M",
    "DEFAULT_RESOLUTION_M",
    "CourseSamples",
    "ImportedCourse",
    "course_from_track",
    "course_samples",
    "import_course",
    "read_course",
    "read_track",
    "road_distance_m",
    "route_heading_deg",
    "savitzky_golay_quadratic",
]


TRACK_READERS = {".gpx": read_gpx_pieces, ".fit": read_fit_pieces, ".tcx": read_tcx_pieces}
"""The reader of each kind of GPS file, by suffix."""

COURSE_SUFFIXES = (*TRACK_READERS, ".csv")
"""The suffixes of the course files :func:`read_course` reads."""

DEFAULT_HEADING_SMOOTHING_M = 50.0
"""Width of the window that smooths the heading [m]."""

DEFAULT_CLEANING = ElevationCleaning()
"""The elevation cleaning applied to GPS files unless told otherwise."""

_STILL_M = 1e-3
"""Grid steps whose positions are closer than this give no heading [m] (the track stood still)."""


@dataclass(frozen=True)
class ImportedCourse:
    """A course read from a file, with what was done to it.

    Attributes
    ----------
    course : Course
        The course.
    track : Track or None
        The points it was made from (one lap); ``None`` for a CSV file.
    elevation : ElevationReport or None
        What cleaning did (ascent before and after); ``None`` when not cleaned.
    laps : int
        How many times the track is ridden.
    notes : tuple of str
        What was done to the file beyond the usual (read up to a break, a flat course
        made of a file without elevations...): the track's notes and the course's.
    """

    course: Course
    track: Track | None
    elevation: ElevationReport | None
    laps: int = 1
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        """Lines for a rider: the course, its points, what cleaning did (km, m, %), then a line per note."""
        course = self.course
        step = course.distance_m[1] - course.distance_m[0]
        first = f"{course.name}: {course.length_m / 1000.0:.3f} km on a {step:.3g} m grid"
        if self.track is not None:
            laps = f" x {self.laps} laps" if self.laps > 1 else ""
            first += (
                f" ({self.track.distance_m.size} points{laps}, distances {self.track.distance_source}, "
                f"{self.track.dropped_points} points dropped)"
            )
        lines = [first] if self.elevation is None else [first, f"  {self.elevation.summary()}"]
        return "\n".join([*lines, *(f"  note: {note}" for note in self.notes)])


def read_track(
    path: str | os.PathLike[str],
    part: int | None = None,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    distance_source: DistanceSource = "auto",
    *,
    ignore_crc: bool = False,
) -> Track:
    """Read the points of a GPX, FIT or TCX file as one track.

    Parameters
    ----------
    path : str or path-like
        The file; its suffix (``.gpx``, ``.fit``, ``.tcx``, any case) says its format.
    part : int, optional
        Which part of a file with several, counted from 1 (see
        :func:`~optivelo.io.track.assemble_track`).
    max_gap_m : float
        Largest gap between pieces bridged by a straight line [m].
    distance_source : {"auto", "file", "geodesic"}
        The file's own distances, geodesics, or the file's where every point has one.
    ignore_crc : bool
        Read a FIT file failing its checksum anyway (see :func:`~optivelo.io.fit.read_fit_pieces`).

    Raises
    ------
    InputError
        Naming the file and what is wrong with it.
    """
    file = Path(path)
    reader = TRACK_READERS.get(file.suffix.lower())
    if reader is None:
        raise InputError(
            str(file), f"unknown kind of course file {file.suffix!r}; give one of {', '.join(COURSE_SUFFIXES)}"
        )
    pieces = read_fit_pieces(file, ignore_crc) if reader is read_fit_pieces else reader(file)
    return assemble_track(str(file), pieces, part, max_gap_m, distance_source)


def import_course(
    path: str | os.PathLike[str],
    resolution_m: float | None = None,
    *,
    laps: int = 1,
    part: int | None = None,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    distance_source: DistanceSource = "auto",
    flat_if_missing: bool = False,
    altitude_m: float | None = None,
    cleaning: ElevationCleaning | None = DEFAULT_CLEANING,
    heading_smoothing_m: float = DEFAULT_HEADING_SMOOTHING_M,
    name: str | None = None,
    ignore_crc: bool = False,
) -> ImportedCourse:
    """Read a course file into a course on a uniform grid, and say what was done to it.

    Parameters
    ----------
    path : str or path-like
        A ``.gpx``, ``.fit``, ``.tcx`` or ``.csv`` file.
    resolution_m : float, optional
        Step of the grid [m]: :data:`DEFAULT_RESOLUTION_M` for a GPS file, the
        file's own rows for a CSV file when omitted.
    laps : int
        How many times to ride a loop (GPS files).
    part : int, optional
        Which part of a file holding several far apart, counted from 1.
    max_gap_m : float
        Largest gap bridged between pieces, and between the end and the start
        of a loop ridden in laps [m].
    distance_source : {"auto", "file", "geodesic"}
        Where the distances come from (see :func:`read_track`).
    flat_if_missing : bool
        Make a flat course of a file without elevations (none, or all 0) rather
        than refuse it.
    altitude_m : float, optional
        The elevation of that flat course [m] (it sets the air density); sea level when omitted.
    cleaning : ElevationCleaning or None
        How to clean the elevation; ``None`` takes the raw points as they are
        (interpolated, PCHIP).
    heading_smoothing_m : float
        Width of the window smoothing the heading [m]; 0 for none.
    name : str, optional
        Label of the course; the file name (and part) by default.
    ignore_crc : bool
        Read a FIT file failing its checksum anyway.

    Raises
    ------
    InputError
        Naming the file and what is wrong: see :func:`read_track`; also no
        elevations, a loop that is not closed, bad options.
    """
    file = Path(path)
    if file.suffix.lower() == ".csv":
        if laps != 1 or part is not None:
            raise InputError(str(file), "laps and part apply to GPX, FIT and TCX files, not to a CSV course")
        course, notes = csv_course(file, resolution_m, name)
        return ImportedCourse(course, None, None, notes=notes)
    track = read_track(file, part, max_gap_m, distance_source, ignore_crc=ignore_crc)
    return course_samples(
        track,
        resolution_m,
        laps=laps,
        max_gap_m=max_gap_m,
        flat_if_missing=flat_if_missing,
        altitude_m=altitude_m,
        cleaning=cleaning,
        heading_smoothing_m=heading_smoothing_m,
        name=name,
    ).imported()


def course_from_track(
    track: Track,
    resolution_m: float | None = None,
    *,
    laps: int = 1,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    flat_if_missing: bool = False,
    altitude_m: float | None = None,
    cleaning: ElevationCleaning | None = DEFAULT_CLEANING,
    heading_smoothing_m: float = DEFAULT_HEADING_SMOOTHING_M,
    name: str | None = None,
) -> ImportedCourse:
    """Make a course of a track already read (see :func:`import_course` for the parameters).

    Examples
    --------
    >>> from optivelo.io import bundled_course_path
    >>> track = read_track(bundled_course_path("korita-zbevnica.gpx"), part=1)
    >>> imported = course_from_track(track, 20.0, laps=2)
    >>> imported.course.name, round(imported.course.length_m)
    ('korita-zbevnica part 1 x 2', 17395)
    """
    return course_samples(
        track,
        resolution_m,
        laps=laps,
        max_gap_m=max_gap_m,
        flat_if_missing=flat_if_missing,
        altitude_m=altitude_m,
        cleaning=cleaning,
        heading_smoothing_m=heading_smoothing_m,
        name=name,
    ).imported()


@dataclass(frozen=True)
class CourseSamples:
    """A course made of a track up to its fields: arrays, the track and what was done (all picklable).

    What :func:`course_samples` computes (reading aside, the whole cost of a course:
    cleaning, road distances, headings); :meth:`imported` interpolates the fields.
    """

    track: Track
    grid_m: FloatArray
    road_m: FloatArray
    elevation_m: FloatArray
    heading_deg: FloatArray | None
    columns: dict[str, FloatArray]
    label: str
    report: ElevationReport | None
    laps: int
    notes: tuple[str, ...]

    def imported(self) -> ImportedCourse:
        """The course: the elevation (on the road's distances) and the heading (on the grid) interpolated."""
        heading = None if self.heading_deg is None else Field.from_samples(self.grid_m, self.heading_deg)
        course = Course(
            self.grid_m, Field.from_samples(self.road_m, self.elevation_m), heading, self.label, columns=self.columns
        )
        return ImportedCourse(course, self.track, self.report, self.laps, self.notes)


def course_samples(
    track: Track,
    resolution_m: float | None = None,
    *,
    laps: int = 1,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    flat_if_missing: bool = False,
    altitude_m: float | None = None,
    cleaning: ElevationCleaning | None = DEFAULT_CLEANING,
    heading_smoothing_m: float = DEFAULT_HEADING_SMOOTHING_M,
    name: str | None = None,
) -> CourseSamples:
    """:func:`course_from_track` up to the fields (the same parameters): ``course_samples(...).imported()``."""
    if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
        raise InputError("laps", f"must be a whole number of laps, at least 1, got {laps!r}")
    if not np.isfinite(heading_smoothing_m) or heading_smoothing_m < 0.0:
        raise InputError("heading_smoothing_m", f"must be a width of at least 0 m, got {heading_smoothing_m!r}")
    notes = list(track.notes)
    elevation_m = _elevations(track, flat_if_missing, altitude_m, notes)
    distance, latitude, longitude, elevation = _ridden(track, elevation_m, laps, max_gap_m)
    step = DEFAULT_RESOLUTION_M if resolution_m is None else resolution_m
    flat_grid = uniform_grid(0.0, float(distance[-1]), step)
    cleaned = None if cleaning is None else clean_elevation(distance, elevation, flat_grid, cleaning)
    profile_at, profile_m = (distance, elevation) if cleaned is None else (cleaned.distance_m, cleaned.elevation_m)
    road_at = road_distance_m(profile_at, profile_m) if track.distance_source == "geodesic" else profile_at
    grid = uniform_grid(0.0, float(road_at[-1]), step)
    horizontal = np.interp(grid, road_at, profile_at)  # where each road grid point lies on the map [m]
    heading = None
    columns: dict[str, FloatArray] = {"distance_m": grid}
    if track.has_positions:
        flat_heading = route_heading_deg(distance, latitude, longitude, flat_grid, heading_smoothing_m)
        heading = np.interp(horizontal, flat_grid, flat_heading)
        known = np.isfinite(latitude) & np.isfinite(longitude)
        columns["latitude_deg"] = np.interp(horizontal, distance[known], latitude[known])
        columns["longitude_deg"] = np.interp(horizontal, distance[known], np.unwrap(longitude[known], period=360.0))
    label = name if name is not None else track.name if laps == 1 else f"{track.name} x {laps}"
    if not track.has_positions:
        notes.append("the file has no positions: the course has no heading, so a wind can only be along the route")
    report = None if cleaned is None else cleaned.report.on_road(profile_at, road_at)
    return CourseSamples(track, grid, road_at, profile_m, heading, columns, label, report, laps, tuple(notes))


def read_course(
    path: str | os.PathLike[str],
    resolution_m: float | None = None,
    *,
    laps: int = 1,
    part: int | None = None,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    distance_source: DistanceSource = "auto",
    flat_if_missing: bool = False,
    altitude_m: float | None = None,
    cleaning: ElevationCleaning | None = DEFAULT_CLEANING,
    heading_smoothing_m: float = DEFAULT_HEADING_SMOOTHING_M,
    name: str | None = None,
    ignore_crc: bool = False,
) -> Course:
    """Read a GPX, FIT, TCX or CSV course file into a course; the parameters are those of :func:`import_course`.

    Examples
    --------
    >>> from optivelo.io import bundled_course_path
    >>> course = read_course(bundled_course_path("korita-zbevnica.gpx"), part=2)
    >>> course.name, round(course.length_m)
    ('korita-zbevnica part 2', 6321)
    """
    return import_course(
        path,
        resolution_m,
        laps=laps,
        part=part,
        max_gap_m=max_gap_m,
        distance_source=distance_source,
        flat_if_missing=flat_if_missing,
        altitude_m=altitude_m,
        cleaning=cleaning,
        heading_smoothing_m=heading_smoothing_m,
        name=name,
        ignore_crc=ignore_crc,
    ).course


def route_heading_deg(
    distance_m: FloatArray,
    latitude_deg: FloatArray,
    longitude_deg: FloatArray,
    grid_m: FloatArray,
    smoothing_m: float = DEFAULT_HEADING_SMOOTHING_M,
) -> FloatArray:
    """Compass bearing of travel at the grid points [deg], unwrapped (it may pass 360).

    The positions are interpolated onto the grid; the forward azimuth of the
    geodesic between consecutive grid points is taken as the heading half way
    between them, interpolated back onto the grid points (extrapolated
    linearly to the two ends, half a step beyond) and smoothed by a
    quadratic Savitzky-Golay filter whose window covers ``smoothing_m``.

    Parameters
    ----------
    distance_m : ndarray
        Distances of the points [m], strictly increasing.
    latitude_deg, longitude_deg : ndarray
        Their positions [deg]; NaN where unknown.
    grid_m : ndarray
        The uniform course grid [m].
    smoothing_m : float
        Width of the smoothing window [m]; no smoothing below three grid steps.
    """
    known = np.isfinite(latitude_deg) & np.isfinite(longitude_deg)
    latitude = np.interp(grid_m, distance_m[known], latitude_deg[known])
    longitude = np.interp(grid_m, distance_m[known], np.unwrap(longitude_deg[known], period=360.0))
    length, azimuth = geodesic_steps(latitude, longitude)
    moving = length > _STILL_M
    if not np.any(moving):
        raise InputError("course.heading_deg", "the track's positions do not move; no heading can be taken")
    middle = 0.5 * (grid_m[:-1] + grid_m[1:])
    heading = _interpolate_linearly(grid_m, middle[moving], np.unwrap(azimuth[moving], period=360.0))
    window = int(smoothing_m / (grid_m[1] - grid_m[0])) // 2 * 2 + 1
    window = min(window, (grid_m.size - 1) // 2 * 2 + 1)
    if window < 3:
        return heading
    return savitzky_golay_quadratic(heading, window)


def savitzky_golay_quadratic(values: FloatArray, window: int) -> FloatArray:
    """Values smoothed by a quadratic Savitzky-Golay filter: least-squares parabolas over ``window`` points.

    Each value is replaced by the value at its point of the parabola fitted to
    the ``window`` points centred on it; within half a window of either end, by
    the parabola fitted to the first (last) ``window`` points -- scipy's
    ``savgol_filter(values, window, 2, mode="interp")``, without importing
    scipy.signal (and scipy.stats with it) at start-up.

    Parameters
    ----------
    values : ndarray
        Samples on a uniform grid, at least ``window``.
    window : int
        Odd number of points of a fit, at least 3.

    Examples
    --------
    A parabola passes unchanged; a kink at its end is spread over the last window:

    >>> (savitzky_golay_quadratic(np.array([0.0, 1.0, 4.0, 9.0, 16.0, 25.0]), 5).round(3) + 0.0).tolist()
    [0.0, 1.0, 4.0, 9.0, 16.0, 25.0]
    >>> (savitzky_golay_quadratic(np.array([0.0, 1.0, 4.0, 9.0, 16.0, 30.0]), 5).round(3) + 0.0).tolist()
    [0.0, 1.0, 4.0, 8.571, 17.286, 29.429]
    """
    half = window // 2
    offsets = np.arange(-half, half + 1, dtype=float)
    basis = np.vander(offsets, 3, increasing=True)
    projection = basis @ np.linalg.pinv(basis)  # window x window: the fitted parabola at each point
    smoothed = np.empty_like(values, dtype=float)
    smoothed[half : values.size - half] = np.convolve(values, projection[half][::-1], mode="valid")
    smoothed[:half] = projection[:half] @ values[:window]
    smoothed[values.size - half :] = projection[half + 1 :] @ values[values.size - window :]
    return smoothed


def road_distance_m(distance_m: FloatArray, elevation_m: FloatArray) -> FloatArray:
    r"""Distance along the road at each point of a profile [m]: the length of the 3D polyline.

    .. math:: s_i = \sum_{k < i} \sqrt{\Delta x_k^2 + \Delta h_k^2}

    with :math:`\Delta x` the horizontal (map) step and :math:`\Delta h` the rise.
    The course's distance ``x`` of eq. (8) is this one, so that the grade
    ``h'(x)`` of the weight term is the sine of the road's inclination, and a
    rider covers the road's length, not the map's.

    Parameters
    ----------
    distance_m : ndarray
        Horizontal distances of the points [m], strictly increasing.
    elevation_m : ndarray
        Their elevations [m].

    Examples
    --------
    A 6 km climb at 8 % on the map is 19.2 m longer on the road:

    >>> road = road_distance_m(np.array([0.0, 6000.0]), np.array([0.0, 480.0]))
    >>> round(float(road[-1] - 6000.0), 1)
    19.2
    """
    steps = np.hypot(np.diff(distance_m), np.diff(elevation_m))
    return np.concatenate(([float(distance_m[0])], float(distance_m[0]) + np.cumsum(steps)))


def _interpolate_linearly(x: FloatArray, known_x: FloatArray, known: FloatArray) -> FloatArray:
    """Interpolate linearly, and extrapolate linearly beyond the first and last known points (constant for one)."""
    values = np.interp(x, known_x, known)
    if known_x.size < 2:
        return values
    before, after = x < known_x[0], x > known_x[-1]
    values[before] = known[0] + (x[before] - known_x[0]) * (known[1] - known[0]) / (known_x[1] - known_x[0])
    values[after] = known[-1] + (x[after] - known_x[-1]) * (known[-1] - known[-2]) / (known_x[-1] - known_x[-2])
    return values


def _elevations(track: Track, flat_if_missing: bool, altitude_m: float | None, notes: list[str]) -> FloatArray:
    """The track's elevations, gaps interpolated in distance.

    A flat course at ``altitude_m`` (0 m unless given) when asked and the file has
    none; a note for the rider is then added to ``notes``.
    """
    if altitude_m is not None:
        ELEVATION_M.check("altitude_m", altitude_m)
    h = track.elevation_m
    known = np.isfinite(h)
    if not np.any(known) or np.all(h[known] == 0.0):
        what = "no elevations" if not np.any(known) else "only elevations of 0 m (none recorded?)"
        if flat_if_missing:
            level = 0.0 if altitude_m is None else altitude_m
            hint = "" if altitude_m is not None else " (give the altitude for the air density: altitude_m, --altitude)"
            notes.append(f"the file has {what}: a flat course at {level:g} m{hint}")
            return np.full(h.shape, level)
        raise InputError(
            track.file,
            f"has {what}; give a file with elevations, or ask for a flat course "
            "(flat_if_missing=True, optivelo plan --flat, with --altitude M for its altitude)",
        )
    return np.interp(track.distance_m, track.distance_m[known], h[known])


def _ridden(
    track: Track, elevation_m: FloatArray, laps: int, max_gap_m: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Distances, latitudes, longitudes and elevations of the points as ridden: ``laps`` times round a loop."""
    arrays = (track.distance_m, track.latitude_deg, track.longitude_deg, elevation_m)
    if laps == 1:
        return arrays
    gap = track.closing_gap_m()
    if gap > max_gap_m:
        raise InputError(
            track.file,
            f"is not a loop: its end is {gap:.0f} m from its start (more than max_gap_m = {max_gap_m:g} m); "
            "only a loop can be ridden in laps",
        )
    lap_m = track.length_m + gap
    distance = np.concatenate([track.distance_m + k * lap_m for k in range(laps)] + [np.array([laps * lap_m])])
    others = [np.concatenate([values] * laps + [values[:1]]) for values in arrays[1:]]
    ahead = np.concatenate(([True], np.diff(distance) > 0.0))  # a loop closed exactly repeats its first point
    return distance[ahead], others[0][ahead], others[1][ahead], others[2][ahead]
