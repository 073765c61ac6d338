r"""The weather along a route from an Open-Meteo forecast: wind, temperature, pressure and humidity.

A forecast file is the JSON response of Open-Meteo's forecast API [1]_ with the
hourly variables :data:`HOURLY_VARIABLES`: one object for one location, a list
of objects for several (what the API returns for comma-separated
``latitude``/``longitude``). Each object holds ``latitude``, ``longitude``,
``elevation`` (of the model's grid cell, m), ``utc_offset_seconds``,
``hourly_units`` and ``hourly`` (``time`` and one list per variable). The units
are read from ``hourly_units``: wind speeds in ``km/h`` (the API's default),
``m/s``, ``mp/h`` or ``kn``; temperatures in ``°C`` or ``°F``; pressure in
``hPa``; humidity in ``%``; times as ISO 8601 local times of the location
(``utc_offset_seconds`` gives UTC) or as Unix seconds (``unixtime``).

:meth:`Forecast.along` gives the weather at points of a route, each at its own
time: linear in time between the forecast's hours, and in space the
inverse-distance-weighted mean (power 2) of the forecast's locations, the wind
as a vector (its east and north components) so that directions are not averaged
across north.

The forecast's wind is at 10 m above the ground; a rider's body is at about
1 m. :func:`wind_at_height_mps` reduces it by the logarithmic wind profile of
the neutral surface layer [2]_,

.. math:: u(z) = u(10\,\mathrm{m})\,\frac{\ln(z / z_0)}{\ln(10\,\mathrm{m} / z_0)},

with the roughness length :math:`z_0` of open, flat country with low
vegetation, 0.03 m (Davenport's class "open" as revised by Wieringa [3]_ and
adopted by the WMO [4]_): at 1 m the wind is 60 % of the forecast's. Rougher
country (hedges, scattered buildings: 0.1 to 0.25 m) shelters more.

The air density (:func:`air_density_along`) is CIPM-2007 moist air
(:func:`~optivelo.model.atmosphere.air_density_kg_per_m3`) at the forecast's
temperature and humidity, its pressure and temperature carried from the height
of the grid cell to the road's by the standard atmosphere (the barometric
formula's ratio and a lapse of 6.5 K per km).

References
----------
.. [1] Open-Meteo, "Weather Forecast API", https://open-meteo.com/en/docs
.. [2] R. B. Stull, An Introduction to Boundary Layer Meteorology, Kluwer, 1988, sec. 9.7.
.. [3] J. Wieringa, "Updating the Davenport roughness classification",
   J. Wind Eng. Ind. Aerodyn. 41, 357-368, 1992. https://doi.org/10.1016/0167-6105(92)90434-C
.. [4] WMO, Guide to Instruments and Methods of Observation (WMO-No. 8), Vol. I,
   ch. 5 "Measurement of surface wind", annex (roughness classification).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import urllib.parse
import urllib.request
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.atmosphere import LAPSE_RATE_K_PER_M, air_density_kg_per_m3

__all__ = [
    "DEFAULT_RIDING_HEIGHT_M",
    "DEFAULT_ROUGHNESS_M",
    "FORECAST_URL",
    "HOURLY_VARIABLES",
    "Forecast",
    "ForecastPoint",
    "RouteWeather",
    "air_density_along",
    "fetch_forecast",
    "parse_forecast",
    "parse_start_time",
    "read_forecast",
    "wind_at_height_mps",
]

HOURLY_VARIABLES = (
    "wind_speed_10m",
    "wind_direction_10m",
    "temperature_2m",
    "surface_pressure",
    "relative_humidity_2m",
)
"""The hourly variables a forecast must hold."""

FORECAST_URL = "https://api.open-meteo.com/v1/forecast"
"""Open-Meteo's forecast endpoint."""

DEFAULT_RIDING_HEIGHT_M = 1.0
"""Height of the wind that pushes on a rider [m]: about the middle of the body on a bicycle."""

