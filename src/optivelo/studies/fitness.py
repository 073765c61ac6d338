r"""The rider's critical power and W' from recorded rides: mean-maximal power and the two-parameter model.

The mean-maximal power curve :math:`\bar P(t)` of a set of rides is, for every
duration :math:`t` of whole seconds, the highest average power held over any
:math:`t` seconds of any ride (:func:`mean_maximal_power`). The rides are put on
a 1 Hz grid first: a sample holds its power until the next one (the recording's
"smart" 1 s sampling); a gap longer than :data:`MAX_GAP_S` (a pause, a dropout)
counts as zero power, as GoldenCheetah counts it, so that no effort is stitched
across a stop; missing power is zero.

The two-parameter critical-power model of Monod and Scherrer [1]_ says the work
a rider can do in a maximal effort of duration :math:`t` is

.. math:: W(t) = \bar P(t)\, t = W' + CP\, t,

a straight line in work against time (the "linear work-time" form of Hill [2]_).
It holds for efforts of about 2 to 20 minutes; :func:`fit_critical_power` fits
it over ``[min_duration_s, max_duration_s]`` (default 120 s to 1200 s) by
ordinary least squares of work against time.

Not every duration of a ride is ridden to the limit: a window a little longer
than a hard effort holds that effort and some recovery, and lies below the
rider's line. A regression through such points would bend the line down. The
fit therefore uses only the durations on the *upper concave hull* of the
work-time points in the window (a rider's maximal efforts all lie on the line,
every other point lies below it; for a curve of best efforts that is already
concave, the hull is the whole curve). The 95 % intervals are those of the
regression: the estimates plus or minus Student's ``t`` quantile (``n - 2``
degrees of freedom) times their standard errors from the covariance
:math:`s^2 (X^T X)^{-1}`. The hull points are efforts, not independent
measurements, so the interval states the scatter about the line, not the
uncertainty of a test protocol.

References
----------
.. [1] H. Monod, J. Scherrer, "The work capacity of a synergic muscular group",
   Ergonomics 8, 329-338, 1965. https://doi.org/10.1080/00140136508930810
.. [2] D. W. Hill, "The critical power concept: a review", Sports Med. 16,
   237-254, 1993. https://doi.org/10.2165/00007256-199316040-00003
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optivelo.arrays import FloatArray
from optivelo.errors import InfeasibleError, InputError

__all__ = [
    "MAX_GAP_S",
    "CriticalPowerFit",
    "fit_critical_power",
    "mean_maximal_power",
    "plot_fitness",
    "power_at_1hz",
]

MAX_GAP_S = 10.0
"""A gap between samples longer than this [s] is a pause: zero power, not the last sample held."""

MIN_FIT_POINTS = 3
"""Fewest hull durations a fit needs (two give a line but no residual, hence no interval)."""


@dataclass(frozen=True)
class CriticalPowerFit:
    """The two-parameter model fitted to a mean-maximal power curve.

    Attributes
    ----------
    critical_power_w : float
        CP, the slope of work against time [W].
    w_prime_j : float
        W', the intercept of work against time [J].
    critical_power_interval_w, w_prime_interval_j : tuple of float
        95 % intervals of the regression [W], [J].
    duration_s : ndarray
        Every duration of the curve, 1 s up to the longest ride [s].
    power_w : ndarray
        The mean-maximal power at each duration [W].
    fit_duration_s : ndarray
        The durations the line was fitted to (the hull points in the window) [s].
    residual_w : ndarray
        Curve minus model at the fitted durations [W].
    window_s : tuple of float
        The window asked for, ``(min_duration_s, max_duration_s)`` [s].
    """

    critical_power_w: float
    w_prime_j: float
    critical_power_interval_w: tuple[float, float]
    w_prime_interval_j: tuple[float, float]
    duration_s: FloatArray
    power_w: FloatArray
    fit_duration_s: FloatArray
    residual_w: FloatArray
    window_s: tuple[float, float]

    @property
    def bounds_s(self) -> tuple[float, float]:
        """The shortest and the longest duration the fit used [s]."""
        return float(self.fit_duration_s[0]), float(self.fit_duration_s[-1])

    @property
    def residual_rms_w(self) -> float:
        """Root-mean-square residual of the fitted durations [W]."""
        return float(np.sqrt(np.mean(self.residual_w**2)))

    def model_power_w(self, duration_s: ArrayLike) -> FloatArray:
        """The model's power ``CP + W' / t`` at durations ``t`` [s], in W."""
        return self.critical_power_w + self.w_prime_j / np.asarray(duration_s, dtype=float)

    def to_dict(self, curve: bool = True) -> dict[str, object]:
        """The fit as JSON-ready data (keys ``critical_power_w`` and ``w_prime_j``, SI units).

        Parameters
        ----------
        curve : bool
            Whether to include the mean-maximal power curve.
        """
        data: dict[str, object] = {
            "critical_power_w": self.critical_power_w,
            "w_prime_j": self.w_prime_j,
            "critical_power_interval_w": list(self.critical_power_interval_w),
            "w_prime_interval_j": list(self.w_prime_interval_j),
            "fit_window_s": list(self.window_s),
            "fit_bounds_s": list(self.bounds_s),
            "fit_duration_s": self.fit_duration_s.tolist(),
            "fit_residual_w": self.residual_w.tolist(),
            "residual_rms_w": self.residual_rms_w,
        }
        if curve:
            data["mean_maximal_power"] = {"duration_s": self.duration_s.tolist(), "power_w": self.power_w.tolist()}
        return data


def power_at_1hz(time_s: ArrayLike, power_w: ArrayLike, max_gap_s: float = MAX_GAP_S) -> FloatArray:
    """The power of a ride on a 1 Hz grid from its first sample to its last.

    Parameters
    ----------
    time_s : array_like
        Sample times [s], increasing.
    power_w : array_like
        Power at each sample [W]; NaN where none was recorded (taken as zero).
    max_gap_s : float
        A sample holds its power for at most this long [s]; beyond, the power is zero.

    Returns
    -------
    ndarray
        Power at ``time_s[0] + 0, 1, 2, …`` seconds [W].

    Examples
    --------
    >>> power_at_1hz([0.0, 1.0, 2.0, 40.0], [100.0, 200.0, 300.0, 400.0])[[1, 11, 12, 40]].tolist()
    [200.0, 300.0, 0.0, 400.0]
    """
    time = np.asarray(time_s, dtype=float)
    power = np.nan_to_num(np.asarray(power_w, dtype=float), nan=0.0)
    grid = time[0] + np.arange(math.floor(time[-1] - time[0]) + 1, dtype=float)
    last = np.searchsorted(time, grid, side="right") - 1
    held = power[last]
    held[grid - time[last] >= max_gap_s] = 0.0
    return np.maximum(held, 0.0)


def mean_maximal_power(rides_power_w: Sequence[FloatArray]) -> FloatArray:
    """The mean-maximal power of 1 Hz rides: the best average over every duration of 1 s, 2 s, and on.

    Parameters
    ----------
    rides_power_w : sequence of ndarray
        Each ride's power on a 1 Hz grid [W] (see :func:`power_at_1hz`).

    Returns
    -------
    ndarray
        Element ``k`` is the best mean power over ``k + 1`` seconds in any ride [W];
        as long as the longest ride.

    Examples
    --------
    >>> mean_maximal_power([np.array([100.0, 300.0, 200.0])]).tolist()
    [300.0, 250.0, 200.0]
    """
    longest = max(ride.size for ride in rides_power_w)
    best = np.zeros(longest)
    for ride in rides_power_w:
        work = np.concatenate([[0.0], np.cumsum(ride)])
        for length in range(1, ride.size + 1):
            best[length - 1] = max(best[length - 1], float(np.max(work[length:] - work[:-length])) / length)
    return best


def fit_critical_power(
    power_w: ArrayLike, min_duration_s: float = 120.0, max_duration_s: float = 1200.0
) -> CriticalPowerFit:
    """Fit ``W(t) = W' + CP t`` to the upper hull of a mean-maximal curve's work in a window of durations.

    Parameters
    ----------
    power_w : array_like
        The mean-maximal power at 1 s, 2 s, … [W] (:func:`mean_maximal_power`).
    min_duration_s, max_duration_s : float
        The window of durations the model is fitted over [s].

    Raises
    ------
    InputError
        For a window that is not ``0 < min < max``.
    InfeasibleError
        When the curve is shorter than the window (no ride lasts ``max_duration_s``),
        has fewer than :data:`MIN_FIT_POINTS` hull points in the window, or the fit
        gives a CP or W' that is not positive (no hard effort in the window).
    """
    if not 0.0 < min_duration_s < max_duration_s:
        raise InputError("fit window", f"needs 0 < min < max duration, got {min_duration_s} s to {max_duration_s} s")
    curve = np.asarray(power_w, dtype=float)
    if curve.size < max_duration_s:
        raise InfeasibleError(
            f"the longest ride is {curve.size} s, shorter than the fit window's {max_duration_s:.0f} s; "
            "give rides that long or a shorter window"
        )
    duration = np.arange(1, curve.size + 1, dtype=float)
    inside = (duration >= min_duration_s) & (duration <= max_duration_s)
    hull = _upper_hull(duration[inside], curve[inside] * duration[inside])
    time = duration[inside][hull]
    if time.size < MIN_FIT_POINTS:
        raise InfeasibleError(
            f"the rides give {time.size} maximal efforts between {min_duration_s:.0f} s and {max_duration_s:.0f} s; "
            f"the two-parameter fit needs at least {MIN_FIT_POINTS}"
        )
    work = curve[inside][hull] * time
    design = np.column_stack([np.ones_like(time), time])
    coefficients, *_ = np.linalg.lstsq(design, work, rcond=None)
    w_prime, cp = (float(value) for value in coefficients)
    if cp <= 0.0 or w_prime <= 0.0:
        raise InfeasibleError(
            f"the fit gives CP {cp:.0f} W and W' {w_prime:.0f} J: no hard effort in the window; "
            "the rides hold no maximal efforts of 2 to 20 minutes"
        )
    residual_work = work - design @ coefficients
    dof = time.size - 2
    variance = float(residual_work @ residual_work) / dof
    covariance = variance * np.linalg.inv(design.T @ design)
    from scipy.stats import t as student_t

    half = float(student_t.ppf(0.975, dof)) * np.sqrt(np.diag(covariance))
    return CriticalPowerFit(
        critical_power_w=cp,
        w_prime_j=w_prime,
        critical_power_interval_w=(cp - float(half[1]), cp + float(half[1])),
        w_prime_interval_j=(w_prime - float(half[0]), w_prime + float(half[0])),
        duration_s=duration,
        power_w=curve,
        fit_duration_s=time,
        residual_w=residual_work / time,
        window_s=(float(min_duration_s), float(max_duration_s)),
    )


def _upper_hull(x: FloatArray, y: FloatArray) -> NDArray[np.intp]:
    """Indices of the points on the upper concave hull of ``(x, y)``, ``x`` increasing (Andrew's monotone chain)."""
    hull: list[int] = []
    for index in range(x.size):
        while len(hull) >= 2:
            first, second = hull[-2], hull[-1]
            cross = (x[second] - x[first]) * (y[index] - y[first]) - (y[second] - y[first]) * (x[index] - x[first])
            if cross <= 0.0:  # a right turn or collinear: the middle point stays
                break
            hull.pop()
        hull.append(index)
    return np.asarray(hull, dtype=np.intp)


def plot_fitness(fit: CriticalPowerFit, path: str | os.PathLike[str]) -> None:
    """Draw the mean-maximal power curve, the fitted durations and the model ``CP + W' / t`` into an image.

    Parameters
    ----------
    fit : CriticalPowerFit
        What :func:`fit_critical_power` returned.
    path : str or path-like
        The image file (PNG); written atomically.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from optivelo.ride.plan import write_atomically

    figure = Figure(figsize=(8.0, 4.8), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.semilogx(fit.duration_s, fit.power_w, color="0.3", label="mean-maximal power of the rides")
    model = np.geomspace(60.0, max(fit.duration_s[-1], fit.window_s[1]), 200)
    axes.semilogx(model, fit.model_power_w(model), color="tab:red",
                  label=f"CP {fit.critical_power_w:.0f} W + W' {fit.w_prime_j / 1000:.1f} kJ / t")  # fmt: skip
    axes.plot(fit.fit_duration_s, fit.model_power_w(fit.fit_duration_s) + fit.residual_w, "o", color="tab:red",
              markerfacecolor="none", label="durations fitted")  # fmt: skip
    axes.axvspan(*fit.window_s, color="tab:red", alpha=0.07, label="fit window")
    axes.axhline(fit.critical_power_w, color="tab:red", linestyle=":", linewidth=0.8)
    axes.set_xlabel("duration [s]")
    axes.set_ylabel("power [W]")
    axes.set_ylim(0.0, float(np.max(fit.power_w)) * 1.05)
    axes.legend()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    write_atomically(path, buffer.getvalue())
