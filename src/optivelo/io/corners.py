r"""Speed limits in corners from a course's curvature and the rider's grip.

A rider leaning through a corner of radius :math:`r` at speed :math:`v` needs
the lateral acceleration :math:`v^2 / r = v^2 \kappa`; the tyres hold at most
:math:`a_{lat}` (``[rider] lateral_acceleration_mps2``, by default
:data:`DEFAULT_LATERAL_ACCELERATION_MPS2` in ``optivelo plan``), so the speed
is limited to

.. math:: v \le \sqrt{a_{lat} / \kappa(x)}.

The curvature is taken from the positions of the course (its ``latitude_deg`` and
``longitude_deg`` columns) over arcs of ``window_m`` (:data:`DEFAULT_CURVATURE_WINDOW_M`,
30 m): at each grid point the heading of the chord from the point ``window_m``
back to it, and of the chord from it to the point ``window_m`` ahead, differ by
the turn of the road over ``window_m``, and :math:`\kappa = \Delta\psi / w`. On a
circle of radius :math:`r` (and any arc at least ``window_m`` long) this is
exactly :math:`1/r`, since a chord's heading is the tangent's at its middle; a
corner shorter than the window is spread over it, so its radius is overstated
by at most ``window_m`` over its arc length. GPS noise of standard deviation
:math:`\sigma` puts a noise of about :math:`2 \sigma / w^2` on the curvature
(0.002 1/m for 1 m over 30 m), below the curvature of a 60 km/h limit at 4 m/s²
(0.014 1/m), so that a straight road recorded by a GPS keeps no corner: on a
simulated straight 4 km with independent errors of 1 m north and east at every
5 m point, the lowest limit found was 74 to 90 km/h (three seeds); with errors of
2 m it falls to about 50 km/h, so a track that noisy needs smoothing first. The
positions are projected onto a plane tangent at the course's mean latitude
(equirectangular), which changes headings by a negligible amount over a course.

The limit enters the course's speed limit (:attr:`~optivelo.model.course.Course.speed_limit_mps`,
the smaller of the two where both apply) and is ridden by both engines, braking
into the corner with the rider's brakes. Where the road bends less than the
limit of :data:`MAX_CORNER_SPEED_MPS` asks, the corner limit is that speed; a
course with no corner slower than that keeps no corner limit at all.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.course import Course
from optivelo.model.fields import Field

__all__ = [
    "DEFAULT_CURVATURE_WINDOW_M",
    "DEFAULT_LATERAL_ACCELERATION_MPS2",
    "MAX_CORNER_SPEED_MPS",
    "corner_speed_limit_mps",
    "curvature_per_m",
    "with_corner_limits",
]

DEFAULT_LATERAL_ACCELERATION_MPS2 = 4.0
"""The highest lateral acceleration a rider corners at unless ``rider.lateral_acceleration_mps2`` says [m/s^2]."""

DEFAULT_CURVATURE_WINDOW_M = 30.0
"""Length of the arcs the curvature is taken over [m] (see the module)."""

MAX_CORNER_SPEED_MPS = 25.0
"""Corner limits above this speed (90 km/h) are not kept [m/s]: they are bends, not corners."""

_EARTH_RADIUS_M = 6_371_008.8


def curvature_per_m(
    distance_m: FloatArray,
    latitude_deg: FloatArray,
    longitude_deg: FloatArray,
    window_m: float = DEFAULT_CURVATURE_WINDOW_M,
) -> FloatArray:
    """The curvature of a route at its points, from the turn of chords over ``window_m`` (see the module) [1/m].

    Parameters
    ----------
    distance_m : ndarray
        Distances of the points along the route [m], increasing.
    latitude_deg, longitude_deg : ndarray
        Their positions [deg].
    window_m : float
        Length of each chord [m].

    Returns
    -------
    ndarray
        The unsigned curvature ``|dpsi/dx|`` [1/m]; the turn within ``window_m`` of
        the ends is taken over the chords that fit.

    Examples
    --------
    A quarter circle of radius 50 m, heading north then east:

    >>> s = np.linspace(0.0, 25.0 * np.pi, 80)
    >>> north, east = 50.0 * np.sin(s / 50.0), 50.0 * (1.0 - np.cos(s / 50.0))
    >>> lat, lon = 46.0 + np.degrees(north / 6_371_008.8), np.degrees(east / (6_371_008.8 * np.cos(np.radians(46.0))))
    >>> round(float(np.median(curvature_per_m(s, lat, lon))), 4)
    0.02
    """
    if not math.isfinite(window_m) or window_m <= 0.0:
        raise InputError("curvature window", f"must be a positive length in m, got {window_m!r}")
    x = np.asarray(distance_m, dtype=float)
    mean_latitude = math.radians(float(np.mean(latitude_deg)))
    east = _EARTH_RADIUS_M * math.cos(mean_latitude) * np.radians(np.unwrap(longitude_deg, period=360.0))
    north = _EARTH_RADIUS_M * np.radians(latitude_deg)
    back = np.maximum(x - window_m, x[0])
    ahead = np.minimum(x + window_m, x[-1])
    heading_before = _chord_heading(x, east, north, back, x)
    heading_after = _chord_heading(x, east, north, x, ahead)
    turn = np.abs(np.angle(np.exp(1j * (heading_after - heading_before))))
    span = 0.5 * (ahead - back)
    ends = (back == x) | (ahead == x)  # the first and the last point: one chord only, no turn
    return np.where(ends, 0.0, turn / np.maximum(span, 1e-9))


def _chord_heading(
    x: FloatArray, east: FloatArray, north: FloatArray, start: FloatArray, end: FloatArray
) -> FloatArray:
    """The direction [rad] of the chords from the route's point at ``start`` to its point at ``end``."""
    d_east = np.interp(end, x, east) - np.interp(start, x, east)
    d_north = np.interp(end, x, north) - np.interp(start, x, north)
    return np.arctan2(d_east, d_north)


