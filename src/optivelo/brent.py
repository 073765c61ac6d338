"""Brent's root-finder on a Python function: the steps of scipy's ``brentq.c``, without scipy.optimize.

R. P. Brent, *Algorithms for Minimization Without Derivatives* (1973), ch. 4, as
scipy's ``scipy.optimize.brentq`` takes it: the same arithmetic in the same order,
so the same root to the bit (``tests/test_brent.py`` compares them). The planning
path finds two roots of its own with it (the collocation engine's first guess for
Problem 2 and the constant-power baseline): scipy.optimize takes some 0.2 s to load,
a tenth of the plan command on a 40 km course. The compiled roots of the exact
engine take the same steps (:mod:`optivelo.engines.exact.root_kernel`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["DEFAULT_RTOL", "DEFAULT_XTOL", "brentq"]

DEFAULT_XTOL = 2e-12
"""The absolute tolerance of the root, scipy's default [unit of the argument]."""
DEFAULT_RTOL = 4 * 2.220446049250313e-16
"""The relative tolerance of the root, scipy's default (and least) [-]."""


def brentq(
    f: Callable[[float], float],
    a: float,
    b: float,
    xtol: float = DEFAULT_XTOL,
    rtol: float = DEFAULT_RTOL,
    maxiter: int = 100,
) -> float:
    """A root of ``f`` in ``[a, b]``, as ``scipy.optimize.brentq(f, a, b, xtol, rtol, maxiter)`` finds it.

    Parameters
    ----------
    f : callable
        A continuous function with ``f(a)`` and ``f(b)`` of opposite signs.
    a, b : float
        The bracket.
    xtol, rtol : float
        The root is within ``xtol + rtol |x|`` [unit of the argument, -].
    maxiter : int
        The most iterations.

    Raises
    ------
    ValueError
        Where ``f(a)`` and ``f(b)`` have the same sign, or ``f`` gives NaN.
    RuntimeError
        Where the iterations do not converge.
    """
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = _value(f, xpre), _value(f, xcur)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if (fpre < 0.0) == (fcur < 0.0):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        spre, scur = _step(xpre, xcur, xblk, fpre, fcur, fblk, spre, scur, sbis, delta)
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0.0 else -delta)
        fcur = _value(f, xcur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {xcur}.")


def _step(
    xpre: float, xcur: float, xblk: float, fpre: float, fcur: float, fblk: float,
    spre: float, scur: float, sbis: float, delta: float,
) -> tuple[float, float]:  # fmt: skip
    """The next ``(spre, scur)``: an interpolation (secant or inverse quadratic) where short enough, else bisection."""
    if not (abs(spre) > delta and abs(fcur) < abs(fpre)):
        return sbis, sbis
    if xpre == xblk:  # interpolate
        stry = -fcur * (xcur - xpre) / (fcur - fpre)
    else:  # extrapolate
        dpre = (fpre - fcur) / (xpre - xcur)
        dblk = (fblk - fcur) / (xblk - xcur)
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
    if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):  # a good short step
        return scur, stry
    return sbis, sbis


def _value(f: Callable[[float], float], x: float) -> float:
    """``f(x)`` as a float; a NaN refused, as scipy refuses it."""
    value = float(f(x))
    if math.isnan(value):
        raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
    return value
