"""Recorded or planned tracks: points in order, joined from a file's pieces, with distances along them.

A GPS file holds one or more pieces -- the segments of its tracks, the laps of an
activity -- each a list of points with a position, maybe an elevation, maybe a
distance of the file's own. :func:`assemble_track` joins pieces whose ends lie
within ``max_gap_m`` of each other into one *part* (the straight line across a
small gap -- a lost fix, a tunnel -- counts as ridden); a file whose pieces fall
into several parts far apart (two rides in one file) must say which part to take.
A step between consecutive points longer than :data:`~optivelo.bounds.TELEPORT_STEP_M`
(a GPS glitch, two recordings glued together) splits a piece there, as a gap does.
Positions and elevations outside :mod:`optivelo.bounds` are refused, naming the point;
what is done to a file beyond joining its pieces (a split, distances shifted to start
at 0, a file read only up to a break) is said in :attr:`Track.notes`.
Distances are geodesics on the WGS84 ellipsoid [1]_ (horizontal, as on a map) or
the file's own (a wheel sensor's, a device's). Points that add no distance
(a stop, a repeated point) are dropped.

References
----------
.. [1] C. F. F. Karney, "Algorithms for geodesics", J. Geodesy 87, 43-55, 2013.
   https://doi.org/10.1007/s00190-012-0578-z (as implemented by PROJ, via pyproj).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.bounds import ELEVATION_M, LATITUDE_DEG, LONGITUDE_DEG, MAX_GAP_M, TELEPORT_STEP_M, Bound
from optivelo.defaults import DEFAULT_MAX_GAP_M
from optivelo.errors import InputError

__all__ = [
    "DEFAULT_MAX_GAP_M",
    "DistanceSource",
    "Piece",
    "Track",
    "assemble_track",
    "geodesic_steps",
    "label",
    "read_bytes",
]

DistanceSource = Literal["auto", "file", "geodesic"]



@dataclass(frozen=True)
class Piece:
    """The points of one segment, lap or track of a file, in order; NaN where a value is missing.

    Attributes
    ----------
    label : str
        Where the piece is in the file, for messages (e.g. ``"track 2 'Ride', segment 1"``).
    latitude_deg, longitude_deg : ndarray
        Position on the WGS84 ellipsoid [deg].
    elevation_m : ndarray
        Elevation [m].
    distance_m : ndarray
        The file's own distance from its start [m].
    notes : tuple of str
        What the reader did to the file beyond reading it (e.g. read it up to a break).
    """

    label: str
    latitude_deg: FloatArray
    longitude_deg: FloatArray
    elevation_m: FloatArray
    distance_m: FloatArray
    notes: tuple[str, ...] = ()

    @classmethod
    def from_rows(cls, label: str, rows: Sequence[Sequence[float]], notes: tuple[str, ...] = ()) -> Piece:
        """A piece from rows of (latitude [deg], longitude [deg], elevation [m], distance [m]), NaN where missing."""
        values = np.asarray(rows, dtype=float).reshape(-1, 4)
        return cls(label, values[:, 0], values[:, 1], values[:, 2], values[:, 3], notes)

    def split(self, at: Sequence[int]) -> list[Piece]:
        """The piece cut before each of the points ``at`` (indices, increasing), labelled by their points."""
        edges = [0, *at, self.size]
        return [
            Piece(
                f"{self.label} (points {start + 1}-{end})",
                self.latitude_deg[start:end],
                self.longitude_deg[start:end],
                self.elevation_m[start:end],
                self.distance_m[start:end],
                self.notes if start == 0 else (),
            )
            for start, end in pairwise(edges)
        ]

    @property
    def size(self) -> int:
        """Number of points."""
        return int(self.latitude_deg.size)

    @property
    def positioned(self) -> NDArray[np.bool_]:
        """Which points have a position."""
        return np.isfinite(self.latitude_deg) & np.isfinite(self.longitude_deg)


@dataclass(frozen=True)
class Track:
    """The points of one part of a file, each further along than the one before.

    Attributes
    ----------
    file : str
        The file it was read from.
    name : str
        A label: the file name, and the part when the file has several.
    distance_m : ndarray
        Distance from the first point [m], strictly increasing.
    latitude_deg, longitude_deg : ndarray
        Positions [deg]; NaN where the file has none.
    elevation_m : ndarray
        Elevations [m]; NaN where the file has none.
    dropped_points : int
        Points dropped because they added no distance, or had neither a
        position nor a distance of the file's own.
    distance_source : {"file", "geodesic"}
        Where the distances come from.
    notes : tuple of str
        What was done to the file to make this track (see the module), for the rider to read.
    """

    file: str
    name: str
    distance_m: FloatArray
    latitude_deg: FloatArray
    longitude_deg: FloatArray
    elevation_m: FloatArray
    dropped_points: int
    distance_source: Literal["file", "geodesic"]
    notes: tuple[str, ...] = ()

    @property
    def length_m(self) -> float:
        """Distance from the first to the last point [m]."""
        return float(self.distance_m[-1])

    @property
    def has_positions(self) -> bool:
        """Whether at least two points have a position (enough for a heading)."""
        return int(np.count_nonzero(np.isfinite(self.latitude_deg))) >= 2

    def closing_gap_m(self) -> float:
        """Geodesic distance from the last positioned point back to the first [m] (0 without positions)."""
        where = np.flatnonzero(np.isfinite(self.latitude_deg) & np.isfinite(self.longitude_deg))
        if where.size < 2:
            return 0.0
        ends = where[[-1, 0]]
        return float(geodesic_steps(self.latitude_deg[ends], self.longitude_deg[ends])[0][0])


def read_bytes(path: Path) -> bytes:
    """The content of a file, or :class:`~optivelo.errors.InputError` naming it when missing, unreadable or empty."""
    try:
        content = path.read_bytes()
    except FileNotFoundError:
        raise InputError(str(path), "no such file; give the path of a GPX, FIT, TCX or CSV course") from None
    except OSError as error:
        raise InputError(str(path), f"cannot be read: {error}") from None
    if not content:
        raise InputError(str(path), "is empty")
    return content


def label(kind: str, number: int, name: str | None) -> str:
    """Name a piece of a file for messages: ``"track 2 'Ride'"``, or ``"track 2"`` when it has no name."""
    return f"{kind} {number} {name!r}" if name else f"{kind} {number}"


def geodesic_steps(latitude_deg: FloatArray, longitude_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Lengths [m] and forward azimuths [deg] of the geodesics between consecutive points on WGS84.

    Parameters
    ----------
    latitude_deg, longitude_deg : ndarray
        Positions [deg], at least one.

    Returns
    -------
    length_m, azimuth_deg : ndarray
        One per step (one fewer than points); the azimuth is the compass bearing
        at the start of the step (0 = north, 90 = east).

    Examples
    --------
    >>> length, azimuth = geodesic_steps(np.array([0.0, 0.0]), np.array([0.0, 1.0]))
    >>> round(float(length[0]), 3), float(azimuth[0])
    (111319.491, 90.0)
    """
    from pyproj import Geod

    azimuth, _, length = Geod(ellps="WGS84").inv(
        longitude_deg[:-1], latitude_deg[:-1], longitude_deg[1:], latitude_deg[1:]
    )
    return np.asarray(length, dtype=float), np.asarray(azimuth, dtype=float)


