"""FIT files (Garmin's Flexible and Interoperable data Transfer), read with fitdecode.

The ``record`` messages of an activity are one piece (see
:mod:`optivelo.io.track`): ``position_lat`` and ``position_long`` (semicircles,
``2^31`` to 180 degrees), ``enhanced_altitude`` or ``altitude``, and the device's
own ``distance`` (from a wheel sensor or its GPS), each optional per record.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

from optivelo.errors import InputError
from optivelo.io.track import Piece, read_bytes

if TYPE_CHECKING:
    from fitdecode import FitDataMessage

__all__ = ["SEMICIRCLE_DEG", "read_fit_pieces"]

SEMICIRCLE_DEG = 180.0 / 2**31
"""One semicircle, FIT's unit of latitude and longitude [deg]."""


def read_fit_pieces(path: Path) -> list[Piece]:
    """Read the records of a FIT file as one piece.

    Parameters
    ----------
    path : Path
        The FIT file.

    Raises
    ------
    InputError
        Naming the file: missing, truncated, not a FIT file, or failing its checksum.
    """
    import fitdecode

    rows = []
    try:
        with fitdecode.FitReader(io.BytesIO(read_bytes(path))) as reader:
            for frame in reader:
                if isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record":
                    rows.append(_row(frame))
    except fitdecode.FitError as error:
        raise InputError(str(path), f"is not a readable FIT file (truncated or corrupt?): {error}") from None
    return [Piece.from_rows("records", rows)]


def _row(record: FitDataMessage) -> tuple[float, float, float, float]:
    """Latitude [deg], longitude [deg], elevation [m] and distance [m] of a record; NaN where missing."""
    value = record.get_value
    latitude = value("position_lat", fallback=None)
    longitude = value("position_long", fallback=None)
    altitude = value("enhanced_altitude", fallback=None)
    if altitude is None:
        altitude = value("altitude", fallback=None)
    distance = value("distance", fallback=None)
    return (
        math.nan if latitude is None else latitude * SEMICIRCLE_DEG,
        math.nan if longitude is None else longitude * SEMICIRCLE_DEG,
        math.nan if altitude is None else float(altitude),
        math.nan if distance is None else float(distance),
    )
