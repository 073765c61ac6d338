"""FIT checksums: checked by optivelo's own CRC, refused where fitdecode's ``CrcCheck.RAISE`` refuses.

The reference is fitdecode itself: each damaged file is read by fitdecode with its
checksum check on, and the reader must refuse it for its checksum exactly when
fitdecode raises ``FitCRCError``, and otherwise read the same records.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import fitdecode
import numpy as np
import pytest

from optivelo.errors import InputError
from optivelo.io.fit import read_fit_pieces

RIDE = Path(__file__).parent.parent / "data" / "garmin-fenix-5-bike.fit"


def fitdecode_outcome(data: bytes) -> str:
    """What fitdecode says of the bytes with its checksums checked: "crc", "other" (a decoding error) or "ok".

    "ok" also for a file cut short (the reader reads it up to the break, with a note).
    """
    try:
        with warnings.catch_warnings(), fitdecode.FitReader(
            io.BytesIO(data), check_crc=fitdecode.CrcCheck.RAISE, processor=None
        ) as reader:
            warnings.simplefilter("ignore")  # what fitdecode warns of on damaged bytes
            for _ in reader:
                pass
    except fitdecode.FitCRCError:
        return "crc"
    except fitdecode.FitEOFError:  # cut short: read up to the break
        return "ok"
    except Exception:  # any other failure of fitdecode's
        return "other"
    return "ok"


def our_outcome(path: Path, data: bytes) -> str:
    """What the reader says of the bytes: "crc" (refused for its checksum), "other" or "ok"."""
    path.write_bytes(data)
    try:
        read_fit_pieces(path)
    except InputError as error:
        return "crc" if "fails its checksum" in str(error) else "other"
    return "ok"


def test_an_intact_file_and_a_chain_of_two_pass_their_checksums(tmp_path: Path) -> None:
    data = RIDE.read_bytes()
    assert fitdecode_outcome(data) == "ok"
    one = read_fit_pieces(RIDE)[0]
    path = tmp_path / "chained.fit"
    path.write_bytes(data + data)  # chained FIT files, each with its own header and CRC
    two = read_fit_pieces(path)[0]
    assert two.distance_m.size == 2 * one.distance_m.size


@pytest.mark.parametrize("where", ["header", "footer", "second footer"])
def test_a_failing_checksum_is_refused_and_read_with_ignore_crc(tmp_path: Path, where: str) -> None:
    one = RIDE.read_bytes()
    size = len(one)
    data = bytearray(one + one if where == "second footer" else one)
    at = {"header": 12, "footer": size - 1, "second footer": 2 * size - 1}[where]
    data[at] ^= 0x01
    assert data[12:14] != b"\0\0"  # the header has a CRC to check
    assert fitdecode_outcome(bytes(data)) == "crc"
    path = tmp_path / "bad-crc.fit"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"fails its checksum \(CRC\).*--ignore-crc"):
        read_fit_pieces(path)
    pieces = read_fit_pieces(path, ignore_crc=True)
    assert any("without checking its checksum" in note for note in pieces[0].notes)


def test_a_flipped_byte_is_refused_for_its_checksum_exactly_where_fitdecode_refuses_it(tmp_path: Path) -> None:
    data = RIDE.read_bytes()
    rng = np.random.default_rng(13)
    outcomes = set()
    for at in rng.choice(len(data), size=60, replace=False).tolist():
        damaged = bytearray(data)
        damaged[at] ^= 1 << int(rng.integers(8))
        expected = fitdecode_outcome(bytes(damaged))
        assert our_outcome(tmp_path / "flipped.fit", bytes(damaged)) == expected, at
        outcomes.add(expected)
    assert "crc" in outcomes  # the flips reach both kinds of failure
    assert "other" in outcomes or "ok" in outcomes
