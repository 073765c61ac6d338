"""TCX files (Garmin Training Center XML): activities and courses, read with the standard library.

Every ``Track`` element -- of an activity's laps, or of a course -- is a piece
(see :mod:`optivelo.io.track`); a ``Trackpoint`` gives ``Position``
(``LatitudeDegrees``, ``LongitudeDegrees``), ``AltitudeMeters`` and
``DistanceMeters``, each optional. Namespaces are not checked, so files from
any TCX writer are read alike.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from optivelo.errors import InputError
from optivelo.io.track import Piece, label, read_bytes

__all__ = ["read_tcx_pieces"]

_FIELDS = ("Position/{*}LatitudeDegrees", "Position/{*}LongitudeDegrees", "AltitudeMeters", "DistanceMeters")
"""Paths (below a ``Trackpoint``, namespaces left open) of latitude, longitude, elevation and distance."""


def read_tcx_pieces(path: Path) -> list[Piece]:
    """Read the pieces of a TCX file: one per ``Track`` element.

    Parameters
    ----------
    path : Path
        The TCX file.

    Raises
    ------
    InputError
        Naming the file: missing, not XML (truncated), or a number that is not one.
    """
    try:
        root = ElementTree.fromstring(read_bytes(path))
    except ElementTree.ParseError as error:
        raise InputError(str(path), f"is not well-formed XML (truncated, or not a TCX file): {error}") from None
    except (ValueError, RecursionError, MemoryError) as error:
        raise InputError(str(path), f"is not a readable TCX file ({type(error).__name__}: {error})") from None
    pieces = []
    for number, track in enumerate(root.iterfind(".//{*}Track"), start=1):
        rows = [
            tuple(_number(path, number, point, field) for field in _FIELDS)
            for point in track.iterfind(".//{*}Trackpoint")
        ]
        pieces.append(Piece.from_rows(label("track", number, None), rows))
    return pieces


def _number(path: Path, track: int, point: ElementTree.Element, field: str) -> float:
    """The number at ``field`` below a track point; NaN when absent."""
    element = point.find("{*}" + field)
    if element is None or element.text is None or not element.text.strip():
        return math.nan
    try:
        return float(element.text)
    except ValueError:
        name = field.rsplit("}", 1)[-1]
        raise InputError(str(path), f"track {track}: {name} {element.text.strip()!r} is not a number") from None
