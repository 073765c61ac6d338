r"""Cleaning recorded elevation profiles: outliers out, noise smoothed, gradients kept plausible.

GPS elevation is noisy: on the bundled ``korita-zbevnica.gpx`` the point-to-point
gradients reach tens of percent, and the sum of the rises of the raw points
(the "total ascent") overstates the real one by half. A barometric altimeter is
smoother but has steps and spikes too. The planner reads the gradient ``h'(x)``
(the weight term of eq. 8), so the profile must be cleaned before it is used.

:func:`clean_elevation` works in four steps, with their parameters in
:class:`ElevationCleaning`:

1. **Outliers** -- a Hampel filter [1]_ (a running median with a robust scale,
   the median absolute deviation): a point further than ``outlier_threshold``
   robust standard deviations, and at least ``outlier_min_deviation_m``, from
   the median of its neighbours within ``outlier_window_m`` is replaced by that
   median. A median follows a steady climb exactly, so real climbs pass; single
   spikes and short bursts (a lost fix, a tunnel) do not.
2. **Resampling** -- a penalised cubic smoothing spline [2]_ through the points,
   minimising :math:`\sum_i w_i (h_i - f(x_i))^2 + \lambda \int f''(x)^2 dx`,
   with weights ``w_i`` proportional to the distance each point stands for (a
   slow climb recorded every second is not trusted more than a fast descent).
   Its frequency response is :math:`1 / (1 + (\omega / \omega_c)^4)`, and
   ``smoothing_length_m`` = :math:`2 \pi / \omega_c` sets :math:`\lambda`:
   wiggles of that wavelength keep half their height. It is kept short (50 m),
   an anti-aliasing filter that takes unevenly spaced points onto the course grid.
3. **Road-like profile** -- :math:`\ell_1` trend filtering [3]_ on the grid:

   .. math:: \min_f \tfrac12 \sum_j (y_j - f_j)^2 + \kappa \Delta^{-2} \sum_j |f_{j-1} - 2 f_j + f_{j+1}|

   (``Delta`` the grid step, ``kappa = trend_penalty_m3``). The fit is piecewise
   linear -- constant grades joined at kinks, as roads are built -- and a change
   of grade :math:`\delta g` is kept only where it lowers the misfit
   :math:`\int (y - f)^2 dx` by more than :math:`\kappa |\delta g|`. A
   quadratic smoother (a spline, Savitzky-Golay) cannot tell a wiggle from a
   climb by anything but its length: at any length that keeps real climbs it
   leaves wiggles of a metre or two on every flat, each counted as ascent (+30 to
   +50 % on synthetic GPS noise, against 2-5 % here), and it rounds climbs
   off. It is solved by the primal-dual interior-point method of [3]_ on its
   dual, a box-constrained quadratic programme with a pentadiagonal matrix, in
   some 20-30 banded solves.

   It runs only on a noisy record: the trend filter rounds a smooth ramp into
   kinks and shifts the flats by decimetres (on a noise-free 6 km climb at 8 %
   with 300 m ramps, grades off by 1.3 percentage points and a dip of 0.5 m
   below the start). A record whose noise (:func:`elevation_noise_m`: the RMS
   departure of each point from the chord of its neighbours, after the
   outliers) is below ``noise_threshold_m`` (0.1 m) -- a barometric altimeter's,
   a route planned on a terrain model -- is taken as smooth and keeps the
   resampled profile; GPS elevations (noise of metres) are filtered.
4. **Plausibility** -- grades between grid points beyond ``max_grade`` (25 % by
   default: the steepest paved roads) are cut to it; the height they would have
   gained or lost is passed on, half forwards and half backwards, to the nearest
   grid steps with room below the limit, so a cut climb grows longer at the
   limiting grade and the elevation of summits and valleys away from the cut
   is kept.

References
----------
.. [1] R. K. Pearson, Y. Neuvo, J. Astola, M. Gabbouj, "Generalized Hampel
   filters", EURASIP J. Adv. Signal Process. 2016:87.
   https://doi.org/10.1186/s13634-016-0383-6
.. [2] C. H. Reinsch, "Smoothing by spline functions", Numer. Math. 10, 177-183,
   1967. https://doi.org/10.1007/BF02162161
.. [3] S.-J. Kim, K. Koh, S. Boyd, D. Gorinevsky, "l1 trend filtering", SIAM
   Review 51(2), 339-360, 2009. https://doi.org/10.1137/070690274

Examples
--------
>>> x = np.arange(0.0, 2001.0, 10.0)
>>> h = 100.0 + 0.05 * x
>>> h[50] += 40.0                                         # a spike
>>> cleaned = clean_elevation(x, h, x)
>>> round(cleaned.report.raw_ascent_m), round(cleaned.report.ascent_m)
(140, 100)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from optivelo.arrays import FloatArray
from optivelo.errors import InputError

__all__ = [
    "CleanedElevation",
    "ElevationCleaning",
    "ElevationReport",
    "clean_elevation",
    "elevation_noise_m",
    "hampel_filter",
    "limit_grade",
    "smooth_elevation",
    "total_ascent_m",
    "total_descent_m",
    "trend_filter",
]

BoolArray = NDArray[np.bool_]

MAD_TO_STANDARD_DEVIATION = 1.4826
"""Ratio of the standard deviation to the median absolute deviation of normal noise [-]."""

_MIN_SPLINE_POINTS = 5
"""Fewest points the smoothing spline is fitted to; fewer are interpolated linearly."""

HAMPEL_MAX_HALF_WIDTH = 50
"""Most points on either side of a point in the Hampel filter's window: a record denser than
``outlier_window_m / 100`` points per metre is filtered over 101 points, so that the filter
takes O(n) time and memory."""

_HAMPEL_CHUNK_VALUES = 1 << 20
"""Most window values the Hampel filter holds at once (8 MiB)."""
"""Fewer points than this are not smoothed (a spline of so few points is a straight line anyway)."""

_TREND_TOLERANCE_M2 = 1e-6
"""Duality gap per grid point at which the trend filter stops [m^2]."""
_TREND_MAX_ITERATIONS = 100
"""Most Newton steps of the trend filter's interior-point method."""
_TREND_MAX_BACKTRACKS = 30
"""Most halvings of a Newton step of the trend filter."""

