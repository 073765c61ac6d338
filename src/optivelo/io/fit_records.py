"""The ``record`` messages of an ordinary FIT file, decoded fast: only the fields a course needs.

fitdecode (:mod:`optivelo.io.fit`) decodes every field of every message in pure
Python, about 0.2 ms a message; a course needs four fields of one message. This
reader walks the messages by their definitions and unpacks, for each ``record``
(global message 20), only ``position_lat`` (0), ``position_long`` (1),
``altitude`` (2), ``distance`` (5) and ``enhanced_altitude`` (78), then converts
them with numpy exactly as fitdecode and :func:`optivelo.io.fit.read_fit_pieces`
do: the FIT profile's scale and offset, the base type's invalid value as NaN,
and ``enhanced_altitude`` first -- where a record defines ``altitude`` before
``enhanced_altitude``, fitdecode's ``enhanced_altitude`` is the component
expanded from ``altitude`` (its low 16 bits).

It reads *ordinary* files only and declines (returns ``None``) everything else,
which fitdecode then reads with its notes and refusals: a checksum (CRC) that
fails, a header other than FIT's 12 or 14 bytes, a file cut short or with bytes
after its end, compressed timestamps, more than one session (a multisport file),
``hr`` messages, undefined local messages, field sizes that are no multiple of
their type, ``record`` fields of unusual types, and developer data fitdecode would
warn about (a field of an undeclared application, an index missing...) or would
read in place of a record's own field (a developer field named ``distance``...).
Developer fields otherwise are skipped, as the fields not read. The checksum
is the FIT SDK's CRC-16 (polynomial 0x8005, reflected, initial 0), computed with
numpy by blocks (:func:`fit_crc`). The records' fields are gathered with numpy
from the records' offsets, a definition at a time.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray

__all__ = ["fit_crc", "ordinary_records"]

RECORD = 20
"""The global number of the ``record`` message."""

DECLINED_MESSAGES = frozenset({132})
"""Messages that send a file to fitdecode: ``hr`` (its timestamps need the messages before it)."""

DEVELOPER_DATA_ID, FIELD_DESCRIPTION = 207, 206
"""The messages that declare developer data: an application's index, then each of its fields."""

SESSION = 18
"""The global number of the ``session`` message."""

LATITUDE, LONGITUDE, ALTITUDE, DISTANCE, ENHANCED_ALTITUDE = 0, 1, 2, 5, 78
"""The ``record`` fields read [FIT profile numbers]."""

READ_FIELDS = frozenset({LATITUDE, LONGITUDE, ALTITUDE, DISTANCE, ENHANCED_ALTITUDE})
"""The ``record`` fields read."""

READ_FIELD_NAMES = frozenset({"position_lat", "position_long", "altitude", "distance", "enhanced_altitude"})
"""Their names, which no developer field may have here."""

EXPANDED_INTO_READ_FIELDS = frozenset({8})
"""``record`` fields whose components expand into a field read here other than ``enhanced_altitude``
(``compressed_speed_distance`` -> ``distance``): a record defining one goes to fitdecode."""

SEMICIRCLE_DEG = 180.0 / 2**31
"""One semicircle, FIT's unit of latitude and longitude [deg]."""

_INTEGER_TYPES: dict[int, tuple[str, int]] = {
    0x00: ("u1", 0xFF),  # enum
    0x01: ("i1", 0x7F),  # sint8
    0x02: ("u1", 0xFF),  # uint8
    0x83: ("i2", 0x7FFF),  # sint16
    0x84: ("u2", 0xFFFF),  # uint16
    0x85: ("i4", 0x7FFFFFFF),  # sint32
    0x86: ("u4", 0xFFFFFFFF),  # uint32
    0x0A: ("u1", 0),  # uint8z
    0x8B: ("u2", 0),  # uint16z
    0x8C: ("u4", 0),  # uint32z
}
"""The base types a field read here may have: numpy type and invalid value (as fitdecode's ``BASE_TYPES``)."""

_BASE_TYPES = frozenset(
    {0x00, 0x01, 0x02, 0x83, 0x84, 0x85, 0x86, 0x07, 0x88, 0x89, 0x0A, 0x8B, 0x8C, 0x0D, 0x8E, 0x8F, 0x90}
)
"""The base types fitdecode knows (a developer field of another type makes it fail)."""

