"""GPX files (GPS Exchange Format 1.0 and 1.1), read with gpxpy.

Every segment of every track is a piece (see :mod:`optivelo.io.track`); a file
without track points gives its routes' points instead (route planners export
either). Waypoints are not part of the course.

The text is UTF-8 (with or without a byte-order mark) or UTF-16 (with a mark, or
without one when the file starts with ``<``, as every XML file does); other bytes
that are not UTF-8 are replaced. Any failure of gpxpy becomes an
:class:`~optivelo.errors.InputError` naming the file.
"""

from __future__ import annotations

import codecs
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from optivelo.errors import InputError
from optivelo.io.track import Piece, label, read_bytes

if TYPE_CHECKING:
    from gpxpy.gpx import GPXRoutePoint, GPXTrackPoint

__all__ = ["decode_xml", "read_gpx_pieces"]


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

    text = decode_xml(read_bytes(path))
    try:
        gpx = gpxpy.parse(text)
    except gpxpy.gpx.GPXXMLSyntaxException as error:
        raise InputError(str(path), f"is not well-formed XML (truncated, or not a GPX file): {error}") from None
    except gpxpy.gpx.GPXException as error:
        raise InputError(str(path), f"is not a valid GPX file: {error}") from None
    except (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError, RecursionError) as error:
        raise InputError(str(path), f"is not a valid GPX file ({type(error).__name__}: {error})") from None
    except MemoryError:
        raise InputError(str(path), "is too large to read into memory") from None
    pieces = [
        _piece(f"{label('track', t, track.name)}, segment {s}", segment.points)
        for t, track in enumerate(gpx.tracks, start=1)
        for s, segment in enumerate(track.segments, start=1)
    ]
    if not any(piece.size for piece in pieces) and gpx.routes:
        pieces = [_piece(label("route", r, route.name), route.points) for r, route in enumerate(gpx.routes, start=1)]
    return pieces


def decode_xml(content: bytes) -> str:
    """The text of an XML file: UTF-8 or UTF-16, told by its byte-order mark or by a zero byte in its first character.

    Examples
    --------
    >>> decode_xml("<gpx/>".encode("utf-16-le"))
    '<gpx/>'
    """
    if content.startswith(codecs.BOM_UTF8):
        return content.decode("utf-8-sig", errors="replace")
    if content.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return content.decode("utf-16", errors="replace")
    if len(content) >= 2 and (content[0] == 0) != (content[1] == 0):  # "<" or a space, one byte of two zero
        return content.decode("utf-16-be" if content[0] == 0 else "utf-16-le", errors="replace")
    return content.decode("utf-8", errors="replace")


def _piece(name: str, points: Sequence[GPXTrackPoint | GPXRoutePoint]) -> Piece:
    """A piece from gpxpy's points (which have no distances of their own)."""
    return Piece.from_rows(
        name, [(p.latitude, p.longitude, math.nan if p.elevation is None else p.elevation, math.nan) for p in points]
    )
