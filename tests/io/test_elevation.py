"""Cleaning GPS elevation: synthetic climbs under GPS-like noise, outliers, the grade limit."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from optivelo import InputError
from optivelo.io.elevation import (
    ElevationCleaning,
    clean_elevation,
    hampel_filter,
    limit_grade,
    smooth_elevation,
    total_ascent_m,
    total_descent_m,
    trend_filter,
)

# (length [m], grade [-]): climbs of 3 km at 6 %, 1.5 km at 4 %, 800 m at 10 %, with descents and flats between
CLIMBS = [(2000, 0.0), (3000, 0.06), (1000, 0.0), (2000, -0.08), (1500, 0.04), (1500, -0.02), (800, 0.10),
          (2200, -0.05), (1000, 0.0)]  # fmt: skip
KNOTS_M = np.concatenate(([0.0], np.cumsum([length for length, _ in CLIMBS])))
KNOT_ELEVATIONS_M = 300.0 + np.concatenate(([0.0], np.cumsum([length * grade for length, grade in CLIMBS])))
TRUE_ASCENT_M = 320.0


def gps_like_record(seed: int, sigma_m: float = 4.0, correlation_m: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Points every 5-15 m with GPS-like elevation errors.

    Correlated noise of standard deviation ``sigma_m`` (a first-order autoregression
    over ``correlation_m``, as the residuals of the bundled GPX track show), plus
    spikes of 10-30 m at 1 % of the points (lost fixes).
    """
    rng = np.random.default_rng(seed)
    x = np.concatenate(([0.0], np.cumsum(rng.uniform(5.0, 15.0, int(KNOTS_M[-1] / 10.0)))))
    x = np.append(x[x < KNOTS_M[-1]], KNOTS_M[-1])
    decay = np.exp(-np.diff(x, prepend=0.0) / correlation_m)
    noise = np.empty(x.size)
    noise[0] = rng.normal(0.0, sigma_m)
    for i in range(1, x.size):
        noise[i] = decay[i] * noise[i - 1] + np.sqrt(1.0 - decay[i] ** 2) * rng.normal(0.0, sigma_m)
    spikes = rng.random(x.size) < 0.01
    noise[spikes] += rng.choice([-1.0, 1.0], spikes.sum()) * rng.uniform(10.0, 30.0, spikes.sum())
    return x, np.interp(x, KNOTS_M, KNOT_ELEVATIONS_M) + noise


def climb_grades(grid: np.ndarray, elevation: np.ndarray) -> tuple[list[float], list[float]]:
    """Per sloping stretch: the true grade and the cleaned profile's mean grade away from its ends (300 m in)."""
    true, measured = [], []
    for (length, grade), start in zip(CLIMBS, KNOTS_M[:-1], strict=True):
        if grade == 0.0:
            continue
        inset = min(300.0, length / 4.0)
        i, j = np.searchsorted(grid, [start + inset, start + length - inset])
        true.append(grade)
        measured.append(float((elevation[j] - elevation[i]) / (grid[j] - grid[i])))
    return true, measured


@pytest.mark.parametrize("seed", range(4))
def test_synthetic_climbs_recover_ascent_and_grades(seed: int) -> None:
    x, h = gps_like_record(seed)
    grid = np.linspace(0.0, KNOTS_M[-1], 1501)
    cleaned = clean_elevation(x, h, grid)
    report = cleaned.report
    assert report.raw_ascent_m > 3.0 * TRUE_ASCENT_M  # what the noise makes of it
    assert report.ascent_m == pytest.approx(TRUE_ASCENT_M, rel=0.10)
    true, measured = climb_grades(grid, cleaned.elevation_m)
    assert_allclose(measured, true, atol=0.01)
    assert report.max_grade < 0.15
    assert report.outliers > 0


def test_ascent_does_not_depend_on_the_grid_step() -> None:
    x, h = gps_like_record(7)
    ascents = [clean_elevation(x, h, np.arange(0.0, KNOTS_M[-1] + 1.0, step)).report.ascent_m for step in (5, 10, 20)]
    assert max(ascents) - min(ascents) < 0.03 * TRUE_ASCENT_M


