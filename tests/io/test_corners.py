"""Corner limits from the course's curvature: a hairpin of known radius, and a straight road with GPS noise."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

from optivelo.commands import plan as plan_command
from optivelo.errors import InputError
from optivelo.io import import_course
from optivelo.io.corners import MAX_CORNER_SPEED_MPS, curvature_per_m, with_corner_limits
from optivelo.model.rider import Rider

GEOD = Geod(ellps="WGS84")
RADIUS_M = 20.0
LEG_M = 1500.0
A_LAT = 4.0


def gpx(path: Path, lat: np.ndarray, lon: np.ndarray) -> Path:
    points = "".join(
        f'<trkpt lat="{a:.9f}" lon="{o:.9f}"><ele>100</ele></trkpt>' for a, o in zip(lat, lon, strict=True)
    )
    path.write_text(f"<gpx><trk><trkseg>{points}</trkseg></trk></gpx>", encoding="utf-8")
    return path


def hairpin(path: Path, radius_m: float = RADIUS_M) -> Path:
    """East for 1.5 km, a half circle of ``radius_m`` to the left (points every 2 m), west for 1.5 km back."""
    along = np.arange(0.0, LEG_M + 2.5, 5.0)
    lon0, lat0 = np.full(along.size, 14.0), np.full(along.size, 46.0)
    lon_out, lat_out, _ = GEOD.fwd(lon0, lat0, np.full(along.size, 90.0), along)
    centre_lon, centre_lat, _ = GEOD.fwd(lon_out[-1], lat_out[-1], 0.0, radius_m)
    angle = np.linspace(180.0, 0.0, int(math.pi * radius_m / 2.0))[1:-1]
    lon_turn, lat_turn, _ = GEOD.fwd(np.full(angle.size, centre_lon), np.full(angle.size, centre_lat), angle,
                                     np.full(angle.size, radius_m))  # fmt: skip
    back_lon, back_lat, _ = GEOD.fwd(lon_out[-1], lat_out[-1], 0.0, 2.0 * radius_m)
    lon_back, lat_back, _ = GEOD.fwd(np.full(along.size, back_lon), np.full(along.size, back_lat),
                                     np.full(along.size, 270.0), along)  # fmt: skip
    return gpx(path, np.concatenate([lat_out, lat_turn, lat_back]), np.concatenate([lon_out, lon_turn, lon_back]))


def run(*argv: str) -> None:
    parser = argparse.ArgumentParser(prog="optivelo")
    plan_command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["plan", *argv])
    args.command(args)


def test_curvature_of_the_hairpin(tmp_path: Path) -> None:
    course = import_course(hairpin(tmp_path / "hairpin.gpx")).course
    x = course.distance_m
    kappa = curvature_per_m(x, course.columns["latitude_deg"], course.columns["longitude_deg"])
    apex = LEG_M + math.pi * RADIUS_M / 2.0
    assert kappa[np.argmin(np.abs(x - apex))] == pytest.approx(1.0 / RADIUS_M, rel=0.05)
    assert np.max(kappa[x < LEG_M - 50.0]) < 1e-4


@pytest.mark.parametrize("method", ["auto", pytest.param("collocation", marks=pytest.mark.slow)])
def test_the_plan_brakes_into_the_hairpin(tmp_path: Path, method: str) -> None:
    course = hairpin(tmp_path / "hairpin.gpx")
    rider = tmp_path / "rider.toml"
    rider.write_text(f"[rider]\nmass_kg = 80\nmax_power_w = 900\nlateral_acceleration_mps2 = {A_LAT}\n\n"
                     "[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n", encoding="utf-8")  # fmt: skip
    out = tmp_path / "plan.json"
    run(str(course), "--rider", str(rider), "--time", "0:04:30", "--method", method, "--json", str(out))
    profile = json.loads(out.read_text(encoding="utf-8"))["profile"]
    x, v = np.asarray(profile["distance_m"]), np.asarray(profile["speed_mps"])
    apex = LEG_M + math.pi * RADIUS_M / 2.0
    near = np.abs(x - apex) < 5.0
    assert np.max(v[near]) <= math.sqrt(A_LAT * RADIUS_M) * 1.02
    assert np.interp(LEG_M / 2, x, v) > 1.2 * math.sqrt(A_LAT * RADIUS_M)  # it is a corner, not the pace
    assert np.min(profile["brake_force_n"]) >= 0.0  # it slows by coasting, and brakes where coasting is too slow


def test_a_straight_noisy_gps_track_gets_no_corner(tmp_path: Path) -> None:
    """4 km due east, a point every 5 m with 1 m of GPS noise in each direction."""
    rng = np.random.default_rng(11)
    along = np.arange(0.0, 4000.0, 5.0)
    lon, lat, _ = GEOD.fwd(np.full(along.size, 14.0), np.full(along.size, 46.0), np.full(along.size, 90.0), along)
    lon, lat, _ = GEOD.fwd(
        lon, lat, rng.uniform(0.0, 360.0, along.size), np.abs(rng.normal(0.0, 1.0, along.size)) * 1.41
    )
    course = import_course(gpx(tmp_path / "straight.gpx", lat, lon)).course
    x = course.distance_m
    kappa = curvature_per_m(x, course.columns["latitude_deg"], course.columns["longitude_deg"])
    assert np.max(kappa) < A_LAT / (60.0 / 3.6) ** 2
    limited = with_corner_limits(course, A_LAT)
    assert limited.speed_limit_mps is None or np.min(limited.speed_limit_mps(x)) >= 60.0 / 3.6


def test_a_course_without_positions_is_left_alone() -> None:
    from optivelo.model.course import maronski1994_fig2

    course = maronski1994_fig2()
    assert with_corner_limits(course, A_LAT) is course
    assert MAX_CORNER_SPEED_MPS > 60.0 / 3.6


def test_bad_lateral_acceleration_is_named() -> None:
    with pytest.raises(InputError, match=r"rider\.lateral_acceleration_mps2"):
        Rider(80.0, 900.0, lateral_acceleration_mps2=0.0)
