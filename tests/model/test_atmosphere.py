"""Air density (CIPM-2007, standard atmosphere) and resistances along the course."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import optivelo as ov
from optivelo import InputError
from optivelo.model.atmosphere import (
    Surface,
    air_density_at_altitude,
    air_density_kg_per_m3,
    drag_coefficient_field,
    rolling_force_field,
    saturation_vapour_pressure_pa,
    standard_pressure_pa,
)

# Independent values: CoolProp 7 HAPropsSI("Vha", ...) (Hyland-Wexler humid-air model), inverted to a density
# [kg/m^3], for (temperature [degC], pressure [Pa], relative humidity [-]).
COOLPROP_DENSITIES = [
    (20.0, 101325.0, 0.0, 1.2046031),
    (20.0, 101325.0, 0.5, 1.1993593),
    (15.0, 101325.0, 0.0, 1.2255675),
    (30.0, 95000.0, 0.8, 1.0773277),
]


@pytest.mark.parametrize(("temperature_c", "pressure_pa", "humidity", "expected"), COOLPROP_DENSITIES)
def test_cipm_2007_density_agrees_with_coolprop(
    temperature_c: float, pressure_pa: float, humidity: float, expected: float
) -> None:
    # the two models differ by a few parts in 1e5; CIPM-2007 claims 2.2e-5 (k=1)
    assert float(air_density_kg_per_m3(temperature_c, pressure_pa, humidity)) == pytest.approx(expected, rel=1e-4)


def test_ideal_gas_limit() -> None:
    # dry air at 20 degC, 101325 Pa: the ideal gas gives 1.20410 kg/m^3; real air is 0.036 % denser (Z < 1)
    ideal = 101325.0 * 28.96546e-3 / (8.314472 * 293.15)
    assert float(air_density_kg_per_m3(20.0, 101325.0)) / ideal == pytest.approx(1.00036, abs=2e-5)


def test_saturation_vapour_pressure_near_iapws() -> None:
    # IAPWS-95 (CoolProp): 2339.32 Pa at 20 degC, 7384.94 Pa at 40 degC
    assert_allclose(saturation_vapour_pressure_pa([20.0, 40.0]), [2339.32, 7384.94], rtol=2e-4)


def test_standard_atmosphere() -> None:
    # ISO 2533 tables: 89874.6 Pa at 1000 m, 79495.2 Pa at 2000 m
    assert_allclose(standard_pressure_pa([0.0, 1000.0, 2000.0]), [101325.0, 89874.6, 79495.2], rtol=1e-5)
    density = air_density_at_altitude([0.0, 1000.0, 2000.0])
    # ISA densities 1.2250, 1.1117, 1.0066 kg/m^3 (an ideal gas): within 0.05 %
    assert_allclose(density, [1.2250, 1.1117, 1.0066], rtol=5e-4)


def test_humid_air_is_lighter_and_heat_thins_it() -> None:
    dry, humid = air_density_kg_per_m3(25.0, 100000.0, [0.0, 1.0])
    assert humid < dry
    assert air_density_at_altitude(500.0, temperature_c=30.0) < air_density_at_altitude(500.0, temperature_c=0.0)


@pytest.mark.parametrize(
    ("arguments", "key"),
    [((20.0, 101325.0, 1.5), "relative_humidity"), ((80.0, 101325.0, 0.0), "temperature_c"),
     ((20.0, 5000.0, 0.0), "pressure_pa")],
)  # fmt: skip
def test_out_of_range_weather_names_the_key(arguments: tuple[float, float, float], key: str) -> None:
    with pytest.raises(InputError, match=rf"atmosphere\.{key}"):
        air_density_kg_per_m3(*arguments)


def test_drag_coefficient_follows_the_elevation() -> None:
    course = ov.maronski1994_fig2(length_m=4000.0, hill_height_m=400.0, resolution_m=50.0)
    field = drag_coefficient_field(0.3, course, temperature_c=15.0)
    x = course.distance_m
    expected = 0.5 * 0.3 * air_density_at_altitude(course.elevation_m(x), 15.0)
    assert_allclose(field(x), expected, rtol=1e-12)
    assert field(2000.0) > field(0.0)  # the valley floor, 400 m lower: denser air
    # the isothermal barometric formula: exp(400 m / H), H = R T / (M g) = 8.43 km at 15 degC, gives 1.0486
    assert float(field(2000.0) / field(0.0)) == pytest.approx(1.048, abs=2e-3)


def test_rolling_force_with_surfaces_is_smooth_and_keeps_the_work() -> None:
    weight = 80.0 * 9.81
    field = rolling_force_field(0.004, 80.0, 9.81, [Surface(1000.0, 2000.0, 0.012), Surface(3000.0, 3500.0, 0.008)])
    crr = np.array([0.004, 0.012, 0.004, 0.008, 0.004])
    assert_allclose(field([0.0, 1500.0, 2500.0, 3250.0, 4000.0]), crr * weight)
    x = np.linspace(0.0, 4000.0, 400_001)
    values = field(x)
    assert np.max(np.abs(np.diff(values))) < 0.01  # no jump (a sharp step would be 6.3 N)
    work = np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(x))
    assert work == pytest.approx((0.004 * 2500.0 + 0.012 * 1000.0 + 0.008 * 500.0) * weight, rel=1e-9)
    assert_allclose(field.derivative([970.0, 1000.0]), [0.0, 1.5 * 0.008 * weight / 50.0], atol=1e-12)


def test_no_surfaces_is_constant() -> None:
    assert rolling_force_field(0.005, 70.0, 9.81).constant_value == pytest.approx(0.005 * 70.0 * 9.81)


def test_overlapping_surfaces_and_long_transitions_are_errors() -> None:
    with pytest.raises(InputError, match="overlap"):
        rolling_force_field(0.004, 80.0, 9.81, [Surface(0.0, 100.0, 0.01), Surface(50.0, 200.0, 0.01)])
    with pytest.raises(InputError, match=r"surface\.transition_m"):
        rolling_force_field(0.004, 80.0, 9.81, [Surface(0.0, 10.0, 0.01)])
    with pytest.raises(InputError, match=r"surface\.crr"):
        Surface(0.0, 10.0, 0.2)