def assemble_track(
    file: str,
    pieces: Sequence[Piece],
    part: int | None = None,
    max_gap_m: float = DEFAULT_MAX_GAP_M,
    distance_source: DistanceSource = "auto",
) -> Track:
    """Join a file's pieces into the track of one part, with distances along it.

    Parameters
    ----------
    file : str
        The file, for messages.
    pieces : sequence of Piece
        The file's pieces in order; empty ones are skipped.
    part : int, optional
        Which part to take, counted from 1, when the pieces fall into several
        parts (gaps above ``max_gap_m`` between them).
    max_gap_m : float
        Largest gap between pieces that is bridged by a straight line [m].
    distance_source : {"auto", "file", "geodesic"}
        The file's own distances (``"file"``), geodesics between the positions
        (``"geodesic"``), or the file's when every point has one (``"auto"``).

    Raises
    ------
    InputError
        Naming the file: no points, several parts and no choice, distances
        that go backwards, every point at the same place, and so on.
    """
    MAX_GAP_M.check("max_gap_m", max_gap_m)
    filled = [piece for piece in pieces if piece.size > 0]
    if not filled:
        what = f"{len(pieces)} empty segments" if pieces else "no segments"
        raise InputError(file, f"has no track points ({what}); a course needs at least two points")
    for piece in filled:
        _check_ranges(file, piece)
    split = [cut for piece in filled for cut in _split_at_teleports(piece, max_gap_m)]
    parts = _parts(split, max_gap_m)
    chosen = _choose(file, parts, part, max_gap_m)
    points = _concatenate(chosen)
    source = _distance_source(file, points, distance_source)
    distance = _distances(file, points, source)
    notes = [note for piece in filled for note in piece.notes]
    if len(split) > len(filled):
        notes.append(
            f"{len(split) - len(filled)} steps longer than {TELEPORT_STEP_M / 1000.0:g} km between consecutive "
            f"points (GPS glitches?) split the track: {', '.join(piece.label for piece in split)}"
        )
    keep = _keep(distance)
    if np.count_nonzero(keep) < 2:
        raise InputError(
            file,
            f"all {points.size} points are at the same place (duplicates dropped); a course needs at least two "
            "points apart",
        )
    stem = Path(file).stem
    name = stem if len(parts) == 1 else f"{stem} part {parts.index(chosen) + 1}"
    first = float(distance[keep][0])
    if source == "file" and first != 0.0:
        notes.append(f"the file's distances start at {first:g} m; shifted to start at 0 m")
    return Track(
        file=file,
        name=name,
        distance_m=distance[keep] - distance[keep][0],
        latitude_deg=points.latitude_deg[keep],
        longitude_deg=points.longitude_deg[keep],
        elevation_m=points.elevation_m[keep],
        dropped_points=points.size - int(np.count_nonzero(keep)),
        distance_source=source,
        notes=tuple(notes),
    )


