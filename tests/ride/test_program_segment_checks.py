"""A program segment's power setting must lie in [0, 1]: NaN, infinities and values outside are refused."""

from __future__ import annotations

import numpy as np
import pytest

from optivelo.errors import InputError
from optivelo.ride.simulate import ProgramSegment


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -1e-12, 1.0 + 1e-12])
def test_a_setting_outside_the_unit_interval_is_refused(bad: float) -> None:
    x = np.linspace(0.0, 100.0, 5)
    eta = np.full(5, 0.5)
    eta[2] = bad
    with pytest.raises(InputError, match="must lie in"):
        ProgramSegment(0.0, 100.0, x, eta)


def test_the_ends_of_the_unit_interval_are_admitted() -> None:
    x = np.linspace(0.0, 100.0, 3)
    ProgramSegment(0.0, 100.0, x, np.array([0.0, 1.0, 0.5]))


@pytest.mark.parametrize(
    "x",
    [[0.0, 50.0, 50.0, 100.0], [0.0, 60.0, 40.0, 100.0], [0.0, 50.0, np.inf, np.inf]],
    ids=["repeated", "decreasing", "repeated infinity"],
)
def test_distances_not_strictly_increasing_are_refused(x: list[float]) -> None:
    with pytest.raises(InputError, match="strictly increasing"):
        ProgramSegment(0.0, 100.0, np.array(x), np.full(4, 0.5))
    with pytest.raises(InputError, match="strictly increasing"):
        ProgramSegment.per_interval(np.array(x), np.full(3, 0.5))