_TYPE_SIZES = {0x83: 2, 0x84: 2, 0x8B: 2, 0x85: 4, 0x86: 4, 0x88: 4, 0x8C: 4, 0x89: 8, 0x8E: 8, 0x8F: 8, 0x90: 8}
"""Sizes [bytes] of the base types longer than a byte; any other type is one byte long (fitdecode's byte)."""

_CRC_BLOCK_WORDS = 256
"""Length of a block of :func:`fit_crc` [16-bit words]."""


class _DeclinedError(Exception):
    """The file is not ordinary: fitdecode reads it."""


@dataclass(frozen=True)
class _Definition:
    """A definition message: its global message, the length of its data messages, which reader reads them."""

    global_number: int
    size: int
    reader: int | None
    layout: dict[int, tuple[int, int, int]]


@dataclass
class _Developer:
    """The developer data declared so far: the applications' indices, and the base type of each of their fields."""

    indices: set[int]
    fields: dict[tuple[int, int], int]


@dataclass(frozen=True)
class _Field:
    """Where a field read lies in a record and how to take it: offset after the header [bytes], type, invalid value."""

    offset: int
    dtype: str
    invalid: int


@dataclass(frozen=True)
class _RecordReader:
    """The fields read of a ``record`` definition (the first of each number), and which altitude fitdecode takes."""

    fields: dict[int, _Field]
    enhanced_first: bool


def ordinary_records(content: bytes) -> FloatArray | None:
    """Latitude [deg], longitude [deg], elevation [m] and distance [m] of each record of an ordinary FIT file.

    Parameters
    ----------
    content : bytes
        The whole file.

    Returns
    -------
    ndarray or None
        Shape (records, 4), NaN where a value is missing or invalid, the same
        values as fitdecode's; ``None`` when the file is not ordinary (see the
        module's description), and fitdecode must read it.
    """
    try:
        start, end = _body(content)
        readers, offsets, runs = _walk(content, start, end)
    except (_DeclinedError, IndexError):
        return None
    data = np.frombuffer(content, dtype=np.uint8)
    rows = np.empty((sum(len(o) for o in offsets), 4))
    which = np.repeat([reader for reader, _ in runs], [length for _, length in runs])
    for index, reader in enumerate(readers):
        if offsets[index]:
            rows[which == index] = _values(reader, data, np.asarray(offsets[index], dtype=np.intp) + 1)
    return rows


def _body(content: bytes) -> tuple[int, int]:
    """Where the messages start and end, after checking the header, the size and both checksums."""
    if len(content) < 14 or content[8:12] != b".FIT" or content[0] not in (12, 14):
        raise _DeclinedError
    header = content[0]
    end = header + int.from_bytes(content[4:8], "little")
    if end + 2 != len(content):
        raise _DeclinedError
    header_crc = int.from_bytes(content[12:14], "little") if header == 14 else 0
    if header_crc and fit_crc(content[:12]) != header_crc:
        raise _DeclinedError
    if fit_crc(content) != 0:  # the CRC over the data and its own checksum is 0
        raise _DeclinedError
    return header, end


def _walk(
    content: bytes, position: int, end: int
) -> tuple[list[_RecordReader], list[list[int]], list[tuple[int, int]]]:
    """Walk the messages: the record readers, the offsets of each one's records, and runs of (reader, records)."""
    definitions: dict[int, _Definition] = {}
    developer = _Developer(set(), {})
    readers: list[_RecordReader] = []
    offsets: list[list[int]] = []
    runs: list[tuple[int, int]] = []
    current, length, sessions = -1, 0, 0
    while position < end:
        header = content[position]
        if header & 0x80:  # a compressed timestamp
            raise _DeclinedError
        if header & 0x40:
            position = _define(content, position, definitions, readers, developer)
            offsets.extend([] for _ in range(len(readers) - len(offsets)))
            continue
        definition = definitions.get(header & 0x0F)
        if definition is None or header & 0x20:
            raise _DeclinedError
        if definition.reader is not None:
            offsets[definition.reader].append(position)
            if definition.reader != current:
                runs.append((current, length))
                current, length = definition.reader, 0
            length += 1
        elif definition.global_number == SESSION:
            sessions += 1
            if sessions > 1:  # a multisport file, maybe: fitdecode reads its sessions
                raise _DeclinedError
        elif definition.global_number in (DEVELOPER_DATA_ID, FIELD_DESCRIPTION):
            _declare(content[position + 1 : position + 1 + definition.size], definition, developer)
        elif definition.global_number in DECLINED_MESSAGES:
            raise _DeclinedError
        position += 1 + definition.size
    if position != end:
        raise _DeclinedError
    runs.append((current, length))
    return readers, offsets, runs[1:]


