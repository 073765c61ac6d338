"""``optivelo plan … --weather FILE --start T``: an out-and-back course in a strong forecast westerly."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

from optivelo.commands import plan as plan_command
from optivelo.engines.dispatch import solve
from optivelo.errors import InputError
from optivelo.io import import_course
from optivelo.io.weather import read_forecast
from optivelo.scenario.planning import build_problem
from optivelo.scenario.weather import course_weather

FORECAST = Path(__file__).parents[1] / "data" / "open-meteo-westerly.json"
RIDER = """
[rider]
mass_kg = 80
max_power_w = 900

[resistance]
cda_m2 = 0.3
crr = 0.004
"""
LEG_M = 4000.0
TURN_RADIUS_M = 15.0


def run(*argv: str) -> None:
    parser = argparse.ArgumentParser(prog="optivelo")
    plan_command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["plan", *argv])
    args.command(args)


@pytest.fixture(scope="module")
def out_and_back(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 km due east from (46 N, 0.02 E), a U-turn of 15 m radius, 4 km due west back: flat at 100 m."""
    geod = Geod(ellps="WGS84")
    step = 10.0
    along = np.arange(0.0, LEG_M + step / 2, step)
    lon_out, lat_out, _ = geod.fwd(
        np.full(along.size, 0.02), np.full(along.size, 46.0), np.full(along.size, 90.0), along
    )
    centre_lon, centre_lat, _ = geod.fwd(lon_out[-1], lat_out[-1], 0.0, TURN_RADIUS_M)
    angle = np.linspace(180.0, 0.0, 12)[1:-1]
    lon_turn, lat_turn, _ = geod.fwd(np.full(angle.size, centre_lon), np.full(angle.size, centre_lat), angle,
                                     np.full(angle.size, TURN_RADIUS_M))  # fmt: skip
    start_back_lon, start_back_lat, _ = geod.fwd(lon_out[-1], lat_out[-1], 0.0, 2 * TURN_RADIUS_M)
    lon_back, lat_back, _ = geod.fwd(np.full(along.size, start_back_lon), np.full(along.size, start_back_lat),
                                     np.full(along.size, 270.0), along)  # fmt: skip
    lat = np.concatenate([lat_out, lat_turn, lat_back])
    lon = np.concatenate([lon_out, lon_turn, lon_back])
    points = "".join(
        f'<trkpt lat="{a:.9f}" lon="{o:.9f}"><ele>100</ele></trkpt>' for a, o in zip(lat, lon, strict=True)
    )
    path = tmp_path_factory.mktemp("weather") / "out-and-back.gpx"
    path.write_text(f"<gpx><trk><trkseg>{points}</trkseg></trk></gpx>", encoding="utf-8")
    return path


def plan_json(course: Path, tmp_path: Path, *extra: str) -> dict[str, object]:
    rider = tmp_path / "rider.toml"
    rider.write_text(RIDER, encoding="utf-8")
    out = tmp_path / f"plan{len(extra)}.json"
    run(str(course), "--rider", str(rider), "--energy", "250kJ", "--json", str(out), *extra)
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.mark.slow  # plans in a forecast wind, iterated: about 5-6 s of CPU
def test_tail_out_head_back_and_slower_than_still_air(
    out_and_back: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    still = plan_json(out_and_back, tmp_path)
    windy = plan_json(out_and_back, tmp_path, "--weather", str(FORECAST), "--start", "2026-06-01T09:00")
    printed = capsys.readouterr().out
    assert "passage times converged after" in printed
    profile = windy["profile"]
    x = np.asarray(profile["distance_m"])  # type: ignore[index]
    tail = np.asarray(profile["wind_tail_mps"])  # type: ignore[index]
    expected = 10.0 * math.log(1.0 / 0.03) / math.log(10.0 / 0.03)  # 36 km/h at 10 m, at 1 m
    out, back = tail[(x > 200) & (x < LEG_M - 200)], tail[x > LEG_M + 300]
    assert np.all(out > 0.0)
    assert np.all(back < 0.0)
    assert np.median(out) == pytest.approx(expected, rel=0.02)
    assert np.median(back) == pytest.approx(-expected, rel=0.02)
    assert windy["time_s"] > still["time_s"] * 1.05  # type: ignore[operator]


@pytest.mark.slow  # plans in a forecast wind, iterated: about 5-6 s of CPU
def test_iteration_converges_on_the_passage_times(out_and_back: Path) -> None:
    """The weather used is the weather at the plan's own passage times (within the 1 s tolerance)."""
    forecast = read_forecast(FORECAST)
    imported = import_course(out_and_back)
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    from optivelo.io.weather import parse_start_time
    from optivelo.model.problem import Objective
    from optivelo.scenario.weather import plan_in_weather

    start = parse_start_time("2026-06-01T09:00", forecast.utc_offset_s)
    result = plan_in_weather(imported.course, forecast, start,
                             lambda w: build_problem(imported, rider, Objective.min_time(250e3),
                                                                  w.wind, w.air_density_kg_per_m3),
                             lambda p: solve(p, "auto"))  # fmt: skip
    assert result.converged
    assert 2 <= result.iterations <= 8
    assert result.change_s <= 1.0
    assert result.plan.solver["weather"]["converged"] is True
    assert result.plan.solver["weather"]["plans"] == result.iterations
    x = imported.course.distance_m
    passed = start + np.interp(x, result.plan.profile["distance_m"], result.plan.profile["time_s"])
    again = course_weather(imported.course, forecast, passed)
    assert np.max(np.abs(again.air_density_kg_per_m3(x) - result.weather.air_density_kg_per_m3(x))) < 1e-5
    assert result.plan.energy_j == pytest.approx(250e3, rel=1e-6)


def test_weather_needs_a_start_inside_the_forecast(out_and_back: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--start"):
        plan_json(out_and_back, tmp_path, "--weather", str(FORECAST))
    with pytest.raises(InputError, match="outside the hours"):
        plan_json(out_and_back, tmp_path, "--weather", str(FORECAST), "--start", "2026-06-03T09:00")
    with pytest.raises(InputError, match="forecast gives the wind"):
        plan_json(out_and_back, tmp_path, "--weather", str(FORECAST), "--start", "2026-06-01T09:00", "--wind", "3@90")
