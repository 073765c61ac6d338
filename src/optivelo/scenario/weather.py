"""Plan a course in a forecast's weather: the wind and the air met at each point's time of passage.

The weather a rider meets at a point depends on when the rider gets there, and
that on the plan, which depends on the weather. :func:`plan_in_weather` finds
the fixed point by iterating: passage times (at first the start time
everywhere) give the weather along the course (:meth:`~optivelo.io.weather.Forecast.along`),
the weather gives the wind's tail and cross components at riding height from
the course's heading (:func:`~optivelo.io.weather.wind_at_height_mps`,
:func:`~optivelo.model.wind.wind_components_mps`) and the air density
(:func:`~optivelo.io.weather.air_density_along`), the problem built with them is
solved, and its plan gives new passage times. The iteration stops when no
passage time moves by more than ``tolerance_s`` (1 s); after ``max_iterations``
(8) it stops anyway and says so in the result: the plan returned is then the
last one, verified for the weather it was solved in.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.io.courses import ImportedCourse
from optivelo.io.weather import (
    DEFAULT_RIDING_HEIGHT_M,
    DEFAULT_ROUGHNESS_M,
    Forecast,
    RouteWeather,
    air_density_along,
    fetch_forecast,
    parse_start_time,
    read_forecast,
    wind_at_height_mps,
)
from optivelo.model.course import Course
from optivelo.model.fields import Field
from optivelo.model.problem import Objective, Problem
from optivelo.model.wind import Wind, wind_components_mps
from optivelo.ride.plan import Plan
from optivelo.scenario.planning import build_problem

__all__ = [
    "FORECAST_SPACING_M",
    "CourseWeather",
    "WeatherPlan",
    "course_weather",
    "plan_course_in_weather",
    "plan_in_weather",
]

FORECAST_SPACING_M = 10_000.0
"""Distance between the locations a fetched forecast is asked for along the route [m] (at most 10 locations)."""

Builder = Callable[["CourseWeather"], Problem]
"""Builds the problem for the weather along the course."""
Solver = Callable[[Problem], Plan]


@dataclass(frozen=True)
class CourseWeather:
    """The weather on the course's grid at given passage times.

    Attributes
    ----------
    wind : Wind
        Tail and cross components at riding height as fields of distance.
    air_density_kg_per_m3 : Field
        The air density on the road.
    weather : RouteWeather
        The forecast's values at the grid points (10 m wind, grid height).
    time_s : ndarray
        The passage times used, Unix seconds [s].
    """

    wind: Wind
    air_density_kg_per_m3: Field
    weather: RouteWeather
    time_s: FloatArray


@dataclass(frozen=True)
class WeatherPlan:
    """A plan in a forecast's weather, and how the iteration on the passage times went.

    Attributes
    ----------
    plan : Plan
        The last plan.
    weather : CourseWeather
        The weather it was solved in.
    iterations : int
        How many plans were solved.
    converged : bool
        Whether the last plan's passage times agree with those its weather was taken at.
    change_s : float
        The largest change of a passage time in the last iteration [s].
    """

    plan: Plan
    weather: CourseWeather
    iterations: int
    converged: bool
    change_s: float

    def summary(self) -> str:
        """One line: the weather's range along the course and the iteration."""
        w = self.weather.weather
        tail = self.plan.profile["wind_tail_mps"] * 3.6
        state = "converged" if self.converged else "NOT converged (stopped)"
        return (
            f"forecast wind {w.wind_speed_mps.min() * 3.6:.0f} to {w.wind_speed_mps.max() * 3.6:.0f} km/h at 10 m, "
            f"tail component at riding height {tail.min():+.1f} to {tail.max():+.1f} km/h; "
            f"air {self.weather.air_density_kg_per_m3(self.plan.profile['distance_m']).mean():.3f} kg/m³; "
            f"passage times {state} after {self.iterations} plans (last change {self.change_s:.2f} s)"
        )


def course_weather(
    course: Course,
    forecast: Forecast,
    time_s: FloatArray,
    height_m: float = DEFAULT_RIDING_HEIGHT_M,
    roughness_m: float = DEFAULT_ROUGHNESS_M,
) -> CourseWeather:
    """The wind and the air density on a course's grid at passage times.

    Parameters
    ----------
    course : Course
        The course; it needs a heading, and positions (``latitude_deg`` and
        ``longitude_deg`` columns on its grid) unless the forecast has one location.
    forecast : Forecast
        The forecast.
    time_s : ndarray
        Passage time at each grid point, Unix seconds [s].
    height_m, roughness_m : float
        Riding height and roughness length of the wind profile [m].

    Raises
    ------
    InputError
        For a course without heading, or without positions for a forecast of several locations.
    """
    x = course.distance_m
    if course.heading_deg is None:
        raise InputError("--weather", "the course has no heading; the wind needs a course with positions")
    if "latitude_deg" in course.columns and course.columns["latitude_deg"].shape == x.shape:
        latitude, longitude = course.columns["latitude_deg"], course.columns["longitude_deg"]
    elif len(forecast.points) == 1:
        point = forecast.points[0]
        latitude, longitude = np.full(x.shape, point.latitude_deg), np.full(x.shape, point.longitude_deg)
    else:
        raise InputError("--weather", "a forecast of several locations needs a course with positions (GPX, FIT, TCX)")
    weather = forecast.along(latitude, longitude, time_s)
    speed = wind_at_height_mps(weather.wind_speed_mps, height_m, roughness_m)
    tail, cross = wind_components_mps(speed, weather.wind_from_deg, course.heading_deg(x))
    density = air_density_along(weather, course.elevation_m(x))
    wind = Wind.components_along(Field.from_samples(x, tail), Field.from_samples(x, cross))
    return CourseWeather(wind, Field.from_samples(x, density), weather, np.asarray(time_s, dtype=float))


