"""Recorded rides (FIT, TCX, CSV) as columns of samples, for calibration and fitness.

A ride is what a device recorded, one value per sample: time, distance, speed,
power, elevation, and where recorded the position and the air temperature.
"""

from __future__ import annotations

import io
import math
import os
import struct
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.bounds import ELEVATION_M, LATITUDE_DEG, LONGITUDE_DEG
from optivelo.errors import InputError
from optivelo.io.track import read_bytes

__all__ = ["RIDE_COLUMNS", "Ride", "read_ride"]

RIDE_COLUMNS = ("time_s", "distance_m", "speed_mps", "power_w", "elevation_m")
"""Required columns of a ride CSV; ``latitude_deg``, ``longitude_deg`` and ``temperature_c`` are optional."""

_OPTIONAL_COLUMNS = ("latitude_deg", "longitude_deg", "temperature_c")


@dataclass(frozen=True)
class Ride:
    """A recorded ride: one value per sample, NaN where the device recorded none.

    Attributes
    ----------
    time_s : ndarray
        Time since the first sample [s], increasing.
    distance_m : ndarray
        Distance ridden [m].
    speed_mps : ndarray
        Speed [m/s].
    power_w : ndarray
        Power at the crank or hub [W].
    elevation_m : ndarray
        Elevation [m].
    latitude_deg, longitude_deg : ndarray
        Position [deg]; all NaN for a ride without one.
    temperature_c : ndarray
        Air temperature [degC]; all NaN when not recorded.
    source : str
        Where the ride comes from, for messages.
    """

    time_s: FloatArray
    distance_m: FloatArray
    speed_mps: FloatArray
    power_w: FloatArray
    elevation_m: FloatArray
    latitude_deg: FloatArray
    longitude_deg: FloatArray
    temperature_c: FloatArray
    source: str = "ride"

    @classmethod
    def from_arrays(
        cls,
        time_s: ArrayLike,
        distance_m: ArrayLike,
        speed_mps: ArrayLike,
        power_w: ArrayLike,
        elevation_m: ArrayLike,
        latitude_deg: ArrayLike | None = None,
        longitude_deg: ArrayLike | None = None,
        temperature_c: ArrayLike | None = None,
        source: str = "ride",
    ) -> Ride:
        """A ride from its columns, the optional ones NaN when omitted.

        Parameters
        ----------
        time_s, distance_m, speed_mps, power_w, elevation_m : array_like
            Time [s], distance [m], speed [m/s], power [W] and elevation [m] of each sample.
        latitude_deg, longitude_deg : array_like, optional
            Position [deg].
        temperature_c : array_like, optional
            Air temperature [degC].
        source : str
            Where the ride comes from, for messages.

        Raises
        ------
        InputError
            For columns of different lengths, or times that do not increase.

        Examples
        --------
        >>> ride = Ride.from_arrays([0, 1], [0, 8], [8, 8], [200, 210], [100, 100.1])
        >>> ride.has_position, len(ride)
        (False, 2)
        """
        time = np.asarray(time_s, dtype=float)
        columns = [np.asarray(values, dtype=float) for values in (distance_m, speed_mps, power_w, elevation_m)]
        optional = [
            np.full(time.shape, math.nan) if values is None else np.asarray(values, dtype=float)
            for values in (latitude_deg, longitude_deg, temperature_c)
        ]
        for name, values in zip(RIDE_COLUMNS[1:] + _OPTIONAL_COLUMNS, columns + optional, strict=True):
            if values.shape != time.shape or time.ndim != 1:
                raise InputError(f"{source}: {name}", f"has shape {values.shape}, time_s has {time.shape}")
        if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0.0):
            raise InputError(f"{source}: time_s", "must be finite and increase from sample to sample")
        distance, speed, power, elevation = columns
        latitude, longitude, temperature = optional
        for name, values, bound in (
            ("elevation_m", elevation, ELEVATION_M),
            ("latitude_deg", latitude, LATITUDE_DEG),
            ("longitude_deg", longitude, LONGITUDE_DEG),
        ):
            outside = ~np.isnan(values) & ~((values >= bound.low) & (values <= bound.high))
            if np.any(outside):
                i = int(np.argmax(outside))
                bound.check(f"{source}: {name}", float(values[i]), f"sample {i + 1} (t = {time[i] - time[0]:g} s): ")
        for name, values in (("distance_m", distance), ("speed_mps", speed), ("power_w", power)):
            if np.any(np.isinf(values)):
                i = int(np.argmax(np.isinf(values)))
                raise InputError(f"{source}: {name}", f"sample {i + 1}: {values[i]!r} is not a finite number")
        return cls(time, distance, speed, power, elevation, latitude, longitude, temperature, source)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def has_position(self) -> bool:
        """Whether most samples have a position (needed for headings, hence for a wind vector)."""
        return bool(np.mean(np.isfinite(self.latitude_deg) & np.isfinite(self.longitude_deg)) > 0.5)


