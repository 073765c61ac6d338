"""GPX files (GPS Exchange Format 1.0 and 1.1), read with gpxpy.

Every segment of every track is a piece (see :mod:`optivelo.io.track`); a file
without track points gives its routes' points instead (route planners export
either). Waypoints are not part of the course.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from optivelo.errors import InputError
from optivelo.io.track import Piece, label, read_bytes

if TYPE_CHECKING:
    from gpxpy.gpx import GPXRoutePoint, GPXTrackPoint

__all__ = ["read_gpx_pieces"]


def read_gpx_pieces(path: Path) -> list[Piece]:
    """Read the pieces of a GPX file: its track segments, or its routes when it has no track points.

    Parameters
    ----------
    path : Path
        The GPX file.

    Raises
    ------
    InputError
        Naming the file: missing, not XML (truncated), not valid GPX.
    """
    import gpxpy
    import gpxpy.gpx

    text = read_bytes(path).decode("utf-8", errors="replace")
    try:
        gpx = gpxpy.parse(text)
    except gpxpy.gpx.GPXXMLSyntaxException as error:
        raise InputError(str(path), f"is not well-formed XML (truncated, or not a GPX file): {error}") from None
    except gpxpy.gpx.GPXException as error:
        raise InputError(str(path), f"is not a valid GPX file: {error}") from None
    pieces = [
        _piece(f"{label('track', t, track.name)}, segment {s}", segment.points)
        for t, track in enumerate(gpx.tracks, start=1)
        for s, segment in enumerate(track.segments, start=1)
    ]
    if not any(piece.size for piece in pieces) and gpx.routes:
        pieces = [_piece(label("route", r, route.name), route.points) for r, route in enumerate(gpx.routes, start=1)]
    return pieces


def _piece(name: str, points: Sequence[GPXTrackPoint | GPXRoutePoint]) -> Piece:
    """A piece from gpxpy's points (which have no distances of their own)."""
    return Piece.from_rows(
        name, [(p.latitude, p.longitude, math.nan if p.elevation is None else p.elevation, math.nan) for p in points]
    )
