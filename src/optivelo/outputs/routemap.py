"""An offline map of the route: an SVG polyline from latitude and longitude, coloured by the target power.

No tiles and no script: the positions are projected onto a plane tangent at the
route's mean latitude (equirectangular: east scaled by the cosine of the
latitude, so that shapes and headings are true over a course), scaled to fit,
north up. The route is cut into runs of one colour (the target power, or any
value, in :data:`COLOUR_STEPS` bins of a perceptually ordered ramp from blue,
easy, to red, hard); the start and the finish are marked, a scale bar and a
colour key drawn.
"""

from __future__ import annotations

import html
import math

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray

__all__ = ["COLOUR_STEPS", "route_map_svg"]

COLOUR_STEPS = 9
"""How many colours the value is drawn in."""

_RAMP = ("#2c7bb6", "#4a98c9", "#73b3d8", "#abd9e9", "#e0f0c0", "#fee090", "#fdae61", "#f46d43", "#d73027")
_EARTH_RADIUS_M = 6_371_008.8


def _colour_bins(values: FloatArray, low: float, high: float) -> FloatArray:
    """The colour bin, 0 to :data:`COLOUR_STEPS` - 1, of each value."""
    if high <= low:
        return np.zeros(values.shape, dtype=int)
    return np.clip(((values - low) / (high - low) * COLOUR_STEPS).astype(int), 0, COLOUR_STEPS - 1)


def route_map_svg(
    latitude_deg: ArrayLike,
    longitude_deg: ArrayLike,
    values: ArrayLike,
    label: str = "power [W]",
    width_px: int = 720,
) -> str:
    """The route as an SVG drawing, coloured by ``values`` (one per point; each step takes its start's).

    Parameters
    ----------
    latitude_deg, longitude_deg : array_like
        The route's points [deg].
    values : array_like
        The value at each point (e.g. the target power [W]).
    label : str
        What the values are, for the key.
    width_px : int
        Width of the drawing [px]; the height follows the route's shape.

    Examples
    --------
    >>> svg = route_map_svg([46.0, 46.001, 46.002], [14.0, 14.001, 14.0], [100.0, 200.0, 300.0])
    >>> svg.startswith("<svg") and svg.count("<polyline") >= 2
    True
    """
    lat = np.asarray(latitude_deg, dtype=float)
    lon = np.unwrap(np.asarray(longitude_deg, dtype=float), period=360.0)
    value = np.asarray(values, dtype=float)
    east = _EARTH_RADIUS_M * math.cos(math.radians(float(np.mean(lat)))) * np.radians(lon - lon[0])
    north = _EARTH_RADIUS_M * np.radians(lat - lat[0])
    margin, key_height = 20.0, 46.0
    span = max(float(np.ptp(east)), float(np.ptp(north)), 1.0)
    scale = (width_px - 2 * margin) / span
    height = float(np.ptp(north)) * scale + 2 * margin
    x = margin + (east - east.min()) * scale
    y = margin + (north.max() - north) * scale
    low, high = float(np.min(value)), float(np.max(value))
    bins = _colour_bins(value, low, high)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width_px}" height="{height + key_height:.0f}" '
        f'viewBox="0 0 {width_px} {height + key_height:.0f}" role="img" aria-label="map of the route">',
        f'<rect width="{width_px}" height="{height + key_height:.0f}" fill="#fbfbf8"/>',
        _runs(x, y, bins),
        f'<circle cx="{x[0]:.1f}" cy="{y[0]:.1f}" r="5" fill="#1a9641" stroke="#fff"><title>start</title></circle>',
        f'<circle cx="{x[-1]:.1f}" cy="{y[-1]:.1f}" r="5" fill="#222" stroke="#fff"><title>finish</title></circle>',
        _scale_bar(scale, margin, height - 6.0),
        _key(low, high, label, margin, height + 8.0),
        "</svg>",
    ]
    return "\n".join(parts)


def _runs(x: FloatArray, y: FloatArray, bins: FloatArray) -> str:
    """One polyline per run of points of one colour (each run shares its last point with the next)."""
    lines = []
    start = 0
    for k in range(1, x.size):
        if k == x.size - 1 or bins[k] != bins[start]:
            points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x[start : k + 1], y[start : k + 1], strict=True))
            lines.append(
                f'<polyline points="{points}" fill="none" stroke="{_RAMP[int(bins[start])]}" '
                'stroke-width="4" stroke-linecap="round" stroke-linejoin="round"/>'
            )
            start = k
    return "\n".join(lines)


def _scale_bar(scale_px_per_m: float, left: float, bottom: float) -> str:
    """A scale bar of a round length about a fifth of the drawing."""
    target = 150.0 / scale_px_per_m
    length = 10.0 ** math.floor(math.log10(target))
    for factor in (5.0, 2.0, 1.0):
        if factor * length <= target:
            length *= factor
            break
    text = f"{length / 1000.0:g} km" if length >= 1000.0 else f"{length:.0f} m"
    pixels = length * scale_px_per_m
    return (
        f'<line x1="{left:.1f}" y1="{bottom:.1f}" x2="{left + pixels:.1f}" y2="{bottom:.1f}" stroke="#444" '
        f'stroke-width="2"/><text x="{left + pixels + 6:.1f}" y="{bottom + 4:.1f}" font-size="12" fill="#444">'
        f"{text}</text>"
    )


def _key(low: float, high: float, label: str, left: float, top: float) -> str:
    """The colour key: one box per colour, the values at both ends."""
    boxes = "".join(
        f'<rect x="{left + 28.0 * k:.1f}" y="{top:.1f}" width="28" height="12" fill="{colour}"/>'
        for k, colour in enumerate(_RAMP)
    )
    right = left + 28.0 * len(_RAMP)
    return (
        f"{boxes}"
        f'<text x="{left:.1f}" y="{top + 28:.1f}" font-size="12" fill="#444">{low:.0f}</text>'
        f'<text x="{right:.1f}" y="{top + 28:.1f}" font-size="12" fill="#444" text-anchor="end">{high:.0f}</text>'
        f'<text x="{right + 10:.1f}" y="{top + 10:.1f}" font-size="12" fill="#444">{html.escape(label)}</text>'
    )