_GRADE_SLACK = 1e-9
"""Changes of grade below this do not count as limited [-]."""


@dataclass(frozen=True)
class ElevationCleaning:
    """Settings of :func:`clean_elevation` (see the module's notes for the reasoning).

    Parameters
    ----------
    outlier_window_m : float
        Width of the Hampel filter's window [m], centred on each point.
    outlier_threshold : float
        How many robust standard deviations from the running median make an
        outlier [-]; 3 is Hampel's usual choice.
    outlier_min_deviation_m : float
        Deviations from the running median below this are never outliers [m]
        (the robust scale of a smooth barometric record is nearly zero).
    smoothing_length_m : float
        Wavelength that the resampling spline halves [m]; 0 interpolates linearly.
    trend_penalty_m3 : float
        ``kappa`` of the trend filter [m^3]: a change of grade ``dg`` must lower
        the misfit ``integral (y - f)^2 dx`` by more than ``kappa |dg|``; 0 turns
        the filter off.
    max_grade : float or None
        Largest plausible absolute grade [-] (0.25 = 25 %); ``None`` for no limit.
    noise_threshold_m : float
        A record whose noise (:func:`elevation_noise_m`, after the outliers) is
        below this is smooth -- a barometric altimeter's, a planned route's -- and
        is not trend-filtered [m]; 0 trend-filters every record.
    """

    outlier_window_m: float = 100.0
    outlier_threshold: float = 3.0
    outlier_min_deviation_m: float = 2.0
    smoothing_length_m: float = 50.0
    trend_penalty_m3: float = 1e5
    max_grade: float | None = 0.25
    noise_threshold_m: float = 0.1

    def __post_init__(self) -> None:
        _check(self.outlier_window_m >= 0.0, "outlier_window_m", self.outlier_window_m, "a width of at least 0 m")
        _check(self.outlier_threshold > 0.0, "outlier_threshold", self.outlier_threshold, "a positive number")
        _check(
            self.outlier_min_deviation_m >= 0.0,
            "outlier_min_deviation_m",
            self.outlier_min_deviation_m,
            "a deviation of at least 0 m",
        )
        _check(
            self.smoothing_length_m >= 0.0, "smoothing_length_m", self.smoothing_length_m, "a length of at least 0 m"
        )
        _check(self.trend_penalty_m3 >= 0.0, "trend_penalty_m3", self.trend_penalty_m3, "a penalty of at least 0 m^3")
        _check(self.noise_threshold_m >= 0.0, "noise_threshold_m", self.noise_threshold_m, "a height of at least 0 m")
        if self.max_grade is not None:
            _check(0.0 < self.max_grade <= 1.0, "max_grade", self.max_grade, "a grade in (0, 1] (0.25 = 25 %)")


