"""The many ``record`` messages of a FIT course, packed at once into the file Garmin's SDK writes.

Garmin's FIT SDK (``garmin-fit-sdk``) encodes a message in about 0.1 ms of pure
Python, building and comparing its definition each time: a FIT course of a 40 km
plan at 10 m (4,000 records) takes most of a second. Its records all share one
definition, so after the first one each record is a header byte and its values:
:func:`splice_records` lets the SDK write the file with the first two records,
checks that their bytes are the ones :func:`pack_records` makes (with numpy), and
puts the rest in after them, with the header's data size and both checksums
made anew (:func:`~optivelo.io.fit_records.fit_crc`). Where the check fails (or
a value is not a finite number), the SDK writes every record, as before.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from optivelo.io.fit_records import fit_crc

__all__ = ["RECORD_FIELDS", "pack_records", "splice_records"]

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


def pack_records(records: Sequence[Mapping[str, Any]]) -> list[bytes] | None:
    """The values of each record's data message as the SDK writes them; ``None`` if it would not write them so.

    The fields in the records' order (the same for all), each value scaled as
    the SDK does -- ``round((value + offset) * scale)`` where the field has a
    scale or an offset, the value itself otherwise -- and cut to its type's
    width. A field not in :data:`RECORD_FIELDS`, a value that is not a finite
    number, or an unscaled one that is not an integer (the SDK would truncate
    it) gives ``None``.
    """
    names = tuple(name for name in records[0] if name != "mesg_num")
    if any(name not in RECORD_FIELDS for name in names) or any(
        tuple(name for name in record if name != "mesg_num") != names for record in records
    ):
        return None
    layout = np.dtype([(name, f"<u{struct.calcsize(RECORD_FIELDS[name][0])}") for name in names])
    table = np.zeros(len(records), dtype=layout)
    for name in names:
        values = [record[name] for record in records]
        code, scale, offset = RECORD_FIELDS[name]
        if any(isinstance(value, bool) or not isinstance(value, int | float) for value in values):
            return None
        if (scale, offset) == (1.0, 0.0) and not all(isinstance(value, int) for value in values):
            return None
        numbers = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(numbers)) or np.any(np.abs(numbers) * scale > 2.0**52):
            return None
        if (scale, offset) != (1.0, 0.0):
            numbers = np.rint((numbers + offset) * scale)  # Python's round: half to even, as rint
        bits = 8 * struct.calcsize(code)
        table[name] = numbers.astype(np.int64).astype(np.uint64) & np.uint64((1 << bits) - 1)
    data = table.tobytes()
    return [data[k * layout.itemsize : (k + 1) * layout.itemsize] for k in range(len(records))]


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
    packed = pack_records(records) if len(records) > 2 else None
    if packed is None:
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
