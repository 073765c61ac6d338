"""Wind along and across the route.

The paper's ``V_w(x)`` is the wind along the route (positive = assisting). A wind
vector of fixed speed and direction gives at each point a tail and a cross
component from the heading of the route there; the drag then lies along the
relative air velocity and is projected onto the direction of travel (the remark
on the paper's Fig. 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.fields import Field

__all__ = ["Wind", "wind_components_mps"]



def wind_components_mps(
    speed_mps: float | FloatArray, from_deg: float | FloatArray, heading_deg: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Split a wind vector into components along and across the direction of travel.

    Parameters
    ----------
    speed_mps : float or ndarray
        Wind speed [m/s] (one, or one per heading).
    from_deg : float or ndarray
        Compass bearing the wind blows *from* [deg] (meteorological; 270 = westerly).
    heading_deg : array_like
        Compass bearing of travel [deg] (0 = north, 90 = east).

    Returns
    -------
    tail_mps, cross_mps : ndarray
        Tail component (positive = assisting) and cross component (positive =
        blowing towards the rider's right) [m/s].

    Examples
    --------
    >>> tail, cross = wind_components_mps(5.0, 270.0, np.array([90.0, 0.0]))
    >>> np.round(tail, 12).tolist(), np.round(cross, 12).tolist()
    ([5.0, 0.0], [-0.0, 5.0])
    """
    towards = np.radians(from_deg + 180.0 - np.asarray(heading_deg, dtype=float))
    return speed_mps * np.cos(towards), speed_mps * np.sin(towards)


@dataclass(frozen=True)
class Wind:
    """The wind: still air, a component along the route, a vector, or both components by distance.

    Use :meth:`still`, :meth:`along`, :meth:`vector` or :meth:`components_along`.

    Attributes
    ----------
    along_mps : Field or None
        Tail component along the route [m/s] (positive = assisting), when given directly.
    speed_mps, from_deg : float
        The wind vector [m/s] and the bearing it blows from [deg], when given as a vector.
    cross_mps : Field or None
        Cross component along the route [m/s] (positive = towards the rider's right),
        given with ``along_mps`` (a wind that varies along the route, e.g. a forecast's).
    """

    along_mps: Field | None = None
    speed_mps: float = 0.0
    from_deg: float = 0.0
    cross_mps: Field | None = None

    @classmethod
    def still(cls) -> Wind:
        """No wind."""
        return cls(along_mps=Field.constant(0.0))

    @classmethod
    def along(cls, tail_mps: float | Field) -> Wind:
        """A wind along the route [m/s], positive when assisting (the paper's ``V_w``)."""
        return cls(along_mps=tail_mps if isinstance(tail_mps, Field) else Field.constant(tail_mps))

    @classmethod
    def components_along(cls, tail_mps: Field, cross_mps: Field) -> Wind:
        """A wind given by its tail and cross components as fields of distance [m/s]."""
        return cls(along_mps=tail_mps, cross_mps=cross_mps)

    @classmethod
    def vector(cls, speed_mps: float, from_deg: float) -> Wind:
        """A wind of fixed speed [m/s] blowing from a fixed compass bearing [deg]."""
        if not np.isfinite(speed_mps) or not 0.0 <= speed_mps <= 40.0:
            raise InputError("wind.speed_mps", f"must lie in [0, 40] m/s, got {speed_mps!r}")
        if not np.isfinite(from_deg):
            raise InputError("wind.from_deg", f"must be a compass bearing in degrees, got {from_deg!r}")
        return cls(speed_mps=float(speed_mps), from_deg=float(from_deg))

    @property
    def needs_heading(self) -> bool:
        """Whether the components depend on the heading of the route."""
        return self.along_mps is None and self.speed_mps != 0.0

    def components(self, heading_deg: Field | None) -> tuple[Field, Field]:
        """Tail and cross components along the course [m/s], as fields of distance.

        Parameters
        ----------
        heading_deg : Field or None
            Heading of the route [deg] as a field of distance; needed for a wind vector.
        """
        if self.along_mps is not None:
            return self.along_mps, self.cross_mps or Field.constant(0.0)
        if self.speed_mps == 0.0:
            return Field.constant(0.0), Field.constant(0.0)
        if heading_deg is None:
            raise InputError(
                "wind.from_deg",
                "a wind vector needs the heading of the route: give the course a heading_deg "
                "column, or give the wind as along_mps",
            )
        if heading_deg.is_constant:
            tail, cross = wind_components_mps(self.speed_mps, self.from_deg, np.array(heading_deg.constant_value))
            return Field.constant(float(tail)), Field.constant(float(cross))
        return self._component(heading_deg, 0), self._component(heading_deg, 1)

    def _component(self, heading_deg: Field, which: int) -> Field:
        def function(x: FloatArray) -> FloatArray:
            return wind_components_mps(self.speed_mps, self.from_deg, heading_deg(x))[which]

        def derivative(x: FloatArray) -> FloatArray:
            # tail = W cos(a - psi), cross = W sin(a - psi): tail' = cross psi', cross' = -tail psi'.
            tail, cross = wind_components_mps(self.speed_mps, self.from_deg, heading_deg(x))
            turn = np.radians(heading_deg.derivative(x))
            return cross * turn if which == 0 else -tail * turn

        def scalar(x: float) -> float:  # the same on plain floats, for the integrators
            towards = math.radians(self.from_deg + 180.0 - heading_deg.at(x))
            return self.speed_mps * (math.cos(towards) if which == 0 else math.sin(towards))

        def scalar_derivative(x: float) -> float:
            towards = math.radians(self.from_deg + 180.0 - heading_deg.at(x))
            turn = math.radians(heading_deg.derivative_at(x))
            if which == 0:
                return self.speed_mps * math.sin(towards) * turn
            return -self.speed_mps * math.cos(towards) * turn

        return Field.from_function(function, derivative, scalar_function=scalar, scalar_derivative=scalar_derivative)
