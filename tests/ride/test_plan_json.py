"""The plan's JSON text: the same values as the standard library's encoder writes, special numbers included."""

from __future__ import annotations

import json
import math

import numpy as np

from optivelo.ride.plan import json_text

ODD_FLOATS = [0.0, -0.0, 1e16, 1e-05, 0.1, 123456789.125, -5.0, 2.0**-1074, 1.7976931348623157e308, 1 / 3]


def as_lists(data: object) -> object:
    """The data with every array a list, as ``Plan.to_dict`` gives it."""
    if isinstance(data, dict):
        return {key: as_lists(value) for key, value in data.items()}
    return data.tolist() if isinstance(data, np.ndarray) else data


def test_arrays_and_nested_objects_read_back_as_the_standard_encoder_writes_them() -> None:
    rng = np.random.default_rng(3)
    data = {
        "time_s": 5400.0000000000055,
        "objective": {"kind": "min-energy", "target": None},
        "phases": [{"kind": "cruise", "start_m": 0.0, "end_m": 11.47732631754535}],
        "profile": {"speed_mps": rng.normal(8.0, 3.0, 1000), "odd": np.array(ODD_FLOATS), "empty": np.array([])},
        "solver": {},
        "name": "a \"quoted\" é",
    }
    text = json_text(data)
    assert json.loads(text) == json.loads(json.dumps(as_lists(data)))
    back = json.loads(text)["profile"]["odd"]
    assert [math.copysign(1.0, v) for v in back] == [math.copysign(1.0, v) for v in ODD_FLOATS]  # -0.0 kept


def test_non_finite_numbers_are_written_as_the_standard_library_writes_them_not_as_null() -> None:
    data = {"profile": {"w_prime_balance_j": np.array([1.0, np.nan, np.inf, -np.inf])}, "ratio": math.nan}
    back = json.loads(json_text(data))
    values = back["profile"]["w_prime_balance_j"]
    assert values[0] == 1.0
    assert math.isnan(values[1])
    assert values[2:] == [math.inf, -math.inf]
    assert math.isnan(back["ratio"])


def test_each_key_is_a_line_and_each_array_one_line() -> None:
    text = json_text({"a": 1.0, "profile": {"x": np.arange(5.0), "y": np.ones(3)}})
    assert text.splitlines() == ["{", ' "a": 1.0,', ' "profile": {', '  "x": [0.0,1.0,2.0,3.0,4.0],',
                                 '  "y": [1.0,1.0,1.0]', " }", "}"]


def test_float_arrays_read_back_to_the_bit_over_every_magnitude() -> None:
    rng = np.random.default_rng(7)
    values = rng.standard_normal(20_000) * 10.0 ** rng.integers(-300, 300, 20_000)
    values = np.concatenate([values, ODD_FLOATS, [-1e-310, 1e22, 9007199254740993.0]])
    back = np.array(json.loads(json_text({"profile": {"x": values}}))["profile"]["x"])
    assert back.tobytes() == values.tobytes()  # the same bits, -0.0 and subnormals included
