"""Roots by Brent's method compiled: the switching point of a boundary arc on the cruise, and the cruise speed.

Over one step of a boundary arc its speed is a quartic in the distance (the step's
continuous extension, :func:`~optivelo.engines.exact.family.MieleFamily.switch`), and on
a uniform problem the cruise speed is one number: the switching point is the root of
``q((s - a) / w) - V`` in a bracket (:func:`quartic_root`). On a uniform problem that one
cruise speed is the root of the cruise condition ``v^2 dR/dv = lambda`` (eqs. 19, 26) with
the same ``d``, wind and ``F_1`` everywhere (:func:`cruise_root`). Both are found by the steps of
``scipy.optimize.brentq`` (Brent 1973 as scipy's ``brentq.c`` takes them: the same
arithmetic, so the same root to the bit), without a call into Python for each value.
Import this module only where it is used: numba takes a while to load.
"""

from __future__ import annotations

import math

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_inlined, compile_kernel

__all__ = ["CONVERGED", "NOT_A_NUMBER", "NOT_BRACKETED", "UNCONVERGED", "cruise_root", "quartic_root"]

CONVERGED, NOT_BRACKETED, UNCONVERGED, NOT_A_NUMBER = 0, 1, 2, 3
"""The status of the roots: a root; ``f(a)``, ``f(b)`` of one sign; no root in the iterations; a NaN."""

_QUARTIC, _CRUISE = 0, 1
"""The functions :func:`_brent` finds a root of: :func:`quartic_root`'s and :func:`cruise_root`'s."""

_TINY_SQUARED_MPS2 = 1e-300
"""``dynamics._TINY_SQUARED_MPS2``: under the square root of the airspeed [m^2/s^2], as the model adds it."""


@compile_inlined
def _value(kind: int, s: float, p: tuple[float, float, float, float, float, float, float, float]) -> float:
    """The function of ``kind`` at ``s``, its parameters ``p``.

    ``_QUARTIC``: ``q(t) - level`` at ``t = (s - origin) / width``, by Horner's rule, ``p`` =
    ``(c4, c3, c2, c1, c0, origin, width, level)``. ``_CRUISE``: ``v^2 dR/dv - lambda`` at
    ``v = s`` with ``p = (d, w_t, w_n, F_1, lambda, 0.5, -, -)`` in the operations of
    ``v * v * Problem.point_resistance_speed_derivative(x, v) - lambda`` (``dynamics.drag_force_speed_derivative``
    plus ``F_1``); the square root of the airspeed is ``** p[5]`` with ``p[5] = 0.5`` given at run time, so
    that it is libm's ``pow`` as Python's ``** 0.5`` is (a constant exponent is compiled to a square root,
    which differs from ``pow`` in the last bit now and then).
    """
    if kind == _QUARTIC:
        t = (s - p[5]) / p[6]
        return ((((p[0] * t + p[1]) * t + p[2]) * t + p[3]) * t + p[4]) - p[7]
    relative = s - p[1]
    air = (relative * relative + p[2] * p[2] + _TINY_SQUARED_MPS2) ** p[5]
    return s * s * (p[0] * (2.0 * relative * relative + p[2] * p[2]) / air + p[3]) - p[4]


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
    c = coefficients
    p = (c[0], c[1], c[2], c[3], c[4], origin_m, width_m, level)
    return _brent(_QUARTIC, p, xa, xb, xtol, rtol, maxiter)


@compile_kernel
def cruise_root(
    drag_kg_per_m: float,
    tail_mps: float,
    cross_mps: float,
    rolling_slope_n_s_per_m: float,
    multiplier_w: float,
    half: float,
    xa: float,
    xb: float,
    xtol: float,
    rtol: float,
    maxiter: int,
) -> tuple[float, int]:
    """The root of ``v^2 dR/dv - lambda`` (eqs. 19, 26) in ``[xa, xb]`` [m/s] as ``scipy.optimize.brentq`` finds it.

    Parameters
    ----------
    drag_kg_per_m, tail_mps, cross_mps, rolling_slope_n_s_per_m : float
        ``d`` [kg/m], the wind's ``w_t`` and ``w_n`` [m/s] and ``F_1`` [N s/m] at the point.
    multiplier_w : float
        ``lambda`` [W].
    half : float
        0.5: the exponent of the airspeed's square root, given at run time (see :func:`_value`).
    xa, xb : float
        The bracket [m/s].
    xtol, rtol, maxiter
        As ``brentq``'s.

    Returns
    -------
    (float, int)
        As :func:`quartic_root`'s: the root [m/s] and its status.
    """
    p = (drag_kg_per_m, tail_mps, cross_mps, rolling_slope_n_s_per_m, multiplier_w, half, 0.0, 0.0)
    return _brent(_CRUISE, p, xa, xb, xtol, rtol, maxiter)


@compile_inlined
def _brent(
    kind: int,
    p: tuple[float, float, float, float, float, float, float, float],
    xa: float,
    xb: float,
    xtol: float,
    rtol: float,
    maxiter: int,
) -> tuple[float, int]:
    """A root of :func:`_value` of ``kind`` in ``[xa, xb]`` by the steps of scipy's ``brentq.c``, and its status."""
    xpre, xcur = xa, xb
    xblk = fblk = spre = scur = 0.0
    fpre = _value(kind, xpre, p)
    fcur = _value(kind, xcur, p)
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
        fcur = _value(kind, xcur, p)
        if math.isnan(fcur):
            return xcur, NOT_A_NUMBER
    return xcur, UNCONVERGED
