r"""Air density from the weather or the altitude, and resistances that vary along the course.

The paper's drag coefficient is :math:`d = \tfrac12 \rho C_D S` (eq. 5b): with the
drag area :math:`C_D S` of the rider fixed, ``d`` follows the air density
:math:`\rho`, which falls by about 1 % per 100 m of climb. On a course that
climbs a thousand metres ``d(x)`` therefore varies by a tenth, and with it the
cruise speed of eq. (19) (corollary 2 of the paper no longer holds exactly).

* :func:`air_density_kg_per_m3` -- moist air from temperature, pressure and
  relative humidity by the CIPM-2007 formula [1]_ (an ideal gas corrected by the
  compressibility factor ``Z``, water vapour by the saturation vapour pressure
  and the enhancement factor);
* :func:`standard_pressure_pa` -- pressure from the altitude by the standard
  atmosphere's barometric formula, :math:`p = p_0 (1 - 2.25577 \cdot 10^{-5} h)^{5.25588}`
  (ISO 2533; troposphere, temperature falling 6.5 K per km);
* :func:`drag_coefficient_field` -- ``d(x)`` along a course from its elevation;
* :func:`rolling_force_field` -- ``F(x) = C_rr(x) m g`` with surfaces by distance range.

References
----------
.. [1] A. Picard, R. S. Davis, M. Gläser, K. Fujii, "Revised formula for the
   density of moist air (CIPM-2007)", Metrologia 45, 149-155, 2008.
   https://doi.org/10.1088/0026-1394/45/2/004
.. [2] ISO 2533:1975, Standard Atmosphere.

Examples
--------
>>> round(float(air_density_kg_per_m3(20.0, 101325.0)), 4)      # dry air at 20 degC
1.2046
>>> round(standard_pressure_pa(1000.0))
89875
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.course import Course
from optivelo.model.fields import Field

__all__ = [
    "SEA_LEVEL_PRESSURE_PA",
    "SEA_LEVEL_TEMPERATURE_C",
    "Surface",
    "air_density_at_altitude",
    "air_density_kg_per_m3",
    "drag_coefficient_field",
    "rolling_force_field",
    "saturation_vapour_pressure_pa",
    "standard_pressure_pa",
    "standard_temperature_c",
]


SEA_LEVEL_PRESSURE_PA = 101325.0
"""Standard pressure at sea level [Pa]."""
SEA_LEVEL_TEMPERATURE_C = 15.0
"""Standard temperature at sea level [degC]."""
LAPSE_RATE_K_PER_M = 0.0065
"""Fall of the standard temperature with altitude in the troposphere [K/m]."""
_KELVIN = 273.15

# CIPM-2007 (Picard et al. 2008), the constants of its appendix A.
_GAS_CONSTANT = 8.314472  # J / (mol K)
_MOLAR_MASS_WATER = 18.01528e-3  # kg / mol
_SATURATION = (1.2378847e-5, -1.9121316e-2, 33.93711047, -6.3431645e3)  # A [K^-2], B [K^-1], C, D [K]
_ENHANCEMENT = (1.00062, 3.14e-8, 5.6e-7)  # alpha, beta [Pa^-1], gamma [K^-2]
_COMPRESSIBILITY = {
    "a0": 1.58123e-6, "a1": -2.9331e-8, "a2": 1.1043e-10,
    "b0": 5.707e-6, "b1": -2.051e-8, "c0": 1.9898e-4, "c1": -2.376e-6,
    "d": 1.83e-11, "e": -0.765e-8,
}  # fmt: skip


def saturation_vapour_pressure_pa(temperature_c: ArrayLike) -> FloatArray:
    r"""Saturation vapour pressure of water over a plane liquid surface [Pa] (CIPM-2007, eq. A1.3).

    .. math:: p_{sv} = \exp(A T^2 + B T + C + D / T)

    Parameters
    ----------
    temperature_c : array_like
        Temperature [degC].

    Examples
    --------
    >>> round(float(saturation_vapour_pressure_pa(20.0)), 1)
    2339.2
    """
    a, b, c, d = _SATURATION
    kelvin = np.asarray(temperature_c, dtype=float) + _KELVIN
    return np.exp(a * kelvin**2 + b * kelvin + c + d / kelvin)


def air_density_kg_per_m3(
    temperature_c: ArrayLike,
    pressure_pa: ArrayLike,
    relative_humidity: ArrayLike = 0.0,
    co2_mole_fraction: float = 0.0004,
) -> FloatArray:
    r"""Density of moist air [kg/m^3] by the CIPM-2007 formula (eq. 1 of [1]_).

    .. math:: \rho = \frac{p M_a}{Z R T} \left(1 - x_v \left(1 - \frac{M_v}{M_a}\right)\right),
              \qquad x_v = h f(p, t) \frac{p_{sv}(T)}{p}

    Parameters
    ----------
    temperature_c : array_like
        Air temperature ``t`` [degC], between -50 and 60.
    pressure_pa : array_like
        Air pressure ``p`` (at the rider, not reduced to sea level) [Pa].
    relative_humidity : array_like
        Relative humidity ``h`` [-], from 0 (dry) to 1 (saturated).
    co2_mole_fraction : float
        Mole fraction of carbon dioxide [-] (400 ppm by default).

    Raises
    ------
    InputError
        For a temperature, pressure or humidity out of range.

    Examples
    --------
    >>> round(float(air_density_kg_per_m3(20.0, 101325.0, 0.5)), 4)
    1.1993
    """
    t = np.asarray(temperature_c, dtype=float)
    p = np.asarray(pressure_pa, dtype=float)
    h = np.asarray(relative_humidity, dtype=float)
    _in_range("atmosphere.temperature_c", t, -50.0, 60.0, "degC")
    _in_range("atmosphere.pressure_pa", p, 30_000.0, 110_000.0, "Pa")
    _in_range("atmosphere.relative_humidity", h, 0.0, 1.0, "(a fraction: 0.5 = 50 %)")
    kelvin = t + _KELVIN
    alpha, beta, gamma = _ENHANCEMENT
    vapour = h * (alpha + beta * p + gamma * t**2) * saturation_vapour_pressure_pa(t) / p
    k = _COMPRESSIBILITY
    z = (
        1.0
        - p / kelvin * (k["a0"] + k["a1"] * t + k["a2"] * t**2 + (k["b0"] + k["b1"] * t) * vapour
                        + (k["c0"] + k["c1"] * t) * vapour**2)
        + (p / kelvin) ** 2 * (k["d"] + k["e"] * vapour**2)
    )  # fmt: skip
    molar_mass_air = (28.96546 + 12.011 * (co2_mole_fraction - 0.0004)) * 1e-3
    dry_fraction = 1.0 - vapour * (1.0 - _MOLAR_MASS_WATER / molar_mass_air)
    return p * molar_mass_air / (z * _GAS_CONSTANT * kelvin) * dry_fraction


def standard_pressure_pa(altitude_m: ArrayLike, sea_level_pressure_pa: float = SEA_LEVEL_PRESSURE_PA) -> FloatArray:
    r"""Air pressure at an altitude by the standard atmosphere [Pa].

    .. math:: p = p_0 (1 - 2.25577 \cdot 10^{-5} h)^{5.25588}

    Parameters
    ----------
    altitude_m : array_like
        Altitude above sea level ``h`` [m], up to 11 km (the troposphere).
    sea_level_pressure_pa : float
        ``p_0`` [Pa]: the standard 101325 Pa, or the day's pressure reduced to
        sea level (QNH, as weather reports give it).
    """
    h = np.asarray(altitude_m, dtype=float)
    _in_range("course.elevation_m", h, -500.0, 11_000.0, "m for the standard atmosphere")
    return sea_level_pressure_pa * (1.0 - 2.25577e-5 * h) ** 5.25588


def standard_temperature_c(altitude_m: ArrayLike) -> FloatArray:
    """Temperature at an altitude by the standard atmosphere [degC]: 15 degC at sea level, -6.5 K per km."""
    return SEA_LEVEL_TEMPERATURE_C - LAPSE_RATE_K_PER_M * np.asarray(altitude_m, dtype=float)


def air_density_at_altitude(
    altitude_m: ArrayLike,
    temperature_c: float | None = None,
    relative_humidity: float = 0.0,
    sea_level_pressure_pa: float = SEA_LEVEL_PRESSURE_PA,
) -> FloatArray:
    """Air density at altitudes [kg/m^3]: standard pressure, and the day's temperature or the standard one.

    Parameters
    ----------
    altitude_m : array_like
        Altitudes [m].
    temperature_c : float, optional
        The temperature along the course [degC]; the standard atmosphere's
        (falling 6.5 K per km) when omitted.
    relative_humidity : float
        Relative humidity [-], 0 to 1.
    sea_level_pressure_pa : float
        Pressure reduced to sea level [Pa].

    Examples
    --------
    The standard atmosphere's 1.225 kg/m^3 at sea level is an ideal gas; real
    dry air at 15 degC is 0.04 % denser:

    >>> np.round(air_density_at_altitude([0.0, 1000.0]), 4).tolist()
    [1.2255, 1.1121]
    """
    h = np.asarray(altitude_m, dtype=float)
    temperature = standard_temperature_c(h) if temperature_c is None else np.full(h.shape, float(temperature_c))
    return air_density_kg_per_m3(temperature, standard_pressure_pa(h, sea_level_pressure_pa), relative_humidity)


def drag_coefficient_field(
    cda_m2: float,
    course: Course,
    temperature_c: float | None = None,
    relative_humidity: float = 0.0,
    sea_level_pressure_pa: float = SEA_LEVEL_PRESSURE_PA,
) -> Field:
    r"""The drag coefficient along a course, :math:`d(x) = \tfrac12 \rho(h(x)) C_D S` [kg/m] (eq. 5b).

    The density is taken at the course's elevation at its grid points (see
    :func:`air_density_at_altitude`) and interpolated between them (PCHIP).

    Parameters
    ----------
    cda_m2 : float
        Drag area :math:`C_D S` [m^2].
    course : Course
        The course; its elevation is the altitude above sea level.
    temperature_c, relative_humidity, sea_level_pressure_pa
        The weather, as for :func:`air_density_at_altitude`.
    """
    if not math.isfinite(cda_m2) or cda_m2 <= 0.0:
        raise InputError(
            "resistance.cda_m2", f"must be a positive area in m^2 (about 0.25 on a road bike), got {cda_m2!r}"
        )
    x = course.distance_m
    density = air_density_at_altitude(course.elevation_m(x), temperature_c, relative_humidity, sea_level_pressure_pa)
    return Field.from_samples(x, 0.5 * density * cda_m2)


@dataclass(frozen=True)
class Surface:
    """A stretch of the course with its own rolling resistance coefficient.

    Parameters
    ----------
    start_m, end_m : float
        Where it begins and ends [m].
    crr : float
        Its rolling resistance coefficient [-] (0.004 on smooth tarmac, 0.008-0.012 on gravel).
    """

    start_m: float
    end_m: float
    crr: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_m) and math.isfinite(self.end_m) and self.start_m < self.end_m):
            raise InputError("surface", f"needs start_m < end_m in m, got {self.start_m!r} to {self.end_m!r}")
        if not math.isfinite(self.crr) or not 0.0 <= self.crr < 0.1:
            raise InputError("surface.crr", f"must lie in [0, 0.1) (about 0.004 on a road tyre), got {self.crr!r}")


def rolling_force_field(
    crr: float,
    mass_kg: float,
    gravity_mps2: float,
    surfaces: Sequence[Surface] = (),
    transition_m: float = 50.0,
) -> Field:
    r"""Rolling resistance along the course, :math:`F(x) = C_{rr}(x)\, m g` [N].

    ``crr`` holds outside the surfaces. At each end of a surface the
    coefficient changes over ``transition_m`` centred on it by a cubic smooth
    step :math:`3 s^2 - 2 s^3`, so ``F`` and its derivative stay continuous (a
    power program computed from it has no jump), while the total work over a
    surface is the same as with a sharp step.

    Parameters
    ----------
    crr : float
        Rolling resistance coefficient off the surfaces [-].
    mass_kg : float
        Mass of rider and bicycle [kg].
    gravity_mps2 : float
        Gravitational acceleration [m/s^2].
    surfaces : sequence of Surface
        Stretches with their own coefficient, not overlapping.
    transition_m : float
        Length over which the coefficient changes [m], at most the shortest surface.

    Examples
    --------
    >>> field = rolling_force_field(0.004, 80.0, 9.81, [Surface(1000.0, 2000.0, 0.010)])
    >>> np.round(field([0.0, 1000.0, 1500.0, 2500.0]), 3).tolist()
    [3.139, 5.494, 7.848, 3.139]
    """
    if not math.isfinite(crr) or not 0.0 <= crr < 0.1:
        raise InputError("resistance.crr", f"must lie in [0, 0.1) (about 0.004 on a road tyre), got {crr!r}")
    ordered = sorted(surfaces, key=lambda s: s.start_m)
    for before, after in pairwise(ordered):
        if after.start_m < before.end_m:
            raise InputError(
                "surface", f"{before.start_m:g}-{before.end_m:g} m and {after.start_m:g}-{after.end_m:g} m overlap"
            )
    shortest = min((s.end_m - s.start_m for s in ordered), default=math.inf)
    if not math.isfinite(transition_m) or not 0.0 < transition_m <= shortest:
        raise InputError(
            "surface.transition_m",
            f"must be positive and at most the shortest surface, {shortest:g} m; got {transition_m!r}",
        )
    weight = mass_kg * gravity_mps2
    steps = [(s.start_m, s.crr - crr) for s in ordered] + [(s.end_m, crr - s.crr) for s in ordered]
    if not steps:
        return Field.constant(crr * weight)

    def value(x: FloatArray) -> FloatArray:
        total = np.full(np.shape(x), crr)
        for at, change in steps:
            total = total + change * _smooth_step((x - at) / transition_m + 0.5)
        return weight * total

    def slope(x: FloatArray) -> FloatArray:
        total = np.zeros(np.shape(x))
        for at, change in steps:
            total = total + change * _smooth_step_slope((x - at) / transition_m + 0.5) / transition_m
        return weight * total

    return Field.from_function(value, slope)


def _smooth_step(s: FloatArray) -> FloatArray:
    """``3 s^2 - 2 s^3`` on [0, 1], 0 below and 1 above."""
    u = np.clip(s, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _smooth_step_slope(s: FloatArray) -> FloatArray:
    """Derivative of :func:`_smooth_step`."""
    u = np.clip(s, 0.0, 1.0)
    return 6.0 * u * (1.0 - u)


def _in_range(key: str, values: FloatArray, low: float, high: float, unit: str) -> None:
    """Raise :class:`~optivelo.errors.InputError` for ``key`` unless all values are finite and in [low, high]."""
    if not np.all(np.isfinite(values)) or np.any(values < low) or np.any(values > high):
        bad = values[~(np.isfinite(values) & (values >= low) & (values <= high))].flat[0]
        raise InputError(key, f"must lie between {low:g} and {high:g} {unit}, got {float(bad)!r}")