def plan_in_weather(
    course: Course,
    forecast: Forecast,
    start_s: float,
    build: Builder,
    solve: Solver,
    tolerance_s: float = 1.0,
    max_iterations: int = 8,
) -> WeatherPlan:
    """Iterate plan and passage times to a plan in the weather met when passing (see the module).

    Parameters
    ----------
    course : Course
        The course.
    forecast : Forecast
        The forecast.
    start_s : float
        Start time, Unix seconds [s].
    build : callable
        The problem for a :class:`CourseWeather`.
    solve : callable
        Solves a problem (and verifies the plan).
    tolerance_s : float
        Largest change of a passage time that counts as agreement [s].
    max_iterations : int
        Most plans solved.
    """
    x = course.distance_m
    times = np.full(x.shape, float(start_s))
    change = float("inf")
    for iteration in range(1, max_iterations + 1):
        weather = course_weather(course, forecast, times)
        plan = solve(build(weather))
        passed = start_s + np.interp(x, plan.profile["distance_m"], plan.profile["time_s"])
        change = float(np.max(np.abs(passed - times)))
        if change <= tolerance_s:
            return _noted(WeatherPlan(plan, weather, iteration, True, change), forecast, start_s)
        times = passed
    return _noted(WeatherPlan(plan, weather, max_iterations, False, change), forecast, start_s)


def _noted(result: WeatherPlan, forecast: Forecast, start_s: float) -> WeatherPlan:
    """The result with the forecast and the iteration recorded in the plan's ``solver`` (its JSON's too)."""
    note = {
        "forecast": forecast.source,
        "start_unix_s": start_s,
        "plans": result.iterations,
        "converged": result.converged,
        "last_change_s": result.change_s,
    }
    plan = dataclasses.replace(result.plan, solver={**result.plan.solver, "weather": note})
    return dataclasses.replace(result, plan=plan)


def plan_course_in_weather(
    imported: ImportedCourse,
    rider_file: Mapping[str, Any],
    objective: Objective | None,
    weather: str,
    start: str | None,
    solve: Solver,
) -> WeatherPlan:
    """A course and a rider file planned in a forecast's weather (``optivelo plan --weather W --start T``).

    Parameters
    ----------
    imported : ImportedCourse
        The course.
    rider_file : mapping
        The rider file's sections (see :func:`~optivelo.scenario.planning.build_problem`).
    objective : Objective or None
        What to optimise; ``None`` for the fastest ride.
    weather : str
        An Open-Meteo response file, or ``"forecast"`` to fetch one for locations along the
        route (cached in ``$XDG_CACHE_HOME/optivelo``, 10 s time-out).
    start : str or None
        The start, ``YYYY-MM-DDTHH:MM`` in the forecast's local time, or with an offset.
    solve : callable
        Solves and verifies a problem.

    Raises
    ------
    InputError
        Without a start, for a bad forecast, or a ride outside its hours.
    """
    if start is None:
        raise InputError("--start", "--weather needs the start of the ride, e.g. --start 2026-06-01T09:00")
    course = imported.course
    if weather == "forecast":
        latitude, longitude = _forecast_locations(course)
        forecast = fetch_forecast(latitude, longitude, _cache_dir())
    else:
        forecast = read_forecast(weather)
    start_s = parse_start_time(start, forecast.utc_offset_s)

    def build(along: CourseWeather) -> Problem:
        return build_problem(imported, rider_file, objective, along.wind, along.air_density_kg_per_m3)

    return plan_in_weather(course, forecast, start_s, build, solve)


def _forecast_locations(course: Course) -> tuple[list[float], list[float]]:
    """Locations along the course to fetch the forecast at: both ends and about every 10 km between."""
    if "latitude_deg" not in course.columns:
        raise InputError("--weather", "fetching a forecast needs a course with positions (GPX, FIT, TCX)")
    x = course.distance_m
    count = min(10, max(2, math.ceil(course.length_m / FORECAST_SPACING_M) + 1))
    at = np.linspace(x[0], x[-1], count)
    latitude = np.interp(at, x, course.columns["latitude_deg"])
    longitude = np.interp(at, x, course.columns["longitude_deg"])
    return latitude.tolist(), longitude.tolist()


def _cache_dir() -> Path:
    """Where fetched forecasts are kept: ``$XDG_CACHE_HOME/optivelo`` or ``~/.cache/optivelo``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "optivelo"