DEFAULT_ROUGHNESS_M = 0.03
"""Roughness length of open, flat country with low vegetation [m] (Wieringa 1992; WMO-No. 8)."""

FORECAST_HEIGHT_M = 10.0
"""Height of the forecast's wind [m] (``wind_speed_10m``)."""

_WIND_UNITS = {"km/h": 1.0 / 3.6, "m/s": 1.0, "mp/h": 0.44704, "mph": 0.44704, "kn": 0.514444, "kt": 0.514444}
_EARTH_RADIUS_M = 6_371_008.8
_COINCIDENT_M = 1.0


@dataclass(frozen=True)
class ForecastPoint:
    """The hourly forecast at one location, in SI units, times in UTC.

    Attributes
    ----------
    latitude_deg, longitude_deg : float
        The location [deg].
    elevation_m : float
        Height of the forecast's grid cell above sea level [m].
    time_s : ndarray
        Hours of the forecast, Unix seconds (UTC) [s].
    wind_speed_mps : ndarray
        Wind at 10 m [m/s].
    wind_from_deg : ndarray
        Bearing the wind blows from [deg].
    temperature_c : ndarray
        Air temperature at 2 m [degC].
    pressure_pa : ndarray
        Surface pressure at the grid cell's height [Pa].
    relative_humidity : ndarray
        Relative humidity at 2 m [-], 0 to 1.
    """

    latitude_deg: float
    longitude_deg: float
    elevation_m: float
    time_s: FloatArray
    wind_speed_mps: FloatArray
    wind_from_deg: FloatArray
    temperature_c: FloatArray
    pressure_pa: FloatArray
    relative_humidity: FloatArray


@dataclass(frozen=True)
class RouteWeather:
    """The weather at points of a route, each at its time of passage (arrays of one shape).

    Attributes
    ----------
    wind_speed_mps : ndarray
        Wind at 10 m [m/s].
    wind_from_deg : ndarray
        Bearing it blows from [deg].
    temperature_c, pressure_pa, relative_humidity : ndarray
        At the forecast's grid height [degC], [Pa], [-].
    elevation_m : ndarray
        That grid height [m].
    """

    wind_speed_mps: FloatArray
    wind_from_deg: FloatArray
    temperature_c: FloatArray
    pressure_pa: FloatArray
    relative_humidity: FloatArray
    elevation_m: FloatArray


@dataclass(frozen=True)
class Forecast:
    """An hourly forecast at one or several locations.

    Attributes
    ----------
    points : tuple of ForecastPoint
        The locations.
    source : str
        Where it comes from, for messages.
    utc_offset_s : float
        Offset of the forecast's local time from UTC [s] (``utc_offset_seconds`` of its first location).
    """

    points: tuple[ForecastPoint, ...]
    source: str
    utc_offset_s: float = 0.0

    @property
    def span_s(self) -> tuple[float, float]:
        """The hours every location covers, first and last (Unix seconds, UTC) [s]."""
        return max(p.time_s[0] for p in self.points), min(p.time_s[-1] for p in self.points)

    def along(self, latitude_deg: ArrayLike, longitude_deg: ArrayLike, time_s: ArrayLike) -> RouteWeather:
        """The weather at points of a route at their times (see the module for the interpolation).

        Parameters
        ----------
        latitude_deg, longitude_deg : array_like
            The points [deg].
        time_s : array_like
            Their times, Unix seconds (UTC) [s].

        Raises
        ------
        InputError
            When a time lies outside the forecast's hours (key ``--start``).
        """
        lat = np.asarray(latitude_deg, dtype=float)
        lon = np.asarray(longitude_deg, dtype=float)
        time = np.asarray(time_s, dtype=float)
        first, last = self.span_s
        if time.size and (float(np.min(time)) < first or float(np.max(time)) > last):
            raise InputError(
                "--start",
                f"the ride from {_utc(float(np.min(time)))} to {_utc(float(np.max(time)))} lies outside the hours "
                f"of the forecast {self.source!r}, {_utc(first)} to {_utc(last)}",
            )
        weights = self._weights(lat, lon)
        east, north = np.zeros(lat.shape), np.zeros(lat.shape)
        sums = {name: np.zeros(lat.shape) for name in ("temperature_c", "pressure_pa", "relative_humidity")}
        elevation = np.zeros(lat.shape)
        for weight, point in zip(weights, self.points, strict=True):
            point_east, point_north = _wind_vector(point, time)
            east += weight * point_east
            north += weight * point_north
            for name, total in sums.items():
                total += weight * np.interp(time, point.time_s, getattr(point, name))
            elevation += weight * point.elevation_m
        speed = np.hypot(east, north)
        from_deg = np.mod(np.degrees(np.arctan2(-east, -north)), 360.0)
        return RouteWeather(speed, from_deg, sums["temperature_c"], sums["pressure_pa"], sums["relative_humidity"],
                            elevation)  # fmt: skip

    def _weights(self, lat: FloatArray, lon: FloatArray) -> list[FloatArray]:
        """Inverse-distance weights (power 2) of the locations at the points, summing to one."""
        distances = [_distance_m(lat, lon, p.latitude_deg, p.longitude_deg) for p in self.points]
        raw = [1.0 / np.maximum(d, _COINCIDENT_M) ** 2 for d in distances]
        total = sum(raw, np.zeros(lat.shape))
        return [w / total for w in raw]