def corner_speed_limit_mps(curvature: FloatArray, lateral_acceleration_mps2: float) -> FloatArray:
    """``sqrt(a_lat / kappa)``, at most :data:`MAX_CORNER_SPEED_MPS` [m/s].

    Examples
    --------
    >>> corner_speed_limit_mps(np.array([0.0, 0.04]), 4.0).tolist()
    [25.0, 10.0]
    """
    with np.errstate(divide="ignore"):
        limit = np.sqrt(lateral_acceleration_mps2 / np.asarray(curvature, dtype=float))
    return np.minimum(limit, MAX_CORNER_SPEED_MPS)


def with_corner_limits(
    course: Course, lateral_acceleration_mps2: float, window_m: float = DEFAULT_CURVATURE_WINDOW_M
) -> Course:
    """The course with its corners' speed limits merged into its speed limit (the smaller where both apply).

    Parameters
    ----------
    course : Course
        The course; without positions (``latitude_deg``, ``longitude_deg`` on its
        grid) it is returned as it is.
    lateral_acceleration_mps2 : float
        The rider's grip ``a_lat`` [m/s^2].
    window_m : float
        Length of the arcs the curvature is taken over [m].

    Returns
    -------
    Course
        The course, with the corner limits where some corner is slower than
        :data:`MAX_CORNER_SPEED_MPS`; the same course otherwise.
    """
    x = course.distance_m
    latitude = course.columns.get("latitude_deg")
    longitude = course.columns.get("longitude_deg")
    if latitude is None or longitude is None or latitude.shape != x.shape:
        return course
    corner = corner_speed_limit_mps(curvature_per_m(x, latitude, longitude, window_m), lateral_acceleration_mps2)
    if not np.any(corner < MAX_CORNER_SPEED_MPS):
        return course
    existing = course.speed_limit_mps
    limit = corner if existing is None else np.minimum(corner, existing(x))
    columns = {**course.columns, "corner_speed_limit_mps": corner}
    return dataclasses.replace(course, speed_limit_mps=Field.from_samples(x, limit), columns=columns)
