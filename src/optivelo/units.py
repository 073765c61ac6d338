"""People's units at the edge: km/h, h:mm:ss, kJ. The core stays SI."""

from __future__ import annotations

import math
import re

from optivelo.errors import InputError

__all__ = ["format_duration", "format_energy", "format_speed", "parse_duration", "parse_energy"]


def format_speed(speed_mps: float) -> str:
    """A speed [m/s] as ``"40.0 km/h"``."""
    return f"{speed_mps * 3.6:.1f} km/h"


def format_duration(time_s: float) -> str:
    """A duration [s] as ``"h:mm:ss.s"``.

    Examples
    --------
    >>> format_duration(3600.0)
    '1:00:00.0'
    >>> format_duration(75.25)
    '0:01:15.2'
    """
    if not math.isfinite(time_s):
        return str(time_s)
    tenths = round(time_s * 10.0)
    hours, rest = divmod(tenths, 36000)
    minutes, rest = divmod(rest, 600)
    return f"{hours}:{minutes:02d}:{rest // 10:02d}.{rest % 10}"


def format_energy(energy_j: float) -> str:
    """An energy [J] as ``"1140.2 kJ"``; a few joules below zero (a W' balance at its floor) as ``"0.0 kJ"``.

    Examples
    --------
    >>> format_energy(1140249.0), format_energy(-2.0)
    ('1140.2 kJ', '0.0 kJ')
    """
    text = f"{energy_j / 1000.0:.1f}"
    return f"{'0.0' if text == '-0.0' else text} kJ"


def parse_duration(text: str, field: str = "time") -> float:
    """``"1:05:00"``, ``"65:00"`` or ``"3900"`` (seconds) to seconds.

    Examples
    --------
    >>> parse_duration("1:05:00")
    3900.0
    """
    parts = text.strip().split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(field, f"must be H:MM:SS, MM:SS or seconds, got {text!r}") from None
    if len(values) > 3 or any(v < 0 for v in values):
        raise InputError(field, f"must be H:MM:SS, MM:SS or seconds, got {text!r}")
    seconds = 0.0
    for v in values:
        seconds = seconds * 60.0 + v
    return seconds


def parse_energy(text: str, field: str = "energy") -> float:
    """``"900kJ"``, ``"0.9 MJ"`` or ``"900000"`` (joules) to joules.

    Examples
    --------
    >>> parse_energy("900kJ")
    900000.0
    """
    match = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(j|kj|mj|kcal)?\s*", text, flags=re.IGNORECASE)
    scale = {"": 1.0, "j": 1.0, "kj": 1e3, "mj": 1e6, "kcal": 4184.0}
    if match is None:
        raise InputError(field, f"must be a number with J, kJ, MJ or kcal, got {text!r}")
    try:
        value = float(match.group(1))
    except ValueError:
        raise InputError(field, f"must be a number with J, kJ, MJ or kcal, got {text!r}") from None
    return value * scale[(match.group(2) or "").lower()]


def parse_speed(text: str, field: str = "speed") -> float:
    """``"30km/h"``, ``"8.5 m/s"`` or ``"30"`` (km/h, as riders give speeds) to m/s.

    Examples
    --------
    >>> parse_speed("36km/h"), parse_speed("10 m/s"), parse_speed("0")
    (10.0, 10.0, 0.0)
    """
    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*(km/h|kmh|m/s)?\s*", text, flags=re.IGNORECASE)
    if match is None:
        raise InputError(field, f"must be a speed of at least 0 in km/h (or with m/s), e.g. 30 or 8.5m/s, got {text!r}")
    value = float(match.group(1))
    return value if (match.group(2) or "").lower() == "m/s" else value / 3.6