def _define(
    content: bytes,
    position: int,
    definitions: dict[int, _Definition],
    readers: list[_RecordReader],
    developer: _Developer,
) -> int:
    """Read the definition message at ``position``; return where the next message starts."""
    big_endian = bool(content[position + 2])
    global_number = int.from_bytes(content[position + 3 : position + 5], "big" if big_endian else "little")
    count = content[position + 5]
    after = position + 6 + 3 * count
    if after > len(content):
        raise _DeclinedError  # cut in the middle
    fields = [(content[at], content[at + 1], content[at + 2]) for at in range(position + 6, after, 3)]
    if any(size == 0 or size % _TYPE_SIZES.get(base_type, 1) for _, size, base_type in fields):
        raise _DeclinedError  # fitdecode warns, or fails
    size = sum(f[1] for f in fields)
    if content[position] & 0x20:  # developer fields follow
        extra = content[after]
        ends = after + 1 + 3 * extra
        for at in range(after + 1, ends, 3):
            number, field_size, index = content[at], content[at + 1], content[at + 2]
            base_type = developer.fields.get((index, number))
            if base_type is None or field_size == 0 or field_size % _TYPE_SIZES.get(base_type, 1):
                raise _DeclinedError  # undeclared (fitdecode warns) or of a size its type cannot fill
            size += field_size
        after = ends
    reader = None
    if global_number == RECORD:
        readers.append(_record_reader(">" if big_endian else "<", fields))
        reader = len(readers) - 1
    layout: dict[int, tuple[int, int, int]] = {}
    if global_number in (DEVELOPER_DATA_ID, FIELD_DESCRIPTION):
        offset = 0
        for number, field_size, base_type in fields:
            layout.setdefault(number, (offset, field_size, base_type))
            offset += field_size
    definitions[content[position] & 0x0F] = _Definition(global_number, size, reader, layout)
    return after


def _declare(values: bytes, definition: _Definition, developer: _Developer) -> None:
    """Take a ``developer_data_id`` or ``field_description`` message into the developer data, as fitdecode does.

    Anything fitdecode would warn about or fail on -- an index missing or
    invalid, a field of an undeclared application, an unknown base type, a field
    named as one of those read here (fitdecode would take it where the record
    lacks its own) -- declines the file.
    """

    def byte(number: int) -> int:
        offset, size, base_type = definition.layout.get(number, (0, 0, 0))
        if size != 1 or base_type != 0x02 or values[offset] == 0xFF:  # absent, not a uint8, or invalid
            raise _DeclinedError
        return values[offset]

    if definition.global_number == DEVELOPER_DATA_ID:
        index = byte(3)
        developer.indices.add(index)
        developer.fields = {key: kind for key, kind in developer.fields.items() if key[0] != index}  # declared anew
        return
    index, number = byte(0), byte(1)
    base_type = byte(2) if 2 in definition.layout and values[definition.layout[2][0]] != 0xFF else 0x0D
    if index not in developer.indices or base_type not in _BASE_TYPES:
        raise _DeclinedError
    if 3 in definition.layout:
        offset, size, kind = definition.layout[3]
        if kind != 0x07:
            raise _DeclinedError
        name = values[offset : offset + size].split(b"\0", 1)[0].decode("utf-8", errors="replace")
        if name in READ_FIELD_NAMES:
            raise _DeclinedError
    developer.fields[(index, number)] = base_type


def _record_reader(endian: str, fields: list[tuple[int, int, int]]) -> _RecordReader:
    """Where the fields read of a record definition lie: the first of each number; the others are skipped."""
    read: dict[int, _Field] = {}
    offset = 0
    for number, size, base_type in fields:
        if number in EXPANDED_INTO_READ_FIELDS:
            raise _DeclinedError
        if number in READ_FIELDS and number not in read:
            kind = _INTEGER_TYPES.get(base_type)
            if kind is None or size != int(kind[0][1]):
                raise _DeclinedError  # an array, a float, a string: fitdecode's values are no numbers here
            read[number] = _Field(offset, endian + kind[0], kind[1])
        offset += size
    numbers = list(read)
    enhanced_first = ENHANCED_ALTITUDE in read and (
        ALTITUDE not in read or numbers.index(ENHANCED_ALTITUDE) < numbers.index(ALTITUDE)
    )
    return _RecordReader(read, enhanced_first)


