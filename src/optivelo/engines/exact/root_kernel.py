"""Where a quartic meets a level, by Brent's method compiled: the switching point of a boundary arc on the cruise.

Over one step of a boundary arc its speed is a quartic in the distance (the step's
continuous extension, :func:`~optivelo.engines.exact.family.MieleFamily.switch`), and on
a uniform problem the cruise speed is one number: the switching point is the root of
``q((s - a) / w) - V`` in a bracket. :func:`quartic_root` finds it by the steps of
``scipy.optimize.brentq`` (Brent 1973 as scipy's ``brentq.c`` takes them: the same
arithmetic, so the same root to the bit), without a call into Python for each value.
Import this module only where it is used: numba takes a while to load.
"""

from __future__ import annotations

import math

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_inlined, compile_kernel

__all__ = ["CONVERGED", "NOT_A_NUMBER", "NOT_BRACKETED", "UNCONVERGED", "quartic_root"]

CONVERGED, NOT_BRACKETED, UNCONVERGED, NOT_A_NUMBER = 0, 1, 2, 3
"""The status of :func:`quartic_root`: a root; ``f(a)``, ``f(b)`` of one sign; no root in the iterations; a NaN."""


@compile_inlined
def _value(s: float, coefficients: FloatArray, origin_m: float, width_m: float, level: float) -> float:
    """``q(t) - level`` at ``t = (s - origin) / width``, by Horner's rule, highest coefficient first."""
    t = (s - origin_m) / width_m
    c4, c3, c2, c1, c0 = coefficients[0], coefficients[1], coefficients[2], coefficients[3], coefficients[4]
    return ((((c4 * t + c3) * t + c2) * t + c1) * t + c0) - level


@compile_kernel
def quartic_root(
    coefficients: FloatArray,
    origin_m: float,
    width_m: float,
    level: float,
    xa: float,
    xb: float,
    xtol: float,
    rtol: float,
    maxiter: int,
) -> tuple[float, int]:
    """The root of ``q((s - origin_m) / width_m) - level`` in ``[xa, xb]`` as ``scipy.optimize.brentq`` finds it.

    Parameters
    ----------
    coefficients : ndarray
        ``(c4, c3, c2, c1, c0)`` of ``q(t)`` [m/s].
    origin_m, width_m : float
        Where ``t = 0`` [m] and the distance of ``t = 1`` from it [m].
    level : float
        The value sought [m/s].
    xa, xb : float
        The bracket [m].
    xtol, rtol, maxiter
        As ``brentq``'s.

    Returns
    -------
    (float, int)
        The root [m] and :data:`CONVERGED`, or a status for which the caller asks scipy
        itself (which raises as it does): :data:`NOT_BRACKETED`, :data:`UNCONVERGED`,
        :data:`NOT_A_NUMBER`.
    """
    xpre, xcur = xa, xb
    xblk = fblk = spre = scur = 0.0
    fpre = _value(xpre, coefficients, origin_m, width_m, level)
    fcur = _value(xcur, coefficients, origin_m, width_m, level)
    if math.isnan(fpre) or math.isnan(fcur):
        return xcur, NOT_A_NUMBER
    if fpre == 0.0:
        return xpre, CONVERGED
    if fcur == 0.0:
        return xcur, CONVERGED
    if (fpre < 0.0) == (fcur < 0.0):
        return xcur, NOT_BRACKETED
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
            return xcur, CONVERGED
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0.0 else -delta
        fcur = _value(xcur, coefficients, origin_m, width_m, level)
        if math.isnan(fcur):
            return xcur, NOT_A_NUMBER
    return xcur, UNCONVERGED