def _wind_vector(point: ForecastPoint, time: FloatArray) -> tuple[FloatArray, FloatArray]:
    """East and north components of the wind's motion at a location, interpolated in time [m/s]."""
    towards = np.radians(point.wind_from_deg + 180.0)
    east = point.wind_speed_mps * np.sin(towards)
    north = point.wind_speed_mps * np.cos(towards)
    return np.interp(time, point.time_s, east), np.interp(time, point.time_s, north)


def _distance_m(lat: FloatArray, lon: FloatArray, lat0: float, lon0: float) -> FloatArray:
    """Great-circle distance (haversine) from points to one location [m]."""
    phi, phi0 = np.radians(lat), math.radians(lat0)
    a = np.sin((phi - phi0) / 2.0) ** 2 + np.cos(phi) * math.cos(phi0) * np.sin(np.radians(lon - lon0) / 2.0) ** 2
    return 2.0 * _EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def _utc(time_s: float) -> str:
    """A Unix time as ``YYYY-MM-DDTHH:MMZ``."""
    return datetime.fromtimestamp(time_s, tz=UTC).strftime("%Y-%m-%dT%H:%MZ")


def wind_at_height_mps(
    speed_10m_mps: ArrayLike, height_m: float = DEFAULT_RIDING_HEIGHT_M, roughness_m: float = DEFAULT_ROUGHNESS_M
) -> FloatArray:
    """The wind at a height from the wind at 10 m by the logarithmic profile (see the module) [m/s].

    Parameters
    ----------
    speed_10m_mps : array_like
        Wind at 10 m [m/s].
    height_m : float
        Height above the ground [m], above the roughness length.
    roughness_m : float
        Roughness length ``z0`` [m].

    Examples
    --------
    >>> round(float(wind_at_height_mps(10.0)), 3)
    6.036
    """
    if not 0.0 < roughness_m < height_m:
        raise InputError("wind height", f"needs 0 < roughness {roughness_m} m < height {height_m} m")
    factor = math.log(height_m / roughness_m) / math.log(FORECAST_HEIGHT_M / roughness_m)
    return factor * np.asarray(speed_10m_mps, dtype=float)


