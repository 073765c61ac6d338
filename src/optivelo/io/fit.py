"""FIT files (Garmin's Flexible and Interoperable data Transfer), read with fitdecode.

The ``record`` messages of an activity are one piece (see
:mod:`optivelo.io.track`): ``position_lat`` and ``position_long`` (semicircles,
``2^31`` to 180 degrees), ``enhanced_altitude`` or ``altitude``, and the device's
own ``distance`` (from a wheel sensor or its GPS), each optional per record.

Damaged and unusual files:

* a file cut short (the battery died in the middle of a record) is read up to the
  break, with a note saying at which byte and after which record;
* a file failing its checksum (CRC) is refused, unless ``ignore_crc``: then it is
  read as far as it can be, with a note;
* a multisport file (a triathlon: several ``session`` messages of different
  sports) gives the records of its cycling sessions, with a note listing the
  sessions; without a cycling session it is refused, naming the sessions it holds.

Any failure of fitdecode (its own ``FitError``, and the ``TypeError``,
``AssertionError`` or ``struct.error`` it lets out on corrupt bytes) becomes an
:class:`~optivelo.errors.InputError` naming the file and the byte.
"""

from __future__ import annotations

import io
import math
import warnings
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

from optivelo.errors import BudgetExceededError, InputError
from optivelo.io.track import Piece, read_bytes

if TYPE_CHECKING:
    from fitdecode import FitDataMessage

__all__ = ["CYCLING_SPORTS", "IGNORE_CRC_HINT", "SEMICIRCLE_DEG", "read_fit_pieces"]

SEMICIRCLE_DEG = 180.0 / 2**31
"""One semicircle, FIT's unit of latitude and longitude [deg]."""

CYCLING_SPORTS = ("cycling", "e_biking")
"""The FIT sports whose sessions are rides."""

IGNORE_CRC_HINT = "ignore_crc=True (optivelo plan --ignore-crc)"
"""How a reader's message says to read a FIT file failing its checksum anyway (the web page says its own)."""

Row = tuple[float, float, float, float]


@dataclass(frozen=True)
class _Session:
    """A ``session`` message: the sport and the times it covers."""

    sport: str
    start: datetime | None
    end: datetime | None

    def holds(self, moment: datetime | None) -> bool:
        """Whether a record at ``moment`` belongs to this session."""
        if moment is None or self.start is None or self.end is None:
            return False
        return self.start <= moment <= self.end


@dataclass
class _Content:
    """What a FIT file holds for a course: its records, sessions, and what went wrong reading it."""

    rows: list[Row] = field(default_factory=list)
    times: list[Any] = field(default_factory=list)
    """The records' timestamps as read (FIT seconds; see :func:`_moment`), converted where needed."""
    sessions: list[_Session] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def read_fit_pieces(path: Path, ignore_crc: bool = False) -> list[Piece]:
    """Read the records of a FIT file as pieces: one, or one per cycling session of a multisport file.

    Parameters
    ----------
    path : Path
        The FIT file.
    ignore_crc : bool
        Read a file failing its checksum anyway, as far as it can be read (with a note).

    Raises
    ------
    InputError
        Naming the file: missing, not a FIT file, corrupt (where), failing its
        checksum, without records, or a multisport file without a cycling session.
    """
    content = _read(path, ignore_crc)
    if not content.rows:
        why = f" ({content.notes[-1]})" if content.notes else ""
        raise InputError(str(path), f"holds no records (an activity's points); it is not a recorded ride{why}")
    notes = tuple(content.notes)
    sports = {session.sport for session in content.sessions}
    if len(content.sessions) < 2 or len(sports) < 2:
        return [Piece.from_rows("records", content.rows, notes)]
    return _cycling_pieces(path, content, notes)