_POINT_BOUNDS: tuple[tuple[str, str, Bound], ...] = (
    ("latitude_deg", "latitude", LATITUDE_DEG),
    ("longitude_deg", "longitude", LONGITUDE_DEG),
    ("elevation_m", "elevation", ELEVATION_M),
)
"""Per column of a piece: its name in messages and its bound; NaN (missing) is allowed."""


def _check_ranges(file: str, piece: Piece) -> None:
    """Refuse a piece with a position or elevation outside its bound, naming the first such point."""
    for column, name, bound in _POINT_BOUNDS:
        values = getattr(piece, column)
        bad = ~np.isnan(values) & ~((values >= bound.low) & (values <= bound.high))
        if np.any(bad):
            i = int(np.argmax(bad))
            bound.check(file, float(values[i]), f"point {i + 1} ({piece.label}): {name} ")
    steps = np.diff(piece.distance_m)
    if np.any(np.isinf(piece.distance_m)) or np.any(steps > TELEPORT_STEP_M):
        i = int(np.argmax(np.isinf(piece.distance_m[1:]) | (steps > TELEPORT_STEP_M))) + 1
        raise InputError(
            file,
            f"point {i + 1} ({piece.label}): the file's distance jumps from {piece.distance_m[i - 1]:g} m to "
            f"{piece.distance_m[i]:g} m, more than {TELEPORT_STEP_M:g} m in one step; the file is corrupt there "
            "(or use distance_source='geodesic')",
        )


def _split_at_teleports(piece: Piece, max_gap_m: float) -> list[Piece]:
    """The piece cut at every step between consecutive positioned points longer than the teleport step and the gap."""
    where = np.flatnonzero(piece.positioned)
    if where.size < 2:
        return [piece]
    length = geodesic_steps(piece.latitude_deg[where], piece.longitude_deg[where])[0]
    jumps = where[1:][length > max(TELEPORT_STEP_M, max_gap_m)]
    return piece.split(jumps.tolist()) if jumps.size else [piece]


def _gap_m(before: Piece, after: Piece) -> float:
    """Geodesic distance from the last positioned point of one piece to the first of the next [m]; 0 if unknown."""
    ends = np.flatnonzero(before.positioned)
    starts = np.flatnonzero(after.positioned)
    if ends.size == 0 or starts.size == 0:
        return 0.0
    latitude = np.array([before.latitude_deg[ends[-1]], after.latitude_deg[starts[0]]])
    longitude = np.array([before.longitude_deg[ends[-1]], after.longitude_deg[starts[0]]])
    return float(geodesic_steps(latitude, longitude)[0][0])


