"""The fast FIT record reader: the same values as fitdecode on every ordinary file, fitdecode's for the others."""

from __future__ import annotations

import io
import math
import struct
import warnings
from pathlib import Path

import fitdecode
import numpy as np
import pytest
from fitdecode.utils import compute_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from optivelo.io.fit import read_fit_pieces
from optivelo.io.fit_records import EXPANDED_INTO_READ_FIELDS, READ_FIELDS, RECORD, fit_crc, ordinary_records

DATA = Path(__file__).parent.parent / "data"
BUNDLED = Path(__file__).parent.parent.parent / "src" / "optivelo" / "data"
ORDINARY = [*sorted((DATA / "corpus").glob("*.fit")), DATA / "garmin-fenix-5-bike.fit", BUNDLED / "4078723797.fit"]
SEMICIRCLE_DEG = 180.0 / 2**31


def fitdecode_rows(content: bytes) -> np.ndarray:
    """The records' latitude, longitude, elevation and distance as fitdecode gives them, NaN where missing."""

    def number(value: object) -> float:
        return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan

    rows = []
    with fitdecode.FitReader(io.BytesIO(content), check_crc=fitdecode.CrcCheck.RAISE) as reader:
        for frame in reader:
            if isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record":
                elevation = number(frame.get_value("enhanced_altitude", fallback=None))
                if math.isnan(elevation):
                    elevation = number(frame.get_value("altitude", fallback=None))
                rows.append(
                    [
                        number(frame.get_value("position_lat", fallback=None)) * SEMICIRCLE_DEG,
                        number(frame.get_value("position_long", fallback=None)) * SEMICIRCLE_DEG,
                        elevation,
                        number(frame.get_value("distance", fallback=None)),
                    ]
                )
    return np.asarray(rows, dtype=float).reshape(-1, 4)


@pytest.mark.parametrize("length", [1, 2, 3, 12, 13, 511, 512, 513, 1024, 1025, 4099, 70001])
def test_the_crc_is_the_fit_sdks(length: int) -> None:
    data = np.random.default_rng(length).integers(0, 256, length, dtype=np.uint8).tobytes()
    assert fit_crc(data) == compute_crc(data)
    assert fit_crc(data + compute_crc(data).to_bytes(2, "little")) == 0


@pytest.mark.parametrize("path", ORDINARY, ids=lambda p: p.name)
def test_real_files_read_as_fitdecode_reads_them(path: Path) -> None:
    rows = ordinary_records(path.read_bytes())
    assert rows is not None
    expected = fitdecode_rows(path.read_bytes())
    assert rows.shape == expected.shape
    np.testing.assert_array_equal(rows, expected)


@pytest.mark.parametrize("path", sorted((DATA / "broken").glob("*.fit")), ids=lambda p: p.name)
def test_broken_files_are_left_to_fitdecode(path: Path) -> None:
    ordinary = path.name == "no-positions.fit"  # a whole file, only without positions
    assert (ordinary_records(path.read_bytes()) is not None) == ordinary


def test_the_record_fields_whose_components_expand_into_those_read_are_declined() -> None:
    """Checked against fitdecode's profile: only altitude's component (enhanced_altitude) is followed."""
    fields = fitdecode.profile.MESSAGE_TYPES[RECORD].fields
    expanding = {
        number
        for number, field in fields.items()
        if any(component.def_num in READ_FIELDS for component in field.components or [])
    }
    assert expanding - EXPANDED_INTO_READ_FIELDS == {2}
    assert [c.def_num for c in fields[2].components] == [78]


# Files written here, with fields of each kind in any order


FIELD_TYPES = {0: 0x85, 1: 0x85, 2: 0x84, 5: 0x86, 78: 0x86, 253: 0x86, 6: 0x84, 13: 0x01, 3: 0x02, 40: 0x8B}
"""Record fields a file here may hold, with their base type (40: an unknown field, uint16z)."""

FORMATS = {0x85: "i", 0x86: "I", 0x84: "H", 0x01: "b", 0x02: "B", 0x8B: "H"}
INVALID = {0x85: 0x7FFFFFFF, 0x86: 0xFFFFFFFF, 0x84: 0xFFFF, 0x01: 0x7F, 0x02: 0xFF, 0x8B: 0}


def fit_file(
    definitions: list[tuple[str, list[int]]], records: list[tuple[int, list[int]]], extra: bytes = b""
) -> bytes:
    """A FIT file: record definitions (endianness, field numbers) as local types 0, 1..., then the records
    (local type, values), then ``extra`` messages; the header's and the file's CRCs right."""
    body = bytearray()
    for local, (endian, numbers) in enumerate(definitions):
        body += struct.pack(f"{endian}BBBHB", 0x40 | local, 0, endian == ">", RECORD, len(numbers))
        for number in numbers:
            base = FIELD_TYPES[number]
            body += bytes((number, struct.calcsize(FORMATS[base]), base))
    for local, values in records:
        endian, numbers = definitions[local]
        body += bytes((local,)) + struct.pack(endian + "".join(FORMATS[FIELD_TYPES[n]] for n in numbers), *values)
    body += extra
    header = struct.pack("<BBHI4s", 14, 0x20, 2132, len(body), b".FIT")
    header += compute_crc(header).to_bytes(2, "little")
    content = header + bytes(body)
    return content + compute_crc(content).to_bytes(2, "little")


