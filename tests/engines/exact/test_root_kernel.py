"""The compiled Brent roots (a quartic, the cruise condition) against scipy.optimize.brentq on the same function: one
root, to the bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import brentq

from optivelo.engines.exact import root_kernel
from optivelo.model import dynamics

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


def test_the_compiled_cruise_speed_is_scipys_brentq_root_of_the_cruise_condition_to_the_bit() -> None:
    """``v^2 dR/dv = lambda`` (eqs. 19, 26) as the model's formulas in Python give it, winds and ``F_1`` included."""
    rng = np.random.default_rng(2)
    for _ in range(2000):
        d, slope = rng.uniform(0.05, 0.5), rng.choice([0.0, rng.uniform(0.0, 2.0)])
        tail, cross = rng.choice([0.0, rng.uniform(-8.0, 8.0)]), rng.choice([0.0, rng.uniform(-8.0, 8.0)])
        multiplier = rng.uniform(1.0, 2e4)

        def condition(v: float, d: float = d, tail: float = tail, cross: float = cross, slope: float = slope,
                      multiplier: float = multiplier) -> float:
            return v * v * (dynamics.drag_force_speed_derivative(d, v, tail, cross) + slope) - multiplier

        lo, hi = max(tail, 0.0), max(tail, 0.0) + 64.0
        if condition(lo) >= 0.0 or condition(hi) <= 0.0:
            continue
        speed, status = root_kernel.cruise_root(d, tail, cross, slope, multiplier, 0.5, lo, hi, 1e-300, RTOL, 200)
        assert status == root_kernel.CONVERGED
        assert speed == brentq(condition, lo, hi, xtol=1e-300, rtol=RTOL, maxiter=200)