def air_density_along(weather: RouteWeather, elevation_m: ArrayLike) -> FloatArray:
    """Air density on the road [kg/m^3]: the forecast carried from its grid height to the road's (see the module).

    Parameters
    ----------
    weather : RouteWeather
        The weather at the points.
    elevation_m : array_like
        The road's elevation at the points [m].
    """
    road = np.asarray(elevation_m, dtype=float)
    ratio = (1.0 - 2.25577e-5 * road) / (1.0 - 2.25577e-5 * weather.elevation_m)
    pressure = weather.pressure_pa * ratio**5.25588
    temperature = weather.temperature_c - LAPSE_RATE_K_PER_M * (road - weather.elevation_m)
    return air_density_kg_per_m3(temperature, pressure, weather.relative_humidity)


def read_forecast(path: str | os.PathLike[str]) -> Forecast:
    """Read an Open-Meteo forecast response (JSON, one location or a list of them).

    Raises
    ------
    InputError
        Naming the file: missing, not JSON, or not such a forecast.
    """
    file = Path(path)
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("--weather", f"no such forecast file {str(file)!r}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError("--weather", f"cannot read the forecast {str(file)!r} as JSON: {error}") from None
    return parse_forecast(data, str(file))


def parse_forecast(data: Any, source: str = "forecast") -> Forecast:
    """A forecast from the decoded JSON of an Open-Meteo response (see the module for the format).

    Raises
    ------
    InputError
        For a missing variable, an unknown unit, lists of different lengths or bad values.
    """
    objects = data if isinstance(data, list) else [data]
    if not objects or not all(isinstance(item, Mapping) for item in objects):
        raise InputError(source, "must be an Open-Meteo forecast: a JSON object, or a list of them, per location")
    points = tuple(_point(item, f"{source}[{k}]" if len(objects) > 1 else source) for k, item in enumerate(objects))
    offset = objects[0].get("utc_offset_seconds", 0)
    return Forecast(points, source, float(offset) if isinstance(offset, int | float) else 0.0)


def _point(data: Mapping[str, Any], source: str) -> ForecastPoint:
    """One location of a forecast."""
    hourly, units = data.get("hourly"), data.get("hourly_units", {})
    if not isinstance(hourly, Mapping) or not isinstance(units, Mapping):
        raise InputError(f"{source}: hourly", "an Open-Meteo forecast needs 'hourly' (and 'hourly_units') blocks")
    missing = [name for name in ("time", *HOURLY_VARIABLES) if name not in hourly]
    if missing:
        raise InputError(
            f"{source}: hourly", f"lacks {', '.join(missing)}; ask Open-Meteo for hourly={','.join(HOURLY_VARIABLES)}"
        )
    for key in ("latitude", "longitude"):
        if not isinstance(data.get(key), int | float):
            raise InputError(f"{source}: {key}", f"must be a number in degrees, got {data.get(key)!r}")
    time = _times(hourly["time"], str(units.get("time", "iso8601")), float(data.get("utc_offset_seconds", 0)), source)
    values = {name: _column(hourly[name], time.size, f"{source}: hourly.{name}") for name in HOURLY_VARIABLES}
    wind_unit = str(units.get("wind_speed_10m", "km/h"))
    if wind_unit not in _WIND_UNITS:
        raise InputError(
            f"{source}: hourly_units.wind_speed_10m", f"unknown unit {wind_unit!r}; valid: {', '.join(_WIND_UNITS)}"
        )
    temperature = values["temperature_2m"]
    if str(units.get("temperature_2m", "°C")) in ("°F", "F"):
        temperature = (temperature - 32.0) / 1.8
    for name, unit in (("surface_pressure", "hPa"), ("relative_humidity_2m", "%")):
        if str(units.get(name, unit)) != unit:
            raise InputError(f"{source}: hourly_units.{name}", f"must be {unit!r}, got {units.get(name)!r}")
    speed = values["wind_speed_10m"] * _WIND_UNITS[wind_unit]
    if np.any(speed < 0.0) or np.any(speed > 100.0):
        raise InputError(f"{source}: hourly.wind_speed_10m", "has speeds outside 0 to 100 m/s")
    return ForecastPoint(
        latitude_deg=float(data["latitude"]),
        longitude_deg=float(data["longitude"]),
        elevation_m=float(data.get("elevation", 0.0)),
        time_s=time,
        wind_speed_mps=speed,
        wind_from_deg=values["wind_direction_10m"],
        temperature_c=temperature,
        pressure_pa=values["surface_pressure"] * 100.0,
        relative_humidity=np.clip(values["relative_humidity_2m"] / 100.0, 0.0, 1.0),
    )


def _times(raw: Any, unit: str, utc_offset_s: float, source: str) -> FloatArray:
    """The forecast's hours as Unix seconds (UTC), increasing."""
    if not isinstance(raw, list) or len(raw) < 2:
        raise InputError(f"{source}: hourly.time", "needs at least two hours")
    try:
        if unit == "unixtime":
            time = np.asarray(raw, dtype=float)
        else:
            offset = timezone(timedelta(seconds=utc_offset_s))
            time = np.array([datetime.fromisoformat(str(t)).replace(tzinfo=offset).timestamp() for t in raw])
    except (TypeError, ValueError) as error:
        raise InputError(f"{source}: hourly.time", f"must be ISO 8601 local times or Unix seconds: {error}") from None
    if np.any(np.diff(time) <= 0.0):
        raise InputError(f"{source}: hourly.time", "must increase from hour to hour")
    return time


def _column(raw: Any, size: int, key: str) -> FloatArray:
    """One hourly variable: as many finite numbers as hours."""
    try:
        values = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise InputError(key, "must be a list of numbers") from None
    if values.shape != (size,) or not np.all(np.isfinite(values)):
        raise InputError(key, f"needs one number for each of the {size} hours (no nulls)")
    return values


def parse_start_time(text: str, utc_offset_s: float = 0.0) -> float:
    """The start of a ride, ``2026-06-01T09:00`` (local time of the forecast) or with an offset/``Z``, in Unix s.

    Examples
    --------
    >>> parse_start_time("2026-06-01T09:00", 7200.0) == parse_start_time("2026-06-01T07:00Z")
    True
    """
    try:
        moment = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError("--start", f"must be a date and time, e.g. 2026-06-01T09:00, got {text!r}") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone(timedelta(seconds=utc_offset_s)))
    return moment.timestamp()