def _read(path: Path, ignore_crc: bool) -> _Content:
    """Read the records and sessions, up to a break or (with ``ignore_crc``) a corruption.

    fitdecode reads without checking the checksums itself (its CRC, computed in
    Python a nibble at a time, took a third of the reading): :func:`_frames`
    checks each FIT file's header and footer where fitdecode's ``CrcCheck.RAISE``
    would, by :func:`_crc`.
    """
    import fitdecode

    data = read_bytes(path)
    content = _Content()
    stream = io.BytesIO(data)
    size = len(data)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # no data processor: it visits every field of every message, and the only
            # conversion needed, of the timestamps, is done on the few fields kept (_moment)
            with fitdecode.FitReader(stream, check_crc=fitdecode.CrcCheck.DISABLED, processor=None) as reader:
                _frames(reader, stream, data, content, check=not ignore_crc)
    except _ChecksumError as error:
        raise InputError(
            str(path),
            f"fails its checksum (CRC), it is corrupt: {error}; to read it anyway use {IGNORE_CRC_HINT}",
        ) from None
    except fitdecode.FitEOFError:
        content.notes.append(_break_note("the file is cut short", stream.tell(), size, content))
    except (fitdecode.FitError, TypeError, AssertionError, ValueError, KeyError, IndexError, OverflowError) as error:
        where = f"is corrupt near byte {stream.tell()} of {size} ({type(error).__name__}: {error})"
        if not (ignore_crc and content.rows):
            hint = "" if ignore_crc else f"; to read the records before it, use {IGNORE_CRC_HINT}"
            raise InputError(str(path), f"is not a readable FIT file: it {where}{hint}") from None
        content.notes.append(_break_note(f"the file {where}", stream.tell(), size, content))
    except BudgetExceededError:  # the budget's timer fired while reading: the file is not at fault
        raise
    except Exception as error:  # struct.error, MemoryError...: the file is not what fitdecode expects
        what = f"{type(error).__name__}: {error}"
        raise InputError(str(path), f"is not a readable FIT file (corrupt near byte {stream.tell()}): {what}") from None
    if ignore_crc:
        content.notes.append("read without checking its checksum (--ignore-crc): the file may be corrupt")
    content.notes.extend(f"fitdecode: {text}" for text in sorted({str(w.message) for w in caught})[:3])
    return content


class _ChecksumError(Exception):
    """A FIT file's header or footer fails its CRC."""


def _frames(reader: Any, stream: io.BytesIO, data: bytes, content: _Content, check: bool) -> None:
    """Keep the records and sessions of fitdecode's frames; with ``check``, check each FIT file's checksums.

    A FIT file (several may be chained) is a header (with a CRC of its first 12
    bytes, or 0 when not computed: fitdecode checks it even when told not to
    check, ``crc_matched``), its records, and a footer: the CRC of the header and
    the records. Each is checked as its frame arrives, as fitdecode's
    ``CrcCheck.RAISE`` does.

    Raises
    ------
    _ChecksumError
        At the first header or footer that fails its CRC.
    """
    import fitdecode

    data_message, header, footer = fitdecode.FitDataMessage, fitdecode.FitHeader, fitdecode.FitCRC
    start = 0
    for frame in reader:
        if isinstance(frame, data_message):
            _take(frame, content)
        elif check and isinstance(frame, header):
            start = stream.tell() - frame.header_size
            if frame.crc_matched is False:
                raise _ChecksumError(f"mismatching CRC in FIT header (header offset: {start})")
        elif check and isinstance(frame, footer):
            end = stream.tell() - 2
            computed = _crc(data, start, end)
            if computed != frame.crc:
                raise _ChecksumError(
                    f"mismatching CRC in FIT footer (footer offset: {end}; read crc: {frame.crc}; "
                    f"expected crc: {computed})"
                )


def _crc_table() -> tuple[int, ...]:
    """The byte table of FIT's CRC-16 (the reflected polynomial ``0xA001``, CRC-16/ARC)."""
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc_table()


def _crc(data: bytes, start: int, end: int) -> int:
    """FIT's CRC-16 of ``data[start:end]``, from 0, a byte at a time."""
    crc = 0
    table = _CRC_TABLE
    for byte in memoryview(data)[start:end]:
        crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]
    return crc


def _take(frame: FitDataMessage, content: _Content) -> None:
    """Keep a data message's record or session."""
    name = frame.name
    if name == "record":
        values = _values(frame, _RECORD_FIELDS)
        content.rows.append(_row(values))
        content.times.append(values.get("timestamp"))
    elif name == "session":
        values = _values(frame, _SESSION_FIELDS)
        start = _moment(values.get("start_time"))
        end = _moment(values.get("timestamp"))
        elapsed = values.get("total_elapsed_time")
        if start is not None and isinstance(elapsed, int | float) and math.isfinite(elapsed):
            end = max(end or start, start + timedelta(seconds=float(elapsed)))
        content.sessions.append(_Session(str(values.get("sport", "generic")), start, end))