def _values(reader: _RecordReader, data: NDArray[np.uint8], starts: NDArray[np.intp]) -> FloatArray:
    """Latitude [deg], longitude [deg], elevation [m] and distance [m] of the records starting at ``starts``."""

    def column(number: int, scale: float = 1.0, offset: float = 0.0, mask: int | None = None) -> FloatArray:
        field = reader.fields.get(number)
        if field is None:
            return np.full(starts.size, np.nan)
        size = np.dtype(field.dtype).itemsize
        values = data[starts[:, None] + (field.offset + np.arange(size))].view(field.dtype)[:, 0].astype(np.int64)
        given = values != field.invalid
        if mask is not None:
            values = values & mask
        out = values.astype(float)
        if scale != 1.0:
            out = out / scale
        if offset:
            out = out - offset
        return np.where(given, out, np.nan)

    altitude = column(ALTITUDE, 5.0, 500.0)
    if reader.enhanced_first:  # fitdecode's enhanced_altitude is the record's own, else its altitude
        enhanced = column(ENHANCED_ALTITUDE, 5.0, 500.0)
        elevation = np.where(np.isnan(enhanced), altitude, enhanced)
    else:  # the component expanded from altitude (its low 16 bits), or none
        elevation = column(ALTITUDE, 5.0, 500.0, mask=0xFFFF)
    return np.column_stack(
        (column(LATITUDE) * SEMICIRCLE_DEG, column(LONGITUDE) * SEMICIRCLE_DEG, elevation, column(DISTANCE, 100.0))
    )


def fit_crc(data: bytes) -> int:
    """The FIT SDK's CRC-16 of ``data`` (polynomial 0x8005 reflected, initial value 0).

    The CRC is linear over GF(2) and starts at 0, so zeros in front change
    nothing: the data, padded in front to a power of two of blocks, is fed to the
    blocks' CRCs side by side (a numpy step per 16-bit word of a block), then
    pairs of neighbours are joined -- the left one's CRC carried across the right
    one's length of zeros (a linear map, kept as the images of the 16 bits) --
    until one is left. The CRC of a file followed by its own checksum is 0.

    Parameters
    ----------
    data : bytes
        Any bytes.

    Returns
    -------
    int
        The CRC, 0 to 65535.
    """
    words = min(_CRC_BLOCK_WORDS, max(1, -(-len(data) // 2)))
    blocks = 1 << max(0, -(-len(data) // (2 * words)) - 1).bit_length()
    padded = np.zeros(2 * blocks * words, dtype=np.uint8)
    padded[padded.size - len(data) :] = np.frombuffer(data, dtype=np.uint8)
    table = _crc_word_table()
    crc = np.zeros(blocks, dtype=np.uint32)
    for column in padded.view("<u2").astype(np.uint32).reshape(blocks, words).T:
        crc = table[crc ^ column]
    carry = np.uint32(1) << np.arange(16, dtype=np.uint32)  # images of the 16 bits across one word of zeros
    carry = table[carry]
    for _ in range(words.bit_length() - 1):  # across a block of zeros: `words` is a power of two, or the one block
        carry = _carry(carry, carry)
    while crc.size > 1:
        crc = _carry(crc[0::2], carry) ^ crc[1::2]
        carry = _carry(carry, carry)
    return int(crc[0])


def _carry(crc: NDArray[np.uint32], images: NDArray[np.uint32]) -> NDArray[np.uint32]:
    """CRCs carried across a run of zeros, given the images of the 16 bits across it (the map is linear)."""
    out = np.zeros_like(crc)
    for bit in range(16):
        out ^= ((crc >> bit) & 1) * images[bit]
    return out


@cache
def _crc_word_table() -> NDArray[np.uint32]:
    """The CRC register after a 16-bit word, by the register xor the word (low byte first)."""
    byte = np.arange(256, dtype=np.uint32)
    for _ in range(8):
        byte = np.where(byte & 1, (byte >> 1) ^ 0xA001, byte >> 1).astype(np.uint32)
    word = np.arange(65536, dtype=np.uint32)
    low = byte[word & 0xFF]
    return (low >> 8) ^ byte[((word >> 8) ^ low) & 0xFF]
