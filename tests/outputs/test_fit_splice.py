"""The FIT course's records packed at once: the very bytes Garmin's SDK writes when it encodes them all."""

from __future__ import annotations

from datetime import UTC, datetime

import pytest
from garmin_fit_sdk import Encoder, Profile

import optivelo as ov
from optivelo.outputs import exports
from optivelo.outputs.exports import fit_bytes
from optivelo.outputs.fit_splice import pack_records, splice_records
from optivelo.studies.examples import maronski1994_fig3_problem

START = datetime(2024, 5, 1, 8, 0, tzinfo=UTC)
RECORD = Profile["mesg_num"]["RECORD"]


@pytest.fixture(scope="module")
def plan() -> ov.Plan:
    return ov.solve(maronski1994_fig3_problem(), "exact")


def sdk_file(records: list[dict]) -> bytes:
    """A small file encoded by the SDK alone: a file id, the records, an event."""
    encoder = Encoder()
    encoder.write_mesg({"mesg_num": Profile["mesg_num"]["FILE_ID"], "type": "course", "manufacturer": "development"})
    for record in records:
        encoder.write_mesg(record)
    encoder.write_mesg({"mesg_num": Profile["mesg_num"]["EVENT"], "timestamp": 1000, "event": "timer"})
    return bytes(encoder.close())


def record(k: int) -> dict:
    return {
        "mesg_num": RECORD,
        "timestamp": 1_000_000_000 + k,
        "position_lat": -(10**8) + 1000 * k,
        "position_long": 2**31 - 1 - k,
        "altitude": -450.0 + 0.37 * k,
        "distance": 2.5 * k,
        "speed": 9.9995 + 0.001 * k,
        "power": 250 + k,
    }


def test_spliced_records_are_the_sdks_bytes() -> None:
    records = [record(k) for k in range(50)]
    calls = []

    def encode(chosen):
        calls.append(len(chosen))
        return sdk_file(list(chosen))

    assert splice_records(encode, records) == sdk_file(records)
    assert calls == [1, 2]  # the SDK wrote two records, not fifty


def test_records_the_sdk_would_write_otherwise_are_left_to_it() -> None:
    odd = [record(k) for k in range(5)]
    assert pack_records(odd) is not None
    odd[3]["power"] = 250.5  # the SDK truncates a float it does not scale
    assert pack_records(odd) is None
    odd[3]["power"] = 250
    odd[2]["altitude"] = float("nan")
    assert pack_records(odd) is None
    odd[2]["altitude"] = 100.0
    odd[1] = {"mesg_num": RECORD, **{key: value for key, value in reversed(odd[1].items()) if key != "mesg_num"}}
    assert pack_records(odd) is None  # the fields in another order: another definition
    calls = []

    def encode(chosen):
        calls.append(len(chosen))
        return b"whole"

    assert splice_records(encode, odd) == b"whole"
    assert calls == [5]


def test_a_fit_course_is_the_sdks_file(plan: ov.Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    encoded = []
    whole_file = exports._course_file

    def course_file(*args):
        encoded.append(len(args[-1]))
        return whole_file(*args)

    monkeypatch.setattr(exports, "_course_file", course_file)
    fast = fit_bytes(plan, "course", start_time=START)
    assert encoded == [1, 2]  # the SDK wrote two records of the plan's
    monkeypatch.setattr(exports, "splice_records", lambda encode, records: encode(records))
    assert fit_bytes(plan, "course", start_time=START) == fast
    assert encoded[-1] == plan.profile["distance_m"].size > 1000