_RECORD_FIELDS = frozenset({"timestamp", "position_lat", "position_long", "enhanced_altitude", "altitude", "distance"})
"""The fields of a ``record`` message read."""
_SESSION_FIELDS = frozenset({"timestamp", "start_time", "total_elapsed_time", "sport"})
"""The fields of a ``session`` message read."""


def _values(frame: FitDataMessage, names: frozenset[str]) -> dict[str, Any]:
    """The values of the named fields of a message, in one pass over its fields; the first of a name repeated."""
    values: dict[str, Any] = {}
    for field_data in frame.fields:
        name = field_data.name
        if name in names and name not in values:
            values[name] = field_data.value
    return values


def _moment(value: Any) -> datetime | None:
    """A FIT timestamp (seconds since the FIT epoch, as fitdecode's data processor converts it), or ``None``.

    ``None`` when absent, not a number, or below ``FIT_DATETIME_MIN`` (a time
    relative to the device's power-up, not a date).
    """
    from fitdecode.processors import FIT_DATETIME_MIN, FIT_UTC_REFERENCE

    if isinstance(value, bool) or not isinstance(value, int) or value < FIT_DATETIME_MIN:
        return None
    return datetime.fromtimestamp(FIT_UTC_REFERENCE + value, UTC)


def _break_note(what: str, offset: int, size: int, content: _Content) -> str:
    """Say where the reading stopped: the byte, and the last record read."""
    last = f"after record {len(content.rows)}"
    moment = next((t for t in map(_moment, reversed(content.times)) if t is not None), None)
    if moment is not None:
        last += f" of {moment:%Y-%m-%d %H:%M:%S}"
    distance = content.rows[-1][3] if content.rows else math.nan
    if math.isfinite(distance):
        last += f", at {distance / 1000.0:.3f} km"
    return f"{what} at byte {offset} of {size}: read up to the break, {last}"


def _cycling_pieces(path: Path, content: _Content, notes: tuple[str, ...]) -> list[Piece]:
    """The records of each cycling session of a multisport file, one piece each."""
    listing = ", ".join(f"session {i} {session.sport}" for i, session in enumerate(content.sessions, start=1))
    cycling = [(i, s) for i, s in enumerate(content.sessions, start=1) if s.sport in CYCLING_SPORTS]
    if not cycling:
        raise InputError(
            str(path), f"is a multisport file without a cycling session: it holds {listing}; give a ride's file"
        )
    moments = [_moment(value) for value in content.times]
    pieces = []
    for number, session in cycling:
        rows = [row for row, moment in zip(content.rows, moments, strict=True) if session.holds(moment)]
        pieces.append(Piece.from_rows(f"session {number} ({session.sport})", rows))
    if not any(piece.size for piece in pieces):
        raise InputError(str(path), f"is a multisport file ({listing}) whose cycling sessions hold no records")
    legs = ", ".join(piece.label for piece in pieces)
    note = f"a multisport file holding {listing}: the course is the cycling leg ({legs})"
    first = pieces[0]
    pieces[0] = Piece(
        first.label, first.latitude_deg, first.longitude_deg, first.elevation_m, first.distance_m, (*notes, note)
    )
    return pieces


def _row(values: dict[str, Any]) -> Row:
    """Latitude [deg], longitude [deg], elevation [m] and distance [m] of a record's values; NaN where missing."""
    latitude = _number(values.get("position_lat"))
    longitude = _number(values.get("position_long"))
    altitude = _number(values.get("enhanced_altitude"))
    if math.isnan(altitude):
        altitude = _number(values.get("altitude"))
    return (latitude * SEMICIRCLE_DEG, longitude * SEMICIRCLE_DEG, altitude, _number(values.get("distance")))


def _number(value: Any) -> float:
    """A field's value as a float; NaN when absent or not a number (a corrupt field)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return math.nan
    return float(value)