@st.composite
def record_files(draw: st.DrawFn) -> bytes:
    """One or two record definitions of random fields in random order, records of random values (some invalid)."""
    definitions = [
        (
            draw(st.sampled_from(["<", ">"])),
            draw(st.lists(st.sampled_from(sorted(FIELD_TYPES)), min_size=0, max_size=8, unique=True)),
        )
        for _ in range(draw(st.integers(1, 2)))
    ]

    def value(number: int) -> st.SearchStrategy[int]:
        base = FIELD_TYPES[number]
        size = struct.calcsize(FORMATS[base])
        low, high = (
            (-(2 ** (8 * size - 1)), 2 ** (8 * size - 1) - 1) if FORMATS[base].islower() else (0, 2 ** (8 * size) - 1)
        )
        return st.one_of(st.just(INVALID[base]), st.just(0), st.integers(low, high))

    records = []
    for _ in range(draw(st.integers(1, 12))):
        local = draw(st.integers(0, len(definitions) - 1))
        records.append((local, [draw(value(n)) for n in definitions[local][1]]))
    return fit_file(definitions, records)


@settings(max_examples=150, deadline=None)
@given(content=record_files())
def test_written_files_read_as_fitdecode_reads_them(content: bytes) -> None:
    rows = ordinary_records(content)
    assert rows is not None
    np.testing.assert_array_equal(rows, fitdecode_rows(content))


def test_altitude_before_enhanced_altitude_is_fitdecodes_enhanced_altitude() -> None:
    """fitdecode expands altitude into an enhanced_altitude ahead of the record's own: an invalid altitude wins."""
    first = fit_file([("<", [2, 78])], [(0, [0xFFFF, 3000]), (0, [3000, 0xFFFFFFFF])])
    assert ordinary_records(first) is not None
    np.testing.assert_array_equal(ordinary_records(first)[:, 2], [np.nan, 100.0])  # type: ignore[index]
    second = fit_file([("<", [78, 2])], [(0, [0xFFFFFFFF, 3000]), (0, [3500, 3000])])
    np.testing.assert_array_equal(ordinary_records(second)[:, 2], [100.0, 200.0])  # type: ignore[index]


@pytest.mark.parametrize(
    "case",
    [
        "compressed timestamp",
        "undeclared developer field",
        "two sessions",
        "compressed speed and distance",
        "undefined local",
    ],
)
def test_unusual_files_are_left_to_fitdecode(case: str) -> None:
    definitions = [("<", [253, 0, 1])]
    records = [(0, [1000, 1, 2])]
    session = struct.pack("<BBBHB", 0x42, 0, 0, 18, 1) + bytes((253, 4, 0x86))
    extra = {
        "compressed timestamp": bytes((0x80 | 3,)) + struct.pack("<Iii", 1000, 1, 2),
        "undeclared developer field": struct.pack("<BBBHB", 0x61, 0, 0, 20, 0) + bytes((1, 0, 1, 0)),
        "two sessions": session + 2 * (bytes((2,)) + struct.pack("<I", 1000)),
        "compressed speed and distance": struct.pack("<BBBHB", 0x43, 0, 0, 20, 1) + bytes((8, 3, 0x0D)) + b"\x03abc",
        "undefined local": bytes((5,)) + b"\x00" * 4,
    }[case]
    assert ordinary_records(fit_file(definitions, records)) is not None
    assert ordinary_records(fit_file(definitions, records, extra)) is None


def developer_data(name: str, index: int = 0, declared: bool = True) -> bytes:
    """An application (index 0) declaring a uint16 field 7 called ``name`` (unless not ``declared``), then a record
    definition (local 6) with that field after its position and distance, and two records."""
    application = struct.pack("<BBBHB", 0x44, 0, 0, 207, 1) + bytes((3, 1, 0x02)) + bytes((4, 0))
    description = struct.pack("<BBBHB", 0x45, 0, 0, 206, 4) + bytes((0, 1, 0x02, 1, 1, 0x02, 2, 1, 0x02, 3, 16, 0x07))
    description += bytes((5, index, 7, 0x84)) + name.encode().ljust(16, b"\0")
    record = (
        struct.pack("<BBBHB", 0x66, 0, 0, 20, 3) + bytes((0, 4, 0x85, 1, 4, 0x85, 5, 4, 0x86)) + bytes((1, 7, 2, index))
    )
    values = b"".join(bytes((6,)) + struct.pack("<iiIH", 10 * k, 20 * k, 100 * k, 300 + k) for k in range(2))
    return (application if declared else b"") + description + record + values


@pytest.mark.parametrize(
    ("name", "index", "declared", "ordinary"),
    [
        ("cadence_2", 0, True, True),
        ("distance", 0, True, False),  # fitdecode would take it where a record has no distance of its own
        ("cadence_2", 1, True, False),  # an application never declared
        ("cadence_2", 0, False, False),  # a field described before its application
    ],
)
def test_developer_fields_are_skipped_where_fitdecode_reads_them_plainly(
    name: str, index: int, declared: bool, ordinary: bool
) -> None:
    content = fit_file([("<", [253, 0, 1])], [(0, [1000, 1, 2])], developer_data(name, index, declared))
    rows = ordinary_records(content)
    assert (rows is not None) == ordinary
    if rows is not None:
        assert rows.shape == (3, 4)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            expected = fitdecode_rows(content)
        assert caught == []  # nothing fitdecode would have said in a note
        np.testing.assert_array_equal(rows, expected)


def test_an_ordinary_file_read_with_ignore_crc_keeps_the_note(tmp_path: Path) -> None:
    path = tmp_path / "ride.fit"
    path.write_bytes(fit_file([("<", [0, 1, 5])], [(0, [0, 0, 0]), (0, [100, 100, 1000])]))
    (piece,) = read_fit_pieces(path, ignore_crc=True)
    assert piece.distance_m.tolist() == [0.0, 10.0]
    assert any("without checking its checksum" in note for note in piece.notes)
    (piece,) = read_fit_pieces(path)
    assert piece.notes == ()