def read_ride(path: str | os.PathLike[str]) -> Ride:
    """Read a recorded ride from a FIT, TCX or CSV file.

    FIT ``record`` messages give ``timestamp``, ``distance``, ``enhanced_speed``
    (or ``speed``), ``power``, ``enhanced_altitude`` (or ``altitude``),
    ``position_lat``/``position_long`` and ``temperature``; TCX trackpoints give
    ``Time``, ``DistanceMeters``, ``AltitudeMeters``, ``Position`` and the
    ``Speed`` and ``Watts`` of their extensions; a CSV has the columns
    :data:`RIDE_COLUMNS` and optionally ``latitude_deg``, ``longitude_deg``,
    ``temperature_c`` (empty cells are missing values). A missing speed is
    derived from the distance.

    Parameters
    ----------
    path : str or path-like
        The ride file.

    Raises
    ------
    InputError
        Naming the file: missing, unreadable, of an unknown kind, or without timestamps.
    """
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix == ".fit":
        columns = _read_fit(file)
    elif suffix == ".tcx":
        columns = _read_tcx(file)
    elif suffix == ".csv":
        columns = _read_csv(file)
    else:
        raise InputError(str(file), f"unknown kind of ride file {suffix!r}; give a .fit, .tcx or .csv file")
    timed = np.isfinite(columns["time_s"])  # a sample without a time is not part of the ride
    time = columns["time_s"][timed]
    order = np.argsort(time, kind="stable")
    keep = np.concatenate([[True], np.diff(time[order]) > 0.0]) if time.size else np.zeros(0, dtype=bool)
    if np.count_nonzero(keep) < 2:
        raise InputError(str(file), "holds fewer than two timed samples; a ride needs timestamps")
    values = {name: column[timed][order][keep] for name, column in columns.items()}
    speed = values["speed_mps"]
    if np.all(np.isnan(speed)):
        speed = np.gradient(values["distance_m"], values["time_s"])
    return Ride.from_arrays(
        values["time_s"], values["distance_m"], speed, values["power_w"], values["elevation_m"],
        values["latitude_deg"], values["longitude_deg"], values["temperature_c"], source=str(file),
    )  # fmt: skip


