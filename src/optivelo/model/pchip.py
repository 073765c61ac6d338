"""The monotone piecewise-cubic Hermite interpolant (PCHIP) of samples, on numpy alone.

Fritsch and Butland's slopes (F. N. Fritsch, J. Butland, SIAM J. Sci. Stat.
Comput. 5 (1984) 300-304): zero at a sample where the slopes either side differ
in sign or one is zero, else their harmonic mean weighted by the steps; at the ends
a one-sided three-point estimate, kept to the sign of the end slope and to three
times it where the slopes beside it change sign (C. Moler, *Numerical Computing
with MATLAB*, 2004, sec. 3.6).

The same arithmetic in the same order as ``scipy.interpolate.PchipInterpolator``,
so that the coefficients and the values are the same to the bit
(``tests/model/test_pchip.py`` compares them): scipy.interpolate takes some 0.3 s of
processor time to load (it brings scipy.optimize, scipy.sparse and scipy.spatial
with it), more than all the fields of a 41 km course take to build.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optivelo.arrays import FloatArray

__all__ = ["PiecewiseCubic", "pchip_coefficients"]


def pchip_coefficients(distance: ArrayLike, values: ArrayLike) -> FloatArray:
    """The PCHIP's cubic on each interval, in the offset from its left knot, highest power first.

    Parameters
    ----------
    distance : array_like
        The knots, strictly increasing, at least two [unit of the abscissa].
    values : array_like
        The samples, one per knot, finite.

    Returns
    -------
    ndarray
        Shape ``(n - 1, 4)``: ``c[i, 0] t^3 + c[i, 1] t^2 + c[i, 2] t + c[i, 3]`` on
        ``[x_i, x_(i+1)]`` with ``t = x - x_i``.

    Raises
    ------
    ValueError
        As scipy's ``PchipInterpolator`` does: fewer than two knots, knots not
        strictly increasing, a value not finite, or not one value per knot.
    """
    x = np.asarray(distance, dtype=float)
    y = np.asarray(values, dtype=float)
    _check(x, y)
    step = x[1:] - x[:-1]
    secant = (y[1:] - y[:-1]) / step
    slopes = _slopes(step, secant)
    bend = (slopes[:-1] + slopes[1:] - 2 * secant) / step
    return np.ascontiguousarray(
        np.stack((bend / step, (secant - slopes[:-1]) / step - bend, slopes[:-1], y[:-1]), axis=1)
    )


def _check(x: FloatArray, y: FloatArray) -> None:
    """Raise scipy's ``ValueError`` for knots and samples that its PCHIP refuses."""
    if x.ndim != 1 or x.size < 2:
        raise ValueError("`x` must be 1-dimensional and contain at least 2 elements.")
    if y.shape != x.shape:
        raise ValueError("The length of `y` doesn't match the length of `x`")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("`x` and `y` must contain only finite values.")
    if np.any(np.diff(x) <= 0):
        raise ValueError("`x` must be strictly increasing sequence.")


def _slopes(step: FloatArray, secant: FloatArray) -> FloatArray:
    """The interpolant's slopes at the knots from the steps and the secants between them."""
    slopes = np.zeros(secant.size + 1)
    if secant.size == 1:  # two knots: the straight line
        slopes[:] = secant[0]
        return slopes
    sign = np.sign(secant)
    flat = (sign[1:] != sign[:-1]) | (secant[1:] == 0) | (secant[:-1] == 0)
    after = 2 * step[1:] + step[:-1]
    before = step[1:] + 2 * step[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = (after / secant[:-1] + before / secant[1:]) / (after + before)
    inner = slopes[1:-1]
    inner[~flat] = 1.0 / mean[~flat]
    slopes[0] = _end_slope(step[0], step[1], secant[0], secant[1])
    slopes[-1] = _end_slope(step[-1], step[-2], secant[-1], secant[-2])
    return slopes


def _end_slope(step_end: float, step_next: float, secant_end: float, secant_next: float) -> float:
    """The slope at an end knot: the one-sided three-point estimate, kept to the shape of the samples."""
    slope = ((2 * step_end + step_next) * secant_end - step_end * secant_next) / (step_end + step_next)
    if np.sign(slope) != np.sign(secant_end):
        return 0.0
    if np.sign(secant_end) != np.sign(secant_next) and abs(slope) > 3.0 * abs(secant_end):
        return 3.0 * secant_end
    return float(slope)


class PiecewiseCubic:
    """A piecewise cubic (:func:`pchip_coefficients`' layout) evaluated on arrays within its knots.

    Parameters
    ----------
    knots : ndarray
        Strictly increasing [unit of the abscissa].
    coefficients : ndarray
        Shape ``(knots.size - 1, 4)``, highest power first.

    Each interval holds its left knot, the last one both its knots; the sums are
    taken as scipy's ``PPoly`` takes them (the powers of the offset from the knot,
    lowest first; the sum of two terms is the same either way round), so that the
    values are scipy's to the bit.
    """

    def __init__(self, knots: FloatArray, coefficients: FloatArray) -> None:
        self.knots = knots
        self.coefficients = coefficients
        self._last = knots.size - 2
        # each power's coefficients as a row of their own, with scipy's factors (exact: 1, 2, 3) and its 0 + c
        cubed, squared, linear, constant = np.ascontiguousarray(coefficients.T)
        self._value_rows = (0.0 + constant, linear, squared, cubed)
        self._slope_rows = (0.0 + linear * 1.0, squared * 2.0, cubed * 3.0)

    def _pieces(self, where: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        """Each point's interval, and its offset from the interval's left knot."""
        piece = self.knots.searchsorted(where, side="right") - 1
        np.clip(piece, 0, self._last, out=piece)
        return piece, where - self.knots.take(piece)

    def value(self, where: ArrayLike) -> FloatArray:
        """The cubic at ``where``, inside ``[knots[0], knots[-1]]``; the shape of ``where``."""
        points = np.asarray(where, dtype=float)
        piece, t = self._pieces(points.ravel())
        constant, linear, squared, cubed = self._value_rows
        total = linear.take(piece)
        total *= t
        total += constant.take(piece)
        power = t * t
        term = squared.take(piece)
        term *= power
        total += term
        power *= t
        term = cubed.take(piece)
        term *= power
        total += term
        return total.reshape(points.shape)

    def slope(self, where: ArrayLike) -> FloatArray:
        """The cubic's first derivative at ``where``, inside ``[knots[0], knots[-1]]``; the shape of ``where``."""
        points = np.asarray(where, dtype=float)
        piece, t = self._pieces(points.ravel())
        constant, linear, squared = self._slope_rows
        total = linear.take(piece)
        total *= t
        total += constant.take(piece)
        t *= t
        term = squared.take(piece)
        term *= t
        total += term
        return total.reshape(points.shape)
