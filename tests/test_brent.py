"""Brent's root-finder on Python functions (optivelo.brent) against scipy's brentq: the same roots to the bit."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
from scipy.optimize import brentq as scipy_brentq

from optivelo.brent import brentq

# functions with their brackets: smooth, flat near the root, steep, a kink, a root at an end, many iterations
CASES: list[tuple[str, Callable[[float], float], float, float]] = [
    ("cubic", lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
    ("cosine", lambda x: math.cos(x) - x, 0.0, 1.0),
    ("flat", lambda x: (x - 1.0) ** 3, 0.0, 3.0),  # no convergence in 100 iterations to scipy's tolerance
    ("steep", lambda x: math.exp(20.0 * x) - 3.0, -1.0, 1.0),
    ("kink", lambda x: abs(x - 0.3) - 0.1 if x > 0.3 else x - 0.2, 0.0, 1.0),
    ("reversed", lambda x: 1.0 - x * x, 0.0, 5.0),
    ("at an end", lambda x: x - 2.0, 2.0, 4.0),
    ("energy", lambda p: p * (1.0e4 / p ** (1.0 / 3.0)) - 6.1e5, 50.0, 2000.0),
]


@pytest.mark.parametrize(("name", "f", "a", "b"), CASES, ids=[case[0] for case in CASES])
@pytest.mark.parametrize(("xtol", "rtol"), [(2e-12, 8.881784197001252e-16), (1e-6, 8.881784197001252e-16),
                                            (2e-12, 1e-9)])  # fmt: skip
def test_the_same_root_as_scipy(name: str, f: Callable[[float], float], a: float, b: float, xtol: float,
                                rtol: float) -> None:  # fmt: skip
    calls: list[float] = []

    def counted(x: float) -> float:
        calls.append(x)
        return f(x)

    ours = _outcome(lambda: brentq(counted, a, b, xtol=xtol, rtol=rtol))
    ours_calls, calls[:] = list(calls), []
    theirs = _outcome(lambda: scipy_brentq(counted, a, b, xtol=xtol, rtol=rtol))
    assert ours == theirs  # the root to the bit, or the same failure to converge
    assert ours_calls == calls  # the same points, in the same order


def _outcome(find: Callable[[], float]) -> float | type[Exception]:
    """The root found, or the class of the error raised."""
    try:
        return find()
    except RuntimeError as error:
        return type(error)


def test_refusals_as_scipy_says_them() -> None:
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.5 else x - 0.7, 0.0, 1.0)
    with pytest.raises(RuntimeError, match="converge"):
        brentq(lambda x: math.cos(x) - x, 0.0, 1.0, maxiter=2)