def _read_fit(file: Path) -> dict[str, FloatArray]:
    """Columns of a FIT file's ``record`` messages (see :func:`read_ride`)."""
    import fitdecode

    names = {
        "distance_m": ("distance",),
        "speed_mps": ("enhanced_speed", "speed"),
        "power_w": ("power",),
        "elevation_m": ("enhanced_altitude", "altitude"),
        "latitude_deg": ("position_lat",),
        "longitude_deg": ("position_long",),
        "temperature_c": ("temperature",),
    }
    semicircle_deg = 180.0 / 2**31
    rows: dict[str, list[float]] = {name: [] for name in ("time_s", *names)}
    stream = io.BytesIO(read_bytes(file))
    try:
        with fitdecode.FitReader(stream, check_crc=fitdecode.CrcCheck.RAISE) as reader:
            for frame in reader:
                if not (isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record"):
                    continue
                stamp = frame.get_value("timestamp", fallback=None)
                if not isinstance(stamp, datetime):
                    continue
                rows["time_s"].append(stamp.timestamp())
                for column, fields in names.items():
                    found = (frame.get_value(name, fallback=None) for name in fields)
                    value = next((v for v in found if v is not None), None)
                    scale = semicircle_deg if column in ("latitude_deg", "longitude_deg") else 1.0
                    number = isinstance(value, int | float) and not isinstance(value, bool)
                    rows[column].append(float(value) * scale if number and value is not None else math.nan)
    except fitdecode.FitCRCError as error:
        raise InputError(str(file), f"fails its checksum (CRC), it is corrupt: {error}") from None
    except fitdecode.FitError as error:
        raise InputError(str(file), f"is not a readable FIT file (truncated or corrupt?): {error}") from None
    except (TypeError, AssertionError, ValueError, LookupError, ArithmeticError, struct.error) as error:
        what = f"{type(error).__name__}: {error}"
        raise InputError(str(file), f"is not a readable FIT file: corrupt near byte {stream.tell()} ({what})") from None
    columns = {name: np.asarray(values, dtype=float) for name, values in rows.items()}
    if columns["time_s"].size:
        columns["time_s"] -= columns["time_s"][0]
    return columns


def _read_tcx(file: Path) -> dict[str, FloatArray]:
    """Columns of a TCX file's trackpoints (see :func:`read_ride`)."""
    try:
        root = ElementTree.fromstring(read_bytes(file))
    except ElementTree.ParseError as error:
        raise InputError(str(file), f"is not well-formed XML (truncated, or not a TCX file): {error}") from None
    except (ValueError, RecursionError) as error:
        raise InputError(str(file), f"is not a readable TCX file ({type(error).__name__}: {error})") from None
    paths = {
        "distance_m": "{*}DistanceMeters",
        "speed_mps": "{*}Extensions//{*}Speed",
        "power_w": "{*}Extensions//{*}Watts",
        "elevation_m": "{*}AltitudeMeters",
        "latitude_deg": "{*}Position/{*}LatitudeDegrees",
        "longitude_deg": "{*}Position/{*}LongitudeDegrees",
    }
    rows: dict[str, list[float]] = {name: [] for name in ("time_s", *paths, "temperature_c")}
    for point in root.iterfind(".//{*}Trackpoint"):
        stamp = point.findtext("{*}Time")
        if not stamp:
            continue
        try:
            rows["time_s"].append(datetime.fromisoformat(stamp.strip()).timestamp())
            for column, path in paths.items():
                text = (point.findtext(path) or "").strip()
                rows[column].append(float(text) if text else math.nan)
        except ValueError as error:
            raise InputError(str(file), f"trackpoint at {stamp.strip()}: {error}") from None
        rows["temperature_c"].append(math.nan)
    columns = {name: np.asarray(values, dtype=float) for name, values in rows.items()}
    if columns["time_s"].size:
        columns["time_s"] -= columns["time_s"][0]
    return columns


def _read_csv(file: Path) -> dict[str, FloatArray]:
    """Columns of a ride CSV (see :func:`read_ride`)."""
    import pandas as pd

    try:
        frame = pd.read_csv(io.BytesIO(read_bytes(file)))
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError, OverflowError) as error:
        raise InputError(str(file), f"is not a readable CSV file: {error}") from None
    missing = [name for name in RIDE_COLUMNS if name not in frame.columns]
    if missing:
        raise InputError(str(file), f"lacks the columns {', '.join(missing)} (needs {', '.join(RIDE_COLUMNS)})")
    columns = {}
    for name in RIDE_COLUMNS + _OPTIONAL_COLUMNS:
        if name not in frame.columns:
            columns[name] = np.full(len(frame), math.nan)
            continue
        values = pd.to_numeric(frame[name], errors="coerce")
        bad = values.isna() & frame[name].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(str(file), f"row {row + 2}, column {name}: {frame[name].iloc[row]!r} is not a number")
        columns[name] = values.to_numpy(dtype=float)
    return columns
