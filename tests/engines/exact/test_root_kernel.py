"""The compiled Brent root of a quartic against scipy.optimize.brentq on the same function: one root, to the bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import brentq

from optivelo.engines.exact import root_kernel

RTOL = 4 * float(np.finfo(float).eps)


def quartic(c: np.ndarray, origin: float, width: float, level: float) -> Callable[[float], float]:
    def value(s: float) -> float:
        t = (s - origin) / width
        return float((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) - level

    return value


def test_the_compiled_root_of_a_quartic_is_scipys_brentq_root_to_the_bit() -> None:
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(3000):
        c = rng.normal(size=5) * rng.choice([1e-3, 1.0, 10.0], 5)
        origin, width, level = rng.uniform(0.0, 4e4), rng.choice([-1.0, 1.0]) * rng.uniform(1e-3, 20.0), rng.normal()
        f = quartic(c, origin, width, level)
        lo, hi = sorted((origin, origin + width))
        if np.sign(f(lo)) == np.sign(f(hi)):
            continue
        for xtol in (1e-10, 1e-3):
            root, status = root_kernel.quartic_root(c, origin, width, level, lo, hi, xtol, RTOL, 100)
            assert status == root_kernel.CONVERGED
            assert root == brentq(f, lo, hi, xtol=xtol, rtol=RTOL)
        compared += 1
    assert compared > 500


def test_the_compiled_root_says_where_scipy_would_raise() -> None:
    c = np.array([0.0, 0.0, 0.0, 1.0, 1.0])  # 1 + t > 0 on [0, 1]
    assert root_kernel.quartic_root(c, 0.0, 1.0, 0.0, 0.0, 1.0, 1e-10, RTOL, 100)[1] == root_kernel.NOT_BRACKETED
    c = np.array([0.0, 0.0, 0.0, 1.0, -0.5])
    assert root_kernel.quartic_root(c, 0.0, 1.0, 0.0, 0.0, 1.0, 1e-10, RTOL, 1)[1] == root_kernel.UNCONVERGED
    assert root_kernel.quartic_root(c, 0.0, 1.0, np.nan, 0.0, 1.0, 1e-10, RTOL, 100)[1] == root_kernel.NOT_A_NUMBER
    root, status = root_kernel.quartic_root(c, 0.0, 1.0, 0.0, 0.0, 1.0, 1e-10, RTOL, 100)
    assert status == root_kernel.CONVERGED
    assert abs(root - 0.5) < 1e-10
