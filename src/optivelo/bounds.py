"""The physical ranges input must lie in, in one place.

Every reader and loader checks its values against these bounds once, where the
input becomes trusted, and refuses anything outside with an
:class:`~optivelo.errors.InputError` naming the key (or the file and point), the
value and the range. The bounds are wide -- they keep out what cannot be a ride
on Earth (a latitude of 91 degrees, an elevation of 8,848 km, a rider of 1e308 N),
not what is merely unusual.

Examples
--------
>>> ELEVATION_M.check("course.elevation_m", 1051.0)
1051.0
>>> ELEVATION_M.check("course.elevation_m", 8.848e6)
Traceback (most recent call last):
...
optivelo.errors.InputError: course.elevation_m: 8.848e+06 m is not within -450 to 9000 m (an elevation on Earth)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from optivelo.errors import InputError

__all__ = [
    "BOUNDS",
    "CRR",
    "DRAG_AREA_M2",
    "DRAG_COEFFICIENT_KG_PER_M",
    "ELEVATION_M",
    "ENERGY_J",
    "LATITUDE_DEG",
    "LENGTH_M",
    "LONGITUDE_DEG",
    "MASS_KG",
    "MAX_GAP_M",
    "MAX_GRID_POINTS",
    "POWER_W",
    "RESOLUTION_M",
    "ROLLING_FORCE_N",
    "SPEED_MPS",
    "START_SPEED_MPS",
    "TELEPORT_STEP_M",
    "TIME_S",
    "WEIGHT_N",
    "WORK_J",
    "Bound",
    "check_grid_points",
]


@dataclass(frozen=True)
class Bound:
    """A closed range ``[low, high]`` of a quantity (the low end open if ``low_open``).

    Attributes
    ----------
    low, high : float
        The ends, in the quantity's SI unit.
    unit : str
        The unit, for messages.
    what : str
        What a valid value is, for messages (e.g. ``"a latitude"``).
    low_open : bool
        Whether ``low`` itself is excluded (a mass must be above 0).
    """

    low: float
    high: float
    unit: str
    what: str
    low_open: bool = False

    def contains(self, value: float) -> bool:
        """Whether ``value`` is a finite number in the range."""
        above = value > self.low if self.low_open else value >= self.low
        return math.isfinite(value) and above and value <= self.high

    def describe(self) -> str:
        """The range for messages, e.g. ``"within -450 to 9000 m"`` or ``"above 0 and at most 500 kg"``."""
        unit = f" {self.unit}" if self.unit else ""
        if self.low_open:
            return f"above {self.low:g} and at most {self.high:g}{unit}"
        return f"within {self.low:g} to {self.high:g}{unit}"

    def check(self, key: str, value: float, where: str = "") -> float:
        """Give ``value`` as a float, or raise :class:`~optivelo.errors.InputError` naming ``key`` (and ``where``).

        Parameters
        ----------
        key : str
            The key, or the file, at fault.
        value : float
            The value given.
        where : str
            Where in the file, e.g. ``"point 12 (track 1, segment 1): "``.
        """
        number = float(value)
        if not self.contains(number):
            unit = f" {self.unit}" if self.unit else ""
            shown = f"{number:g}{unit}" if math.isfinite(number) else f"{number!r} (not a finite number)"
            raise InputError(key, f"{where}{shown} is not {self.describe()} ({self.what})")
        return number


LATITUDE_DEG = Bound(-90.0, 90.0, "deg", "a latitude on WGS84")
LONGITUDE_DEG = Bound(-180.0, 180.0, "deg", "a longitude on WGS84")
ELEVATION_M = Bound(-450.0, 9000.0, "m", "an elevation on Earth")
SPEED_MPS = Bound(0.0, 40.0, "m/s", "a speed on a bicycle, at most 144 km/h", low_open=True)
START_SPEED_MPS = Bound(0.0, 40.0, "m/s", "a speed at the start, 0 for a standing start, at most 144 km/h")
MASS_KG = Bound(0.0, 500.0, "kg", "the mass of rider plus bicycle", low_open=True)
WEIGHT_N = Bound(0.0, 5000.0, "N", "the weight of rider plus bicycle", low_open=True)
POWER_W = Bound(0.0, 5000.0, "W", "a rider's power", low_open=True)
WORK_J = Bound(0.0, 1e6, "J", "a rider's W', about 20,000 J", low_open=True)
DRAG_COEFFICIENT_KG_PER_M = Bound(0.0, 5.0, "kg/m", "a drag coefficient, the paper uses 0.189", low_open=True)
DRAG_AREA_M2 = Bound(0.0, 5.0, "m^2", "a drag area, about 0.25 on a road bike", low_open=True)
ROLLING_FORCE_N = Bound(0.0, 1000.0, "N", "a rolling resistance, the paper uses 5")
CRR = Bound(0.0, 0.1, "", "a rolling resistance coefficient, about 0.004 on a road tyre")
TIME_S = Bound(0.0, 1e6, "s", "the time of a ride, at most 11.5 days", low_open=True)
ENERGY_J = Bound(0.0, 1e9, "J", "the energy of a ride, at most 1,000,000 kJ", low_open=True)
LENGTH_M = Bound(0.0, 1e7, "m", "the length of a course, at most 10,000 km", low_open=True)
RESOLUTION_M = Bound(0.01, 1e6, "m", "a grid step")
MAX_GAP_M = Bound(0.0, 1e6, "m", "the largest gap bridged between the pieces of a file")
BOUNDS = {
    "latitude_deg": LATITUDE_DEG,
    "longitude_deg": LONGITUDE_DEG,
    "elevation_m": ELEVATION_M,
    "speed_mps": SPEED_MPS,
    "mass_kg": MASS_KG,
    "weight_n": WEIGHT_N,
    "power_w": POWER_W,
    "w_prime_j": WORK_J,
    "drag_coefficient_kg_per_m": DRAG_COEFFICIENT_KG_PER_M,
    "cda_m2": DRAG_AREA_M2,
    "rolling_force_n": ROLLING_FORCE_N,
    "crr": CRR,
    "time_s": TIME_S,
    "energy_j": ENERGY_J,
    "length_m": LENGTH_M,
    "resolution_m": RESOLUTION_M,
    "max_gap_m": MAX_GAP_M,
}
"""Every bound by the quantity it bounds, for the documentation."""

TELEPORT_STEP_M = 20_000.0
"""A step between consecutive points of a piece longer than this is a teleport [m]: the piece is split there,
as at a gap between pieces (a GPS glitch, or two recordings glued together)."""

MAX_GRID_POINTS = 2_000_000
"""The most points a course grid may have (40 km at 2 cm, 20,000 km at 10 m); checked before allocating."""


def check_grid_points(length_m: float, resolution_m: float, key: str = "course.resolution_m") -> int:
    """The number of points of a uniform grid over ``length_m`` at steps of at most ``resolution_m``, checked.

    Parameters
    ----------
    length_m : float
        The course's length [m], finite and positive.
    resolution_m : float
        The grid step [m], positive.
    key : str
        The key naming the step in a message.

    Raises
    ------
    InputError
        If the grid would have more than :data:`MAX_GRID_POINTS` points, saying how to coarsen.

    Examples
    --------
    >>> check_grid_points(40_000.0, 10.0)
    4001
    """
    LENGTH_M.check("course.length_m", length_m)
    count = max(2, math.ceil(length_m / resolution_m - 1e-9) + 1)
    if count > MAX_GRID_POINTS:
        coarsest = length_m / (MAX_GRID_POINTS - 1)
        raise InputError(
            key,
            f"a course of {length_m / 1000.0:.6g} km at a step of {resolution_m:g} m needs {count:,} grid points, "
            f"more than the {MAX_GRID_POINTS:,} allowed; coarsen resolution_m (optivelo plan --resolution) "
            f"to at least {coarsest:.3g} m",
        )
    return count
