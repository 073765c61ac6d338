"""Weather along the route from an Open-Meteo forecast: reading, units, interpolation, wind height, density."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from optivelo.errors import InputError
from optivelo.io.weather import (
    air_density_along,
    parse_forecast,
    parse_start_time,
    read_forecast,
    wind_at_height_mps,
)
from optivelo.model.atmosphere import air_density_kg_per_m3

DATA = Path(__file__).parents[1] / "data"
FORECAST = DATA / "open-meteo-westerly.json"


def one_location(
    lat: float = 46.0,
    lon: float = 0.0,
    speed: float = 10.0,
    from_deg: float = 350.0,
    units: dict[str, str] | None = None,
    times: list[object] | None = None,
) -> dict[str, object]:
    """One location of a forecast response, three hours, its wind in the units given (m/s by default)."""
    return {
        "latitude": lat, "longitude": lon, "elevation": 300.0, "utc_offset_seconds": 0,
        "hourly_units": {"time": "iso8601", "wind_speed_10m": "m/s", **(units or {})},
        "hourly": {
            "time": times or ["2026-06-01T08:00", "2026-06-01T09:00", "2026-06-01T10:00"],
            "wind_speed_10m": [speed, speed, 2 * speed], "wind_direction_10m": [from_deg] * 3,
            "temperature_2m": [10.0, 12.0, 14.0], "surface_pressure": [980.0, 980.0, 980.0],
            "relative_humidity_2m": [50, 50, 50],
        },
    }  # fmt: skip


def test_recorded_response_reads_in_si_and_utc() -> None:
    forecast = read_forecast(FORECAST)
    assert len(forecast.points) == 2
    point = forecast.points[0]
    assert point.wind_speed_mps[0] == pytest.approx(10.0)  # 36 km/h
    assert point.pressure_pa[0] == pytest.approx(100_000.0)
    assert point.relative_humidity[0] == pytest.approx(0.6)
    # 09:00 local (CEST, UTC+2) is 07:00 UTC
    assert point.time_s[9] == parse_start_time("2026-06-01T07:00Z")


@pytest.mark.parametrize(("unit", "factor"), [("km/h", 1 / 3.6), ("kn", 0.514444), ("mp/h", 0.44704)])
def test_wind_units_from_hourly_units(unit: str, factor: float) -> None:
    forecast = parse_forecast(one_location(units={"wind_speed_10m": unit}))
    assert forecast.points[0].wind_speed_mps[0] == pytest.approx(10.0 * factor)


def test_fahrenheit_and_unixtime() -> None:
    start = parse_start_time("2026-06-01T08:00Z")
    data = one_location(units={"temperature_2m": "°F", "time": "unixtime"}, times=[start, start + 3600, start + 7200])
    data["hourly"]["temperature_2m"] = [50.0, 50.0, 50.0]  # type: ignore[index]
    point = parse_forecast(data).points[0]
    assert point.temperature_c[0] == pytest.approx(10.0)
    assert point.time_s[0] == start


def test_time_interpolation_and_the_wind_vector_across_north() -> None:
    north_west = one_location(lon=0.0, from_deg=350.0)
    north_east = one_location(lon=0.02, from_deg=10.0)
    forecast = parse_forecast([north_west, north_east])
    midway_lon = 0.01
    at = parse_start_time("2026-06-01T09:30Z")
    weather = forecast.along([46.0], [midway_lon], [at])
    assert weather.wind_from_deg[0] == pytest.approx(0.0, abs=1e-6) or weather.wind_from_deg[0] == pytest.approx(360.0)
    # half-way between 10 and 20 m/s in time; the two directions 20 degrees apart shorten the mean vector
    assert weather.wind_speed_mps[0] == pytest.approx(15.0 * math.cos(math.radians(10.0)), rel=1e-6)
    assert weather.temperature_c[0] == pytest.approx(13.0)
    near = forecast.along([46.0], [0.0001], [at])
    assert near.wind_from_deg[0] == pytest.approx(350.0, abs=0.5)


def test_times_outside_the_forecast_are_refused() -> None:
    forecast = parse_forecast(one_location())
    with pytest.raises(InputError, match="outside the hours"):
        forecast.along([46.0], [0.0], [parse_start_time("2026-06-01T11:00Z")])


def test_missing_variable_and_unknown_unit_are_named(tmp_path: Path) -> None:
    data = one_location()
    del data["hourly"]["surface_pressure"]  # type: ignore[attr-defined]
    with pytest.raises(InputError, match="surface_pressure"):
        parse_forecast(data)
    with pytest.raises(InputError, match="unknown unit 'furlong/h'"):
        parse_forecast(one_location(units={"wind_speed_10m": "furlong/h"}))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(InputError, match="as JSON"):
        read_forecast(bad)
    assert json.loads(FORECAST.read_text(encoding="utf-8"))  # the recorded file itself is valid JSON


def test_log_wind_profile() -> None:
    z0 = 0.03
    assert float(wind_at_height_mps(10.0, 1.0, z0)) == pytest.approx(10.0 * math.log(1 / z0) / math.log(10 / z0))
    assert float(wind_at_height_mps(10.0, 10.0, z0)) == pytest.approx(10.0)
    assert float(wind_at_height_mps(10.0, 1.0, 0.25)) < float(wind_at_height_mps(10.0, 1.0, 0.03))


def test_density_carried_to_the_road() -> None:
    weather = parse_forecast(one_location()).along([46.0], [0.0], [parse_start_time("2026-06-01T08:00Z")])
    at_grid = air_density_along(weather, [300.0])
    assert at_grid[0] == pytest.approx(float(air_density_kg_per_m3(10.0, 98_000.0, 0.5)))
    assert air_density_along(weather, [1300.0])[0] < 0.92 * at_grid[0]  # about 10 % less a kilometre up
    assert np.all(np.isfinite(at_grid))