def fetch_forecast(
    latitude_deg: Sequence[float],
    longitude_deg: Sequence[float],
    cache_dir: str | os.PathLike[str],
    timeout_s: float = 10.0,
) -> Forecast:
    """Fetch the forecast at some locations from Open-Meteo, or read it from the cache.

    The request asks for :data:`HOURLY_VARIABLES` in m/s with local times
    (``timezone=auto``); the response is kept in ``cache_dir`` under a name made
    from the request, and used again for the same request within the hour.

    Raises
    ------
    InputError
        When the service cannot be reached or answers with an error (key ``--weather``).
    """
    query = {
        "latitude": ",".join(f"{v:.4f}" for v in latitude_deg),
        "longitude": ",".join(f"{v:.4f}" for v in longitude_deg),
        "hourly": ",".join(HOURLY_VARIABLES),
        "wind_speed_unit": "ms",
        "timezone": "auto",
        "forecast_days": "7",
    }
    url = f"{FORECAST_URL}?{urllib.parse.urlencode(query)}"
    hour = datetime.now(tz=UTC).strftime("%Y%m%d%H")
    cache = Path(cache_dir) / f"open-meteo-{hashlib.sha256((url + hour).encode()).hexdigest()[:20]}.json"
    if cache.exists():
        return read_forecast(cache)
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            body = response.read()
    except OSError as error:
        raise InputError("--weather", f"cannot fetch the forecast from {FORECAST_URL}: {error}") from None
    from optivelo.ride.plan import write_atomically

    write_atomically(cache, body)
    return read_forecast(cache)