def _parts(pieces: list[Piece], max_gap_m: float) -> list[list[Piece]]:
    """Group consecutive pieces into parts, starting a new part after a gap above ``max_gap_m``."""
    parts = [[pieces[0]]]
    for before, after in pairwise(pieces):
        if _gap_m(before, after) > max_gap_m:
            parts.append([after])
        else:
            parts[-1].append(after)
    return parts


def _choose(file: str, parts: list[list[Piece]], part: int | None, max_gap_m: float) -> list[Piece]:
    """The pieces of the part asked for, or of the only part."""
    if part is None and len(parts) == 1:
        return parts[0]
    if part is not None and 1 <= part <= len(parts):
        return parts[part - 1]
    listing = "; ".join(f"part {i}: {_describe(pieces)}" for i, pieces in enumerate(parts, start=1))
    gaps = [_gap_m(a[-1], b[0]) for a, b in pairwise(parts)]
    if part is not None:
        raise InputError(file, f"has {len(parts)} parts, not a part {part}: {listing}")
    raise InputError(
        file,
        f"holds {len(parts)} parts more than {max_gap_m:g} m apart (gaps of {', '.join(f'{g:.0f}' for g in gaps)} m): "
        f"{listing}. Choose one with part=N (optivelo plan --part N, scenario course.part), or join them by "
        f"straight lines with max_gap_m above {max(gaps):.0f} m (optivelo plan --max-gap {math.ceil(max(gaps))}, "
        "scenario course.max_gap_m)",
    )


def _describe(pieces: list[Piece]) -> str:
    """Describe a part for a message: its pieces, points and length."""
    joined = _concatenate(pieces)
    where = joined.positioned
    length = float(geodesic_steps(joined.latitude_deg[where], joined.longitude_deg[where])[0].sum())
    return f"{' + '.join(p.label for p in pieces)}, {joined.size} points, {length / 1000.0:.2f} km"


def _concatenate(pieces: list[Piece]) -> Piece:
    """One piece holding the points of several in order."""
    return Piece(
        " + ".join(p.label for p in pieces),
        np.concatenate([p.latitude_deg for p in pieces]),
        np.concatenate([p.longitude_deg for p in pieces]),
        np.concatenate([p.elevation_m for p in pieces]),
        np.concatenate([p.distance_m for p in pieces]),
    )


def _distance_source(file: str, points: Piece, requested: DistanceSource) -> Literal["file", "geodesic"]:
    """Decide where the distances come from; check that those points have what it needs."""
    has_distance = np.isfinite(points.distance_m)
    if requested == "auto":
        return "file" if bool(np.all(has_distance)) else "geodesic"
    if requested == "file":
        if not np.all(has_distance):
            missing = int(np.count_nonzero(~has_distance))
            raise InputError(
                file, f"{missing} of {points.size} points have no distance of their own; use distance_source='geodesic'"
            )
        return "file"
    if requested == "geodesic":
        return "geodesic"
    raise InputError("distance_source", f'must be "auto", "file" or "geodesic", got {requested!r}')


def _distances(file: str, points: Piece, source: Literal["file", "geodesic"]) -> FloatArray:
    """Distance of every point from the first [m]; NaN for points without a position (geodesic)."""
    if source == "file":
        distance = points.distance_m
        steps = np.diff(distance)
        if np.any(steps < 0.0):
            i = int(np.argmax(steps < 0.0)) + 1
            raise InputError(
                file,
                f"point {i + 1} ({points.label}): distance {distance[i]:.2f} m after {distance[i - 1]:.2f} m; "
                "the file's distances must not decrease (or use distance_source='geodesic')",
            )
        return distance
    where = np.flatnonzero(points.positioned)
    if where.size < 2:
        raise InputError(
            file, f"has {where.size} points with a position (latitude and longitude); a course needs at least two"
        )
    length = geodesic_steps(points.latitude_deg[where], points.longitude_deg[where])[0]
    distance = np.full(points.size, np.nan)
    distance[where] = np.concatenate(([0.0], np.cumsum(length)))
    return distance


def _keep(distance_m: FloatArray) -> NDArray[np.bool_]:
    """Points with a distance further along than the point before (the first of a run of equal distances)."""
    finite = np.isfinite(distance_m)
    keep = np.zeros(distance_m.shape, dtype=bool)
    where = np.flatnonzero(finite)
    keep[where] = np.concatenate(([True], np.diff(distance_m[where]) > 0.0))
    return keep
