"""Brent's root-finder and bounded minimiser on plain floats, without importing scipy.optimize.

scipy.optimize takes about a second to import (it pulls in its linear programming and
sparse linear algebra), and the exact engine needs two of its functions on scalars only:
:func:`brentq` is the algorithm of ``scipy.optimize.brentq`` (R. P. Brent, *Algorithms
for Minimization Without Derivatives*, 1973, ch. 4; scipy's ``Zeros/brentq.c``) step for
step, and :func:`bounded_minimum` that of ``scipy.optimize.minimize_scalar(method=
"bounded")`` (Brent's golden-section search with parabolic steps, ch. 5), so that both
give the same points, the same evaluations and the same answers as scipy's
(``tests/engines/exact/test_roots.py`` checks them against scipy to the last bit).
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["bounded_minimum", "brentq"]

_RTOL_FLOOR = 4.0 * 2.220446049250313e-16
"""The smallest relative tolerance of :func:`brentq`, four machine epsilons (scipy's)."""


def brentq(
    f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12, rtol: float = _RTOL_FLOOR, maxiter: int = 100
) -> float:
    """A root of ``f`` in ``[a, b]``, where ``f(a)`` and ``f(b)`` differ in sign, by Brent's method.

    Parameters
    ----------
    f : callable
        ``float -> float``.
    a, b : float
        The bracket.
    xtol, rtol : float
        The root is found within ``xtol + rtol |x|`` (``rtol`` at least four machine epsilons).
    maxiter : int
        Most iterations.

    Raises
    ------
    ValueError
        If ``f(a)`` and ``f(b)`` have the same sign, ``f`` is NaN, or a tolerance is too small.
    RuntimeError
        If the iterations do not converge.
    """
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < _RTOL_FLOOR:
        raise ValueError(f"rtol too small ({rtol:g} < {_RTOL_FLOOR:g})")

    def value(x: float) -> float:
        fx = float(f(x))
        if math.isnan(fx):
            raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
        return fx

    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = value(xpre), value(xcur)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = value(xcur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations.")


def bounded_minimum(
    f: Callable[[float], float], lower: float, upper: float, xatol: float = 1e-5, maxiter: int = 500
) -> float:
    """The point of ``[lower, upper]`` where ``f`` is least, by Brent's bounded search (golden sections, parabolas).

    Parameters
    ----------
    f : callable
        ``float -> float``.
    lower, upper : float
        The bounds, finite, ``lower <= upper``.
    xatol : float
        Absolute tolerance of the point.
    maxiter : int
        Most evaluations of ``f``.
    """
    if not (math.isfinite(lower) and math.isfinite(upper)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if lower > upper:
        raise ValueError("The lower bound exceeds the upper bound.")
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lower, upper
    fulc = a + golden_mean * (b - a)
    nfc = xf = fulc
    rat = e = 0.0
    fx = f(xf)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # try a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):  # the parabola is acceptable
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (_sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = True
        if golden:  # a golden-section step
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        x = xf + (_sign(rat) + (rat == 0)) * max(abs(rat), tol1)
        fu = f(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:  # noqa: SIM109 - scipy's float comparisons
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf


def _sign(x: float) -> float:
    """-1, 0 or 1, as ``numpy.sign`` (0 for 0)."""
    return float((x > 0) - (x < 0))