def _check(valid: bool, key: str, value: float, what: str) -> None:
    """Raise :class:`~optivelo.errors.InputError` for ``elevation.<key>`` unless ``valid`` (NaN is never valid)."""
    if not valid or not math.isfinite(value):
        raise InputError(f"elevation.{key}", f"must be {what}, got {value!r}")


@dataclass(frozen=True)
class ElevationReport:
    """What cleaning did to a profile.

    Attributes
    ----------
    raw_ascent_m, raw_descent_m : float
        Sums of the rises and of the falls between consecutive raw points [m].
    ascent_m, descent_m : float
        The same on the cleaned profile, between the course's grid points [m].
    outliers : int
        Raw points replaced by the Hampel filter.
    raw_max_grade : float
        Steepest absolute grade of the raw points interpolated linearly onto the
        course grid [-].
    max_grade : float
        Steepest absolute grade of the cleaned profile between grid points [-].
    limited_m : float
        Length of the grid steps whose grade was cut to the plausibility limit [m].
    noise_m : float
        The record's noise after the outliers (:func:`elevation_noise_m`) [m].
    trend_filtered : bool
        Whether the trend filter ran (the noise reached ``noise_threshold_m``).
    largest_change_m : float
        Largest difference between a raw point and the cleaned profile there [m].
    largest_change_at_m : float
        Where it is [m], on the course's distance axis.
    """

    raw_ascent_m: float
    raw_descent_m: float
    ascent_m: float
    descent_m: float
    outliers: int
    raw_max_grade: float
    max_grade: float
    limited_m: float
    noise_m: float = 0.0
    trend_filtered: bool = True
    largest_change_m: float = 0.0
    largest_change_at_m: float = 0.0

    def summary(self) -> str:
        """One line for a rider: ascent raw and cleaned, steepest grades, the largest change and where (m, %, km)."""
        filtered = "trend-filtered" if self.trend_filtered else "smooth, not trend-filtered"
        return (
            f"elevation cleaned: ascent {self.raw_ascent_m:.0f} m -> {self.ascent_m:.0f} m, "
            f"descent {self.raw_descent_m:.0f} m -> {self.descent_m:.0f} m; largest change "
            f"{self.largest_change_m:.1f} m at {self.largest_change_at_m / 1000.0:.2f} km; steepest grade "
            f"{100.0 * self.raw_max_grade:.1f} % -> {100.0 * self.max_grade:.1f} %; noise {self.noise_m:.2f} m "
            f"({filtered}); {self.outliers} outliers replaced, {self.limited_m:.0f} m cut to the grade limit"
        )

    def on_road(self, distance_m: FloatArray, road_m: FloatArray) -> ElevationReport:
        """The report with the place of the largest change moved from ``distance_m`` onto ``road_m`` [m]."""
        return replace(self, largest_change_at_m=float(np.interp(self.largest_change_at_m, distance_m, road_m)))


@dataclass(frozen=True)
class CleanedElevation:
    """A cleaned profile on a grid.

    Attributes
    ----------
    distance_m : ndarray
        The grid [m].
    elevation_m : ndarray
        The cleaned elevation at the grid points [m].
    report : ElevationReport
        Ascent before and after, outliers, steepest grades.
    """

    distance_m: FloatArray
    elevation_m: FloatArray
    report: ElevationReport


def total_ascent_m(elevation_m: ArrayLike) -> float:
    """Sum of the rises between consecutive points [m].

    Examples
    --------
    >>> total_ascent_m([100.0, 110.0, 105.0, 120.0])
    25.0
    """
    steps = np.diff(np.asarray(elevation_m, dtype=float))
    return float(steps[steps > 0.0].sum())


