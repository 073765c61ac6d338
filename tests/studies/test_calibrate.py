"""Calibration of CdA and Crr from a recorded ride: synthetic rides with known answers, and a real ride."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from optivelo.commands import calibrate as calibrate_command
from optivelo.errors import InfeasibleError, InputError
from optivelo.io import rides
from optivelo.scenario.loader import load_scenario
from optivelo.studies import calibrate as cal

TRUE_CDA_M2 = 0.30
TRUE_CRR = 0.005
MASS_KG = 80.0
DENSITY_KG_PER_M3 = 1.2
EFFICIENCY = 0.976
WIND_SPEED_MPS = 3.0
WIND_FROM_DEG = 250.0
GRAVITY_MPS2 = 9.81
LOOP_M = 12_000.0
METRES_PER_DEG = 111_195.0
START_LATITUDE_DEG = 46.0

REAL_RIDE = Path(str(files("optivelo").joinpath("data", "4078723797.fit")))
REAL_RIDE_MASS_KG = 90.0  # the device's user profile: 81 kg rider (2.0 m tall), plus about 9 kg of bicycle


def course_elevation_m(s: np.ndarray | float) -> np.ndarray:
    """Rolling hills: grades up to about 6 %."""
    s = np.asarray(s, dtype=float)
    return 25.0 * np.sin(2 * np.pi * s / 6000.0) + 8.0 * np.sin(2 * np.pi * s / 1500.0 + 1.0)


def course_heading_rad(s: float) -> float:
    """A loop with bends: every bearing is ridden."""
    return 2 * np.pi * s / LOOP_M + 0.7 * math.sin(2 * np.pi * s / 2000.0)


def simulate_ride(
    seed: int = 1,
    duration_s: int = 3600,
    flat: bool = False,
    steady_power: bool = False,
    wind_speed_mps: float = WIND_SPEED_MPS,
) -> rides.Ride:
    """A 1 Hz recording of the Martin et al. model ridden with a power program, a stop, braking and dropouts.

    The rider's true wheel power comes from a varying program (harder on climbs);
    the meter reads it divided by the drivetrain efficiency, with pedal-stroke noise.
    At 1500 s the rider brakes to a stop, waits 40 s and starts again; at 2400 s the
    rider coasts and brakes for 40 s; a 20 s stretch reports zero power while riding;
    1 % of the samples lose their power. Speed, elevation (barometric drift, noise,
    0.2 m steps) and positions (1 m noise) carry sensor noise.
    """
    rng = np.random.default_rng(seed)
    dt = 0.1
    to_e = -wind_speed_mps * math.sin(math.radians(WIND_FROM_DEG))
    to_n = -wind_speed_mps * math.cos(math.radians(WIND_FROM_DEG))
    weight = MASS_KG * GRAVITY_MPS2
    wander = 0.0
    s, v, x, y = 0.0, 6.0, 0.0, 0.0
    rows = []
    for tick in range(int(duration_s / dt) + 1):
        t = tick * dt
        if tick % 10 == 0:
            wander = 0.9 * wander + rng.normal(0.0, 12.0)
        heading = course_heading_rad(s)
        grade = 0.0 if flat else float(np.gradient(course_elevation_m(np.array([s - 1.0, s + 1.0])))[0] / 2.0)
        if steady_power:
            power = 200.0
        else:
            power = 230.0 + 70.0 * math.sin(2 * np.pi * t / 400.0) + 40.0 * math.sin(2 * np.pi * t / 97.0)
            power = max(0.0, power + wander + 1500.0 * grade)
        brake = 0.0
        if 1490.0 <= t < 1540.0:  # braking to a stop, standing, then starting again
            power, brake = 0.0, 150.0
        elif 1540.0 <= t < 1550.0:
            power = 350.0
        elif 2400.0 <= t < 2440.0:  # coasting with some braking
            power, brake = 0.0, 20.0 if t < 2420.0 else 0.0
        if tick % 10 == 0:
            rows.append((t, s, v, x, y, power))
        air = v - (to_e * math.sin(heading) + to_n * math.cos(heading))
        angle = math.atan(grade)
        drive = min(power / max(v, 0.5), 400.0)
        force = (
            drive
            - 0.5 * DENSITY_KG_PER_M3 * TRUE_CDA_M2 * air * abs(air)
            - TRUE_CRR * weight * math.cos(angle)
            - weight * math.sin(angle)
            - brake
        )
        v = max(0.0, v + force / MASS_KG * dt)
        if 1510.0 <= t < 1540.0:
            v = 0.0
        s += v * dt
        x += v * dt * math.sin(heading)
        y += v * dt * math.cos(heading)
    time, distance, speed, east, north, wheel_power = np.array(rows).T
    n = time.size
    meter_power = wheel_power / EFFICIENCY + rng.normal(0.0, 10.0, n)
    meter_power = np.where(wheel_power > 0.0, np.maximum(meter_power, 0.0), 0.0)
    meter_power[(time >= 3000.0) & (time < 3020.0)] = 0.0  # a dropout reporting zero while riding
    meter_power[rng.random(n) < 0.01] = np.nan
    elevation = np.zeros(n) if flat else course_elevation_m(distance)
    drift = np.cumsum(rng.normal(0.0, 0.02, n))
    barometric = np.round((elevation + drift + rng.normal(0.0, 0.15, n)) / 0.2) * 0.2 + 300.0
    latitude = START_LATITUDE_DEG + (north + rng.normal(0.0, 1.0, n)) / METRES_PER_DEG
    longitude = 14.0 + (east + rng.normal(0.0, 1.0, n)) / (METRES_PER_DEG * math.cos(math.radians(START_LATITUDE_DEG)))
    return rides.Ride.from_arrays(
        time,
        distance,
        np.maximum(speed + rng.normal(0.0, 0.1, n), 0.0),
        meter_power,
        barometric,
        latitude,
        longitude,
        source="synthetic",
    )


@pytest.fixture(scope="module")
def synthetic() -> rides.Ride:
    return simulate_ride()


@pytest.fixture(scope="module")
def synthetic_fit(synthetic: rides.Ride) -> cal.Calibration:
    return cal.calibrate(synthetic, MASS_KG, DENSITY_KG_PER_M3, drivetrain_efficiency=EFFICIENCY)


def test_synthetic_ride_recovers_cda_crr_and_wind(synthetic_fit: cal.Calibration) -> None:
    fit = synthetic_fit
    assert fit.wind_fitted
    assert fit.cda_m2 == pytest.approx(TRUE_CDA_M2, rel=0.03)
    assert fit.crr == pytest.approx(TRUE_CRR, rel=0.15)
    assert fit.cda_interval_m2[0] <= TRUE_CDA_M2 <= fit.cda_interval_m2[1]
    assert fit.crr_interval[0] <= TRUE_CRR <= fit.crr_interval[1]
    assert fit.wind_speed_mps == pytest.approx(WIND_SPEED_MPS, abs=0.5)
    assert abs((fit.wind_from_deg - WIND_FROM_DEG + 180.0) % 360.0 - 180.0) < 15.0
    assert fit.drag_coefficient_kg_per_m == pytest.approx(0.5 * DENSITY_KG_PER_M3 * fit.cda_m2)
    assert fit.air_density_kg_per_m3 == DENSITY_KG_PER_M3


def test_synthetic_ride_excludes_stop_braking_and_dropouts(
    synthetic: rides.Ride, synthetic_fit: cal.Calibration
) -> None:
    fit = synthetic_fit
    ride = synthetic
    assert fit.excluded["stopped"] > 20
    assert fit.excluded["missing speed"] + fit.excluded["missing power"] + fit.excluded["missing elevation"] > 10
    assert fit.excluded["coasting, braking or power dropout"] >= 60
    braking = (ride.time_s >= 1490.0) & (ride.time_s < 1540.0) | (ride.time_s >= 2400.0) & (ride.time_s < 2420.0)
    assert not np.any(fit.used[braking])
    assert not np.any(fit.used[(ride.time_s > 3000.0) & (ride.time_s < 3019.0)])
    assert fit.samples_used + sum(fit.excluded.values()) >= 0.9 * fit.samples_total
    # the virtual elevation follows the recorded one: the model explains the climbs
    difference = fit.virtual_elevation_m - fit.elevation_m
    assert np.nanmax(np.abs(difference - np.nanmean(difference))) < 10.0


def test_ignoring_the_wind_biases_the_fit(synthetic: rides.Ride, synthetic_fit: cal.Calibration) -> None:
    still = cal.calibrate(synthetic, MASS_KG, DENSITY_KG_PER_M3, wind="still", drivetrain_efficiency=EFFICIENCY)
    assert abs(still.cda_m2 - TRUE_CDA_M2) > abs(synthetic_fit.cda_m2 - TRUE_CDA_M2)
    assert still.residual_rms_w > synthetic_fit.residual_rms_w


def test_known_wind_and_no_positions_in_still_air() -> None:
    ride = simulate_ride(seed=2, wind_speed_mps=0.0)
    bare = rides.Ride.from_arrays(ride.time_s, ride.distance_m, ride.speed_mps, ride.power_w, ride.elevation_m)
    fit = cal.calibrate(bare, MASS_KG, DENSITY_KG_PER_M3, drivetrain_efficiency=EFFICIENCY, bootstrap_resamples=50)
    assert not fit.wind_fitted
    assert fit.cda_m2 == pytest.approx(TRUE_CDA_M2, rel=0.03)
    assert fit.crr == pytest.approx(TRUE_CRR, rel=0.15)
    assert fit.cda_interval_m2[0] <= TRUE_CDA_M2 <= fit.cda_interval_m2[1]
    with pytest.raises(InputError, match="no positions"):
        cal.calibrate(bare, MASS_KG, wind="fit")


def test_default_density_from_elevation_and_temperature(synthetic: rides.Ride) -> None:
    fit = cal.calibrate(synthetic, MASS_KG, bootstrap_resamples=20)
    # standard atmosphere at about 300 m: 1.19 kg/m^3, close to the simulated 1.2
    assert fit.air_density_kg_per_m3 == pytest.approx(1.19, abs=0.01)
    assert fit.cda_m2 * fit.air_density_kg_per_m3 == pytest.approx(TRUE_CDA_M2 * DENSITY_KG_PER_M3, rel=0.05)


def test_ride_without_power_is_an_input_error(synthetic: rides.Ride) -> None:
    ride = synthetic
    powerless = rides.Ride.from_arrays(ride.time_s, ride.distance_m, ride.speed_mps, np.full(len(ride), np.nan),
                                     ride.elevation_m)  # fmt: skip
    with pytest.raises(InputError, match="no power"):
        cal.calibrate(powerless, MASS_KG)


def test_short_ride_is_infeasible() -> None:
    ride = simulate_ride(duration_s=240)
    with pytest.raises(InfeasibleError, match=r"only \d+ s of the ride are usable"):
        cal.calibrate(ride, MASS_KG)


def test_steady_speed_cannot_separate_cda_from_crr() -> None:
    ride = simulate_ride(duration_s=900, flat=True, steady_power=True, wind_speed_mps=0.0)
    with pytest.raises(InfeasibleError, match="cannot be told apart"):
        cal.calibrate(ride, MASS_KG, wind="still")


def test_wrong_mass_gives_a_non_physical_fit(synthetic: rides.Ride) -> None:
    with pytest.raises(InfeasibleError, match=r"not physical.*mass"):
        cal.calibrate(synthetic, 1.5 * MASS_KG, DENSITY_KG_PER_M3)


def test_bad_arguments_name_the_argument(synthetic: rides.Ride) -> None:
    with pytest.raises(InputError, match="mass_kg"):
        cal.calibrate(synthetic, -1.0)
    with pytest.raises(InputError, match="wind"):
        cal.calibrate(synthetic, MASS_KG, wind="gusty")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="time_s"):
        rides.Ride.from_arrays([0, 0], [0, 1], [1, 1], [1, 1], [0, 0])


def write_csv(ride: rides.Ride, path: Path, positions: bool = True) -> Path:
    names = list(rides.RIDE_COLUMNS) + (["latitude_deg", "longitude_deg"] if positions else [])
    columns = [getattr(ride, name) for name in names]
    lines = [",".join(names)]
    lines += [
        ",".join("" if math.isnan(value) else repr(float(value)) for value in row) for row in zip(*columns, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_csv_and_tcx_read_back(synthetic: rides.Ride, tmp_path: Path) -> None:
    ride = synthetic
    read = rides.read_ride(write_csv(ride, tmp_path / "ride.csv"))
    np.testing.assert_allclose(read.power_w, ride.power_w)
    np.testing.assert_allclose(read.latitude_deg, ride.latitude_deg)
    assert np.all(np.isnan(read.temperature_c))
    points = "".join(
        f"<Trackpoint><Time>2024-05-01T10:{int(t) // 60:02d}:{int(t) % 60:02d}Z</Time>"
        f"<Position><LatitudeDegrees>{lat}</LatitudeDegrees><LongitudeDegrees>{lon}</LongitudeDegrees></Position>"
        f"<AltitudeMeters>{h}</AltitudeMeters><DistanceMeters>{s}</DistanceMeters>"
        f"<Extensions><ns3:TPX><ns3:Speed>{v}</ns3:Speed><ns3:Watts>{p:.0f}</ns3:Watts></ns3:TPX></Extensions>"
        "</Trackpoint>"
        for t, lat, lon, h, s, v, p in zip(
            ride.time_s[:600],
            ride.latitude_deg,
            ride.longitude_deg,
            ride.elevation_m,
            ride.distance_m,
            ride.speed_mps,
            np.nan_to_num(ride.power_w),
            strict=False,
        )
    )
    tcx = tmp_path / "ride.tcx"
    tcx.write_text(
        '<TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/TrainingCenterDatabase/v2" '
        'xmlns:ns3="http://www.garmin.com/xmlschemas/ActivityExtension/v2"><Activities><Activity><Lap><Track>'
        f"{points}</Track></Lap></Activity></Activities></TrainingCenterDatabase>",
        encoding="utf-8",
    )
    read = rides.read_ride(tcx)
    assert len(read) == 600
    np.testing.assert_allclose(read.speed_mps, ride.speed_mps[:600])
    np.testing.assert_allclose(read.power_w, np.round(np.nan_to_num(ride.power_w[:600])))
    np.testing.assert_allclose(read.time_s, ride.time_s[:600])


def test_unreadable_ride_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown kind"):
        rides.read_ride(tmp_path / "ride.gpx")
    with pytest.raises(InputError, match="no such file"):
        rides.read_ride(tmp_path / "missing.fit")
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_mps\n0,1\n", encoding="utf-8")
    with pytest.raises(InputError, match="lacks the columns distance_m, power_w, elevation_m"):
        rides.read_ride(bad)


def test_rider_toml_loads_as_a_scenario(synthetic_fit: cal.Calibration, tmp_path: Path) -> None:
    import tomllib

    path = tmp_path / "rider.toml"
    cal.write_rider_toml(synthetic_fit, path, max_power_w=900.0)
    rider = tomllib.loads(path.read_text(encoding="utf-8"))
    assert rider["resistance"]["cda_m2"] == pytest.approx(synthetic_fit.cda_m2, rel=1e-4)
    scenario = {
        **rider,
        "course": {"builtin": "maronski1994-fig2"},
        "boundary": {"start_speed_mps": 1.389, "end_speed_mps": 10.0},
        "objective": {"kind": "min-energy", "time_s": 3600},
    }
    problem = load_scenario(scenario)
    assert problem.rider.mass_kg == MASS_KG
    assert "air_density_kg_per_m3" not in rider["resistance"]  # the plan's day sets the density, not the ride's
    expected_d = 0.5 * 1.225 * synthetic_fit.cda_m2  # a scenario's standard density with cda_m2
    assert float(problem.resistance.drag_coefficient_kg_per_m(0.0)) == pytest.approx(expected_d, rel=1e-4)


def test_rider_toml_leaves_the_peak_power_out(synthetic_fit: cal.Calibration, tmp_path: Path) -> None:
    import tomllib

    path = tmp_path / "rider.toml"
    cal.write_rider_toml(synthetic_fit, path)
    text = path.read_text(encoding="utf-8")
    rider = tomllib.loads(text)
    assert "max_power_w" not in rider["rider"]
    assert f"1 s peak was {synthetic_fit.peak_power_w:.0f} W" in text
    assert set(rider["resistance"]) == {"cda_m2", "crr"}


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"crr": 0.0158}, ["Crr 0.0158 is high", "mass", "efficiency", "wind", "elevation"]),
        ({"crr": 0.001}, ["Crr 0.0010 is low"]),
        ({"cda_m2": 0.9}, ["CdA 0.900 m² is high", "wind", "air density"]),
        ({"cda_m2": 0.1}, ["CdA 0.100 m² is low"]),
    ],
)
def test_implausible_values_are_warned_with_causes(
    synthetic_fit: cal.Calibration, changes: dict[str, float], words: list[str]
) -> None:
    assert cal.plausibility_warnings(synthetic_fit) == []  # the synthetic rider's 0.30 m² and 0.005
    odd = dataclasses.replace(synthetic_fit, **changes)
    warnings = cal.plausibility_warnings(odd)
    assert len(warnings) == 1
    for word in words:
        assert word in warnings[0]
    assert warnings == odd.to_dict(series=False)["warnings"]
    assert f"warning: {warnings[0]}" in calibrate_command.summary(odd)


def test_plot_virtual_elevation(synthetic_fit: cal.Calibration, tmp_path: Path) -> None:
    figure = cal.plot_virtual_elevation(synthetic_fit, tmp_path / "ve.png")
    assert len(figure.axes) == 2
    assert (tmp_path / "ve.png").stat().st_size > 10_000


def test_command_writes_json_rider_and_plot(synthetic: rides.Ride, tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    calibrate_command.add_parser(parser.add_subparsers())
    csv = write_csv(synthetic, tmp_path / "ride.csv")
    out = tmp_path / "out"
    args = parser.parse_args(
        ["calibrate", str(csv), "--mass", str(MASS_KG), "--air-density", "1.2", "--json", str(out / "cal.json"),
         "--rider-toml", str(out / "rider.toml"), "--plot", str(out / "ve.png"), "--max-power", "900",
         "--bootstrap", "50"]
    )  # fmt: skip
    args.command(args)
    data = json.loads((out / "cal.json").read_text(encoding="utf-8"))
    assert data["cda_m2"] == pytest.approx(TRUE_CDA_M2, rel=0.03)
    assert data["cda_interval_m2"][0] < data["cda_m2"] < data["cda_interval_m2"][1]
    assert data["crr_interval"][0] < data["crr"] < data["crr_interval"][1]
    assert data["air_density_kg_per_m3"] == 1.2
    assert "max_power_w = 900.0" in (out / "rider.toml").read_text(encoding="utf-8")
    assert (out / "ve.png").exists()


def test_command_with_a_known_wind(synthetic: rides.Ride, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = write_csv(synthetic, tmp_path / "ride.csv")
    args = argparse.Namespace(
        ride=str(csv), mass=MASS_KG, air_density=1.2, wind=f"{WIND_SPEED_MPS}@{WIND_FROM_DEG}", json=None,
        rider_toml=None, plot=None, max_power=None, efficiency=EFFICIENCY, bootstrap=50,
    )  # fmt: skip
    calibrate_command.run(args)
    printed = capsys.readouterr().out
    assert "CdA" in printed
    assert "3.0 m/s from 250" in printed


@pytest.mark.skipif(not REAL_RIDE.exists(), reason="the bundled ride optivelo/data/4078723797.fit is not installed")
def test_real_ride_gives_plausible_values() -> None:
    ride = rides.read_ride(REAL_RIDE)
    assert len(ride) > 8000
    assert ride.has_position
    fit = cal.calibrate(ride, REAL_RIDE_MASS_KG, bootstrap_resamples=100)
    assert 0.2 < fit.cda_m2 < 0.45
    assert 0.002 < fit.crr < 0.012
    assert fit.cda_interval_m2[0] < fit.cda_m2 < fit.cda_interval_m2[1]
    assert fit.crr_interval[0] < fit.crr < fit.crr_interval[1]
    assert fit.cda_interval_m2[1] - fit.cda_interval_m2[0] < 0.3
    assert 1.10 < fit.air_density_kg_per_m3 < 1.22  # 229-568 m at 13-19 degC
    assert fit.duration_used_s > 3600.0
