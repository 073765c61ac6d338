"""The many ``record`` messages of a FIT course, packed at once into the file Garmin's SDK writes.

Garmin's FIT SDK (``garmin-fit-sdk``) encodes a message in about 0.1 ms of pure
Python, building and comparing its definition each time: a FIT course of a 40 km
plan at 10 m (4,000 records) takes most of a second. Its records all share one
definition, so after the first one each record is a header byte and its values:
:func:`splice_records` lets the SDK write the file with the first two records,
checks that the second one's bytes are the ones :func:`pack_record` makes, and
puts the rest in after them, with the header's data size and both checksums
made anew (:func:`~optivelo.io.fit_records.fit_crc`). Where the check fails (or
a value is not a finite number), the SDK writes every record, as before.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from optivelo.io.fit_records import fit_crc

__all__ = ["RECORD_FIELDS", "pack_record", "splice_records"]

RECORD_FIELDS: dict[str, tuple[str, float, float]] = {
    "timestamp": ("I", 1.0, 0.0),
    "position_lat": ("i", 1.0, 0.0),
    "position_long": ("i", 1.0, 0.0),
    "altitude": ("H", 5.0, 500.0),
    "distance": ("I", 100.0, 0.0),
    "speed": ("H", 1000.0, 0.0),
    "power": ("H", 1.0, 0.0),
}
"""The ``record`` fields a course's records may hold: struct format, scale and offset (the FIT profile's)."""

_HEADER_SIZE = 14
"""The SDK's file header [bytes], with its own CRC."""


def pack_record(record: Mapping[str, Any]) -> bytes | None:
    """The values of a record's data message as the SDK writes them; ``None`` if it would not write them so.

    The fields in the record's order, each value scaled as the SDK does --
    ``round((value + offset) * scale)`` where the field has a scale or an offset,
    the value itself otherwise -- and cut to its type's width. A field not in
    :data:`RECORD_FIELDS`, or a value that is not a finite number, gives ``None``.
    """
    layout = ["<"]
    values = []
    for name, value in record.items():
        if name == "mesg_num":
            continue
        kind = RECORD_FIELDS.get(name)
        if kind is None or isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            return None
        code, scale, offset = kind
        number = round((value + offset) * scale) if (scale, offset) != (1.0, 0.0) else value
        if not isinstance(number, int):
            return None
        bits = 8 * struct.calcsize(code)
        number &= (1 << bits) - 1
        if code.islower() and number >= 1 << (bits - 1):
            number -= 1 << bits
        layout.append(code)
        values.append(number)
    return struct.pack("".join(layout), *values)


def splice_records(
    encode: Callable[[Sequence[Mapping[str, Any]]], bytes], records: Sequence[Mapping[str, Any]]
) -> bytes:
    """The FIT file ``encode(records)`` would write, with the SDK encoding only the first two records.

    Parameters
    ----------
    encode : callable
        Writes the whole file with the records given (the SDK's encoder).
    records : sequence of dict
        The ``record`` messages, all with the same fields, in order.

    Returns
    -------
    bytes
        The same bytes as ``encode(records)``.
    """
    packed = [values for values in map(pack_record, records) if values is not None] if len(records) > 2 else []
    if len(packed) < max(3, len(records)):
        return encode(records)
    one, two = encode(records[:1]), encode(records[:2])
    size = len(two) - len(one)
    for local in range(16):
        header = bytes((local,))
        at = two.find(header + packed[0] + header + packed[1], _HEADER_SIZE)
        if at < 0 or size != 1 + len(packed[1]):
            continue
        cut = at + 1 + len(packed[0])
        if two[_HEADER_SIZE:cut] == one[_HEADER_SIZE:cut] and two[cut + size : -2] == one[cut:-2]:
            rest = b"".join(header + values for values in packed[1:])
            return _finish(one[:cut] + rest + one[cut:-2])
    return encode(records)


def _finish(body: bytes) -> bytes:
    """A FIT file from its header and messages: the data size, the header's CRC and the file's CRC written anew."""
    header = bytearray(body[:_HEADER_SIZE])
    struct.pack_into("<I", header, 4, len(body) - _HEADER_SIZE)
    struct.pack_into("<H", header, 12, fit_crc(bytes(header[:12])))
    content = bytes(header) + body[_HEADER_SIZE:]
    return content + struct.pack("<H", fit_crc(content))