def total_descent_m(elevation_m: ArrayLike) -> float:
    """Sum of the falls between consecutive points [m], a positive number.

    Examples
    --------
    >>> total_descent_m([100.0, 110.0, 105.0, 120.0])
    5.0
    """
    return total_ascent_m(-np.asarray(elevation_m, dtype=float))


def hampel_filter(
    distance_m: ArrayLike,
    elevation_m: ArrayLike,
    window_m: float = 100.0,
    threshold: float = 3.0,
    min_deviation_m: float = 2.0,
) -> tuple[FloatArray, BoolArray]:
    """Replace outliers by the running median (a Hampel filter).

    The window holds the same number of points on either side of each point:
    as many as fit into half of ``window_m`` at the median spacing of the
    points, at most :data:`HAMPEL_MAX_HALF_WIDTH`. Near the ends the record is
    continued by odd reflection, which a steady climb follows. The windows are
    taken a chunk of points at a time: time and memory grow linearly with the points.

    Parameters
    ----------
    distance_m : array_like
        Distances of the points [m], increasing.
    elevation_m : array_like
        Elevations [m].
    window_m : float
        Width of the window [m]; narrower than two point spacings turns the filter off.
    threshold : float
        Outliers lie more than this many robust standard deviations
        (1.4826 median absolute deviations) from the median [-].
    min_deviation_m : float
        Outliers lie at least this far from the median [m].

    Returns
    -------
    elevation_m : ndarray
        The elevations with the outliers replaced [m].
    outliers : ndarray of bool
        Which points were replaced.
    """
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(elevation_m, dtype=float)
    spacing = float(np.median(np.diff(x))) if x.size > 1 else 0.0
    half = int(0.5 * window_m / spacing) if spacing > 0.0 else 0
    if half < 1 or h.size < 3:
        return h.copy(), np.zeros(h.shape, dtype=bool)
    half = min(half, h.size - 1, HAMPEL_MAX_HALF_WIDTH)
    windows = sliding_window_view(np.pad(h, half, mode="reflect", reflect_type="odd"), 2 * half + 1)
    median, scale = np.empty(h.size), np.empty(h.size)
    rows = max(1, _HAMPEL_CHUNK_VALUES // (2 * half + 1))
    for start in range(0, h.size, rows):
        chunk = windows[start : start + rows]
        median[start : start + rows] = np.median(chunk, axis=1)
        spread = np.abs(chunk - median[start : start + rows, None])
        scale[start : start + rows] = MAD_TO_STANDARD_DEVIATION * np.median(spread, axis=1)
    deviation = np.abs(h - median)
    outliers = (deviation > threshold * scale) & (deviation >= min_deviation_m)
    return np.where(outliers, median, h), outliers


def elevation_noise_m(distance_m: ArrayLike, elevation_m: ArrayLike) -> float:
    r"""Estimate the noise of a record [m]: the RMS departure of each point from its neighbours' chord.

    .. math:: r_i = \frac{h_i - (w_i h_{i-1} + (1 - w_i) h_{i+1})}{\sqrt{1 + w_i^2 + (1 - w_i)^2}},
       \qquad w_i = \frac{x_{i+1} - x_i}{x_{i+1} - x_{i-1}}

    A straight or gently curving road gives :math:`r_i \approx 0` (a grade
    changing by ``dg`` over a step ``D`` gives about ``D dg / 2``); independent
    errors of standard deviation :math:`\sigma` give an RMS of :math:`\sigma`.

    Parameters
    ----------
    distance_m : array_like
        Distances of the points [m], strictly increasing.
    elevation_m : array_like
        Elevations [m].

    Returns
    -------
    float
        The RMS of the ``r_i`` [m]; 0 for fewer than three points.

    Examples
    --------
    >>> x = np.arange(0.0, 1001.0, 10.0)
    >>> round(elevation_noise_m(x, 0.08 * x), 9)
    0.0
    """
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(elevation_m, dtype=float)
    if x.size < 3:
        return 0.0
    w = (x[2:] - x[1:-1]) / (x[2:] - x[:-2])
    chord = h[1:-1] - (w * h[:-2] + (1.0 - w) * h[2:])
    return float(np.sqrt(np.mean(chord**2 / (1.0 + w**2 + (1.0 - w) ** 2))))


def smooth_elevation(
    distance_m: ArrayLike, elevation_m: ArrayLike, grid_m: ArrayLike, smoothing_length_m: float = 50.0
) -> FloatArray:
    r"""Smooth a profile with a penalised cubic spline and sample it on a grid.

    .. math:: \lambda = \frac{(L / 2\pi)^4}{\bar{\Delta}}

    with ``L = smoothing_length_m`` and :math:`\bar\Delta` the mean spacing of
    the points, so that the spline halves undulations of wavelength ``L``
    (see the module's notes).

    Parameters
    ----------
    distance_m : array_like
        Distances of the points [m], strictly increasing.
    elevation_m : array_like
        Elevations [m].
    grid_m : array_like
        Where to sample the smoothed profile [m].
    smoothing_length_m : float
        Wavelength halved by the smoothing [m]; 0 (or fewer than five points)
        interpolates the points linearly instead.

    Returns
    -------
    ndarray
        The smoothed elevation at ``grid_m`` [m].
    """
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(elevation_m, dtype=float)
    grid = np.asarray(grid_m, dtype=float)
    if smoothing_length_m == 0.0 or x.size < _MIN_SPLINE_POINTS:
        return np.interp(grid, x, h)
    mean_spacing = (x[-1] - x[0]) / (x.size - 1)
    weights = np.gradient(x) / mean_spacing
    penalty = (smoothing_length_m / (2.0 * np.pi)) ** 4 / mean_spacing
    return _smoothing_spline(x, h, weights, penalty, np.clip(grid, x[0], x[-1]))


def _smoothing_spline(x: FloatArray, y: FloatArray, w: FloatArray, lam: float, at: FloatArray) -> FloatArray:
    r"""The natural cubic spline minimising :math:`\sum w_i (y_i - f(x_i))^2 + \lambda \int f''^2`, at ``at``.

    Reinsch's algorithm (Green & Silverman, *Nonparametric regression and
    generalized linear models*, 1994, sections 2.3 and 3.5): the second
    derivatives :math:`\gamma` at the inner knots solve the banded system
    :math:`(R + \lambda Q^T W^{-1} Q)\,\gamma = Q^T y`, the values are
    :math:`g = y - \lambda W^{-1} Q \gamma`, and the spline between knots is
    the cubic of those values and second derivatives. The same spline as
    scipy's ``make_smoothing_spline(x, y, w, lam)``, without its Python loop
    over the knots.
    """
    from scipy.linalg import solveh_banded  # here: scipy.linalg takes a while to load, and CSV courses are not cleaned

    h = np.diff(x)
    a, b, c = 1.0 / h[:-1], -1.0 / h[:-1] - 1.0 / h[1:], 1.0 / h[1:]  # column j of Q: rows j-1, j, j+1
    inverse = 1.0 / w
    bands = np.zeros((3, x.size - 2))  # R + lam Q^T W^-1 Q, upper banded storage
    bands[2] = (h[:-1] + h[1:]) / 3.0 + lam * (a**2 * inverse[:-2] + b**2 * inverse[1:-1] + c**2 * inverse[2:])
    bands[1, 1:] = h[1:-1] / 6.0 + lam * (b[:-1] * a[1:] * inverse[1:-2] + c[:-1] * b[1:] * inverse[2:-1])
    bands[0, 2:] = lam * c[:-2] * a[2:] * inverse[2:-2]
    inner = solveh_banded(bands, a * y[:-2] + b * y[1:-1] + c * y[2:])
    gamma = np.concatenate(([0.0], inner, [0.0]))
    q_gamma = np.zeros(x.size)  # Q gamma
    q_gamma[:-2] += a * inner
    q_gamma[1:-1] += b * inner
    q_gamma[2:] += c * inner
    g = y - lam * inverse * q_gamma
    i = np.clip(np.searchsorted(x, at, side="right") - 1, 0, x.size - 2)
    left, right, step = at - x[i], x[i + 1] - at, h[i]
    linear = (left * g[i + 1] + right * g[i]) / step
    return linear - left * right / 6.0 * ((1.0 + left / step) * gamma[i + 1] + (1.0 + right / step) * gamma[i])


def trend_filter(distance_m: ArrayLike, elevation_m: ArrayLike, penalty_m3: float = 1e5) -> FloatArray:
    r"""Fit constant grades joined at kinks: :math:`\ell_1` trend filtering on a uniform grid.

    Minimises :math:`\tfrac12 \|y - f\|^2 + \lambda \|D f\|_1` with ``D`` the
    second difference and :math:`\lambda = \kappa / \Delta^2`, by the
    primal-dual interior-point method of Kim et al. (2009) on the dual
    :math:`\min_z \tfrac12 \|D^T z\|^2 - y^T D^T z`, :math:`|z| \le \lambda`,
    whose solution gives :math:`f = y - D^T z`.

    Parameters
    ----------
    distance_m : array_like
        Uniform grid [m].
    elevation_m : array_like
        Elevations on the grid [m].
    penalty_m3 : float
        ``kappa`` [m^3] (see :class:`ElevationCleaning`).

    Returns
    -------
    ndarray
        The fitted elevations [m]; the data themselves on fewer than three points.

    Examples
    --------
    A flat, then a 10 % climb, with a zigzag of 0.3 m on top:

    >>> x = np.arange(0.0, 201.0, 10.0)
    >>> y = np.where(x < 100.0, 0.0, 0.1 * (x - 100.0)) + 0.3 * (-1.0) ** np.arange(x.size)
    >>> grade = np.diff(trend_filter(x, y, 100.0)) / 10.0
    >>> bool(np.allclose(grade[:8], 0.0, atol=0.005)), bool(np.allclose(grade[-8:], 0.1, atol=0.005))
    (True, True)
    """
    x = np.asarray(distance_m, dtype=float)
    y = np.asarray(elevation_m, dtype=float)
    if y.size < 3 or penalty_m3 == 0.0:
        return y.copy()
    step = (x[-1] - x[0]) / (x.size - 1)
    if not (np.all(np.isfinite(y)) and math.isfinite(step) and step > 0.0 and penalty_m3 > 0.0):
        raise InputError("elevation", "the trend filter needs finite elevations on an increasing grid")
    z = _trend_dual(_second_difference(y), penalty_m3 / step**2)
    return y - _second_difference_transposed(z)


def _second_difference(f: FloatArray) -> FloatArray:
    """``D f``: second differences [unit of f]."""
    return f[:-2] - 2.0 * f[1:-1] + f[2:]


def _second_difference_transposed(z: FloatArray) -> FloatArray:
    """``D^T z``."""
    out = np.zeros(z.size + 2)
    out[:-2] += z
    out[1:-1] -= 2.0 * z
    out[2:] += z
    return out


def _dot(a: FloatArray, b: FloatArray) -> float:
    """Scalar product (without BLAS, whose threads make short products slow on some machines)."""
    return float(np.sum(a * b))


def _trend_dual(dy: FloatArray, bound: float) -> FloatArray:
    """Solve the dual of trend filtering, ``min 1/2 |D^T z|^2 - dy.z`` with ``|z| <= bound``, by a primal-dual method.

    The algorithm and its constants are those of Kim et al. (2009), section 6
    (their ``l1tf``): barrier parameter raised by ``MU = 2`` after good steps,
    backtracking with ``ALPHA = 0.01``, ``BETA = 0.5`` on the residual norm.
    Should a Newton system lose its positive definiteness to rounding (an extreme
    record), the last iterate -- feasible, ``|z| < bound`` -- is kept.

    ``D D^T``, the same in every iteration, is factored once (LAPACK's ``pbtrf``) and
    its solves are ``pbtrs`` on the factor: what ``solveh_banded`` (``pbsv``) does
    each time, so the same numbers.
    """
    from scipy.linalg import cho_solve_banded, cholesky_banded, solveh_banded  # here: scipy.linalg takes a while

    m = dy.size
    gram = np.zeros((3, m))  # D D^T in upper banded storage: 1, -4, 6
    gram[0, 2:], gram[1, 1:], gram[2] = 1.0, -4.0, 6.0
    gram_factor = (cholesky_banded(gram), False)
    z, mu1, mu2 = np.zeros(m), np.ones(m), np.ones(m)
    t, step = 1e-10, np.inf
    for _ in range(_TREND_MAX_ITERATIONS):
        dtz = _second_difference_transposed(z)
        ddtz = _second_difference(dtz)
        w = dy - (mu1 - mu2)
        primal = min(
            0.5 * _dot(w, cho_solve_banded(gram_factor, w)) + bound * float(np.abs(w).sum()),
            0.5 * _dot(dtz, dtz) + bound * float(np.abs(dy - ddtz).sum()),
        )
        gap = primal - (-0.5 * _dot(dtz, dtz) + _dot(dy, z))
        if gap <= _TREND_TOLERANCE_M2 * m:
            break
        if step >= 0.2:
            t = max(4.0 * m / gap, 1.2 * t)
        f1, f2 = z - bound, -z - bound
        system = gram.copy()
        system[2] -= mu1 / f1 + mu2 / f2
        try:
            dz = solveh_banded(system, dy - ddtz + (1.0 / t) / f1 - (1.0 / t) / f2)
        except (np.linalg.LinAlgError, ValueError):
            break
        dmu1 = -(mu1 + (1.0 / t + dz * mu1) / f1)
        dmu2 = -(mu2 + (1.0 / t - dz * mu2) / f2)
        step = min(1.0, _fraction_to_boundary(mu1, dmu1), _fraction_to_boundary(mu2, dmu2))
        step, (z, mu1, mu2) = _backtrack(dy, (z, mu1, mu2), (dz, dmu1, dmu2), step, bound, t)
    return z


def _backtrack(
    dy: FloatArray,
    point: tuple[FloatArray, FloatArray, FloatArray],
    direction: tuple[FloatArray, FloatArray, FloatArray],
    step: float,
    bound: float,
    t: float,
) -> tuple[float, tuple[FloatArray, FloatArray, FloatArray]]:
    """Halve the step until the point stays strictly feasible and the residual falls enough; give step and point."""
    residual = _trend_residual(dy, *point, bound, t)
    trial = point
    for _ in range(_TREND_MAX_BACKTRACKS):
        trial = (point[0] + step * direction[0], point[1] + step * direction[1], point[2] + step * direction[2])
        inside = float(np.max(np.abs(trial[0]))) < bound
        if inside and _trend_residual(dy, *trial, bound, t) <= (1.0 - 0.01 * step) * residual:
            return step, trial
        step *= 0.5
    return step, point


def _fraction_to_boundary(value: FloatArray, change: FloatArray) -> float:
    """The largest step (times 0.99) keeping the positive ``value`` positive along ``change``."""
    shrinking = change < 0.0
    return 0.99 * float(np.min(-value[shrinking] / change[shrinking])) if np.any(shrinking) else 1.0


def _trend_residual(dy: FloatArray, z: FloatArray, mu1: FloatArray, mu2: FloatArray, bound: float, t: float) -> float:
    """Norm of the primal-dual residual (dual feasibility and centrality) of the trend filter's dual."""
    dual = _second_difference(_second_difference_transposed(z)) - dy + mu1 - mu2
    centre1 = mu1 * (bound - z) - 1.0 / t
    centre2 = mu2 * (bound + z) - 1.0 / t
    return float(np.sqrt(_dot(dual, dual) + _dot(centre1, centre1) + _dot(centre2, centre2)))


def limit_grade(distance_m: ArrayLike, elevation_m: ArrayLike, max_grade: float) -> tuple[FloatArray, BoolArray]:
    """Cut grades steeper than ``max_grade`` and pass the height on to the nearest steps with room.

    Each step steeper than the limit is cut to it; half of the rise (or fall)
    it loses is passed on forwards and half backwards, step by step, each step
    taking what fits below the limit. A cut climb so grows longer at the
    limiting grade until it has gained its height, and the elevations further
    away stay as they were. What neither direction can take (a course too steep
    for the limit as a whole) is dropped.

    Parameters
    ----------
    distance_m : array_like
        Grid [m], strictly increasing.
    elevation_m : array_like
        Elevations on the grid [m].
    max_grade : float
        Largest absolute grade [-].

    Returns
    -------
    elevation_m : ndarray
        The limited profile [m].
    limited : ndarray of bool
        Per grid step, whether its grade was changed.

    Examples
    --------
    >>> x = np.arange(0.0, 101.0, 10.0)
    >>> h = np.array([0, 0, 0, 0, 0, 10, 10, 10, 10, 10, 10], dtype=float)
    >>> limited, changed = limit_grade(x, h, 0.25)
    >>> np.diff(limited).round(3).tolist()
    [0.0, 0.0, 1.25, 2.5, 2.5, 2.5, 1.25, 0.0, 0.0, 0.0]
    """
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(elevation_m, dtype=float)
    steps = np.diff(x)
    original = np.diff(h)
    room = max_grade * steps
    kept = np.clip(original, -room, room)
    half = (0.5 * (original - kept)).tolist()
    rise, limits = kept.tolist(), room.tolist()
    leftover = _pass_on(rise, limits, half, range(len(rise)), 0.0)
    leftover = _pass_on(rise, limits, half, range(len(rise) - 1, -1, -1), leftover)
    _pass_on(rise, limits, [0.0] * len(rise), range(len(rise)), leftover)
    new = np.asarray(rise)
    limited = np.abs(new - original) > _GRADE_SLACK * steps
    return np.concatenate(([h[0]], h[0] + np.cumsum(new))), limited


def _pass_on(rise: list[float], room: list[float], excess: list[float], order: range, carry: float) -> float:
    """Carry excess rises along the steps in ``order``, each step taking what fits in its room; return what is left.

    ``rise`` is changed in place; ``excess`` holds what each step adds to the carry
    as it is passed [m].
    """
    for i in order:
        total = rise[i] + carry + excess[i]
        rise[i] = min(max(total, -room[i]), room[i])
        carry = total - rise[i]
    return carry


def clean_elevation(
    distance_m: ArrayLike,
    elevation_m: ArrayLike,
    grid_m: ArrayLike,
    settings: ElevationCleaning | None = None,
) -> CleanedElevation:
    """Clean a recorded profile onto a grid: outliers, resampling, trend filter, grade limit.

    Parameters
    ----------
    distance_m : array_like
        Distances of the raw points [m], strictly increasing.
    elevation_m : array_like
        Raw elevations [m], finite.
    grid_m : array_like
        The course grid [m], uniform, within the points' distances.
    settings : ElevationCleaning, optional
        The filters' parameters; the defaults of :class:`ElevationCleaning` when omitted.

    Returns
    -------
    CleanedElevation
        The profile on the grid and a report (ascent before and after).
    """
    settings = ElevationCleaning() if settings is None else settings
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(elevation_m, dtype=float)
    grid = np.asarray(grid_m, dtype=float)
    despiked, outliers = hampel_filter(
        x, h, settings.outlier_window_m, settings.outlier_threshold, settings.outlier_min_deviation_m
    )
    noise = elevation_noise_m(x, despiked)
    filtered = noise >= settings.noise_threshold_m
    smooth = smooth_elevation(x, despiked, grid, settings.smoothing_length_m)
    if filtered:
        smooth = trend_filter(grid, smooth, settings.trend_penalty_m3)
    limited = np.zeros(grid.size - 1, dtype=bool)
    if settings.max_grade is not None:
        smooth, limited = limit_grade(grid, smooth, settings.max_grade)
    steps = np.diff(grid)
    change = np.abs(h - np.interp(x, grid, smooth))
    largest = int(np.argmax(change))
    report = ElevationReport(
        raw_ascent_m=total_ascent_m(h),
        raw_descent_m=total_descent_m(h),
        ascent_m=total_ascent_m(smooth),
        descent_m=total_descent_m(smooth),
        outliers=int(outliers.sum()),
        raw_max_grade=_max_grade(grid, np.interp(grid, x, h)),
        max_grade=_max_grade(grid, smooth),
        limited_m=float(steps[limited].sum()),
        noise_m=noise,
        trend_filtered=filtered,
        largest_change_m=float(change[largest]),
        largest_change_at_m=float(x[largest]),
    )
    return CleanedElevation(grid, smooth, report)


def _max_grade(grid_m: FloatArray, elevation_m: FloatArray) -> float:
    """Steepest absolute grade between consecutive grid points [-]."""
    return float(np.max(np.abs(np.diff(elevation_m) / np.diff(grid_m)), initial=0.0))