def test_a_clean_profile_is_kept() -> None:
    grid = np.arange(0.0, KNOTS_M[-1] + 1.0, 10.0)
    exact = np.interp(grid, KNOTS_M, KNOT_ELEVATIONS_M)
    cleaned = clean_elevation(grid, exact, grid)
    assert cleaned.report.outliers == 0
    assert cleaned.report.ascent_m == pytest.approx(TRUE_ASCENT_M, rel=0.03)  # kinks shrink a little
    assert np.max(np.abs(cleaned.elevation_m - exact)) < 3.0  # the corners are rounded a little


def test_hampel_replaces_a_spike_not_a_climb() -> None:
    x = np.arange(0.0, 1000.0, 10.0)
    h = 0.08 * x
    h[40] += 25.0
    filtered, outliers = hampel_filter(x, h)
    assert np.flatnonzero(outliers).tolist() == [40]
    assert_allclose(np.delete(filtered, 40), np.delete(0.08 * x, 40))
    assert filtered[40] == pytest.approx(0.08 * x[40], abs=1.0)  # the running median, one rank off with the spike


def test_trend_filter_fits_constant_grades() -> None:
    x = np.arange(0.0, 2001.0, 10.0)
    truth = np.interp(x, [0.0, 800.0, 2000.0], [0.0, 40.0, 16.0])
    zigzag = 0.5 * (-1.0) ** np.arange(x.size)
    fitted = trend_filter(x, truth + zigzag, 1e4)
    grade = np.diff(fitted) / 10.0
    assert_allclose(grade[10:70], 0.05, atol=2e-3)
    assert_allclose(grade[90:190], -0.02, atol=2e-3)


def test_grade_limit_keeps_the_height_of_a_wall() -> None:
    x = np.arange(0.0, 1001.0, 10.0)
    h = np.where(x < 500.0, 0.0, 40.0)  # a 40 m step: a GPS jump
    limited, changed = limit_grade(x, h, 0.25)
    assert np.max(np.abs(np.diff(limited) / 10.0)) <= 0.25 + 1e-12
    assert limited[0] == 0.0
    assert limited[-1] == pytest.approx(40.0)
    assert changed.sum() == 17  # 40 m at 25 % take 16 steps: the step itself and 8 on either side


def test_grade_limit_too_strict_for_the_whole_course_cuts() -> None:
    x = np.arange(0.0, 101.0, 10.0)
    limited, _ = limit_grade(x, 0.5 * x, 0.25)
    assert_allclose(np.diff(limited) / 10.0, 0.25)


def test_ascent_and_descent() -> None:
    assert total_ascent_m([0.0, 5.0, 3.0, 10.0]) == 12.0
    assert total_descent_m([0.0, 5.0, 3.0, 10.0]) == 2.0


@pytest.mark.parametrize(
    ("key", "value"),
    [("outlier_window_m", -1.0), ("outlier_threshold", 0.0), ("smoothing_length_m", float("nan")),
     ("trend_penalty_m3", -5.0), ("max_grade", 0.0), ("max_grade", 1.5)],
)  # fmt: skip
def test_bad_settings_name_the_key(key: str, value: float) -> None:
    with pytest.raises(InputError, match=f"elevation.{key}"):
        ElevationCleaning(**{key: value})


@pytest.mark.parametrize("points", [5, 6, 40, 3000])
def test_the_smoothing_spline_is_scipys(points: int) -> None:
    """Reinsch's banded solve gives the spline scipy's B-spline construction gives, on uneven spacings."""
    from scipy.interpolate import make_smoothing_spline

    rng = np.random.default_rng(points)
    x = np.cumsum(rng.uniform(1.0, 15.0, points))
    y = 200.0 + np.cumsum(rng.normal(0.0, 1.0, points))
    grid = np.linspace(x[0] - 5.0, x[-1] + 5.0, 3 * points)
    mean_spacing = (x[-1] - x[0]) / (points - 1)
    expected = make_smoothing_spline(
        x, y, w=np.gradient(x) / mean_spacing, lam=(50.0 / (2.0 * np.pi)) ** 4 / mean_spacing
    )(np.clip(grid, x[0], x[-1]))
    assert_allclose(smooth_elevation(x, y, grid, 50.0), expected, rtol=0.0, atol=1e-9)
