"""Quantities given along the course: a constant, samples on a grid, or a function.

The paper lets the drag coefficient ``d(x)``, the rolling resistance ``F(x)``, the
wind ``V_w(x)`` and the profile ``h(x)`` be any functions of the distance ``x``.
:class:`Field` gives all of them one interface: a value and a first derivative at
any distance, evaluated on arrays.

Samples are interpolated with a monotone piecewise-cubic Hermite interpolant
(PCHIP): it is continuously differentiable, so that a power program computed from
it is continuous, and it does not overshoot the samples (no spurious hills).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.model.pchip import PiecewiseCubic, pchip_coefficients

__all__ = ["Field", "as_field"]



@dataclass(frozen=True)
class Field:
    """A scalar quantity along the course.

    Use the constructors :meth:`constant`, :meth:`from_samples` and
    :meth:`from_function` rather than the fields directly.

    Attributes
    ----------
    function : callable
        ``x [m] -> value`` on arrays.
    derivative_function : callable
        ``x [m] -> d value / dx`` on arrays [unit of value per m].
    constant_value : float or None
        The value when the field is constant, else ``None``.
    cubic : tuple of ndarray or None
        For a field interpolated from samples: the knots [m] and the piecewise
        cubic's coefficients in the offset from each knot, highest first, shape
        ``(n - 1, 4)`` (what the compiled kernels evaluate); else ``None``.
    """

    function: Callable[[FloatArray], FloatArray]
    derivative_function: Callable[[FloatArray], FloatArray]
    constant_value: float | None = None
    scalar_function: Callable[[float], float] | None = None
    scalar_derivative: Callable[[float], float] | None = None
    cubic: tuple[FloatArray, FloatArray] | None = field(default=None, compare=False, repr=False)

    @classmethod
    def constant(cls, value: float) -> Field:
        """A field with the same value everywhere."""
        c = float(value)
        return cls(
            function=lambda x: np.full(np.shape(x), c),
            derivative_function=lambda x: np.zeros(np.shape(x)),
            constant_value=c,
        )

    @classmethod
    def from_samples(cls, distance_m: ArrayLike, values: ArrayLike) -> Field:
        """Interpolate samples on a strictly increasing distance grid (PCHIP).

        Parameters
        ----------
        distance_m : array_like
            Sample positions [m], strictly increasing, at least two.
        values : array_like
            Samples, one per position.

        Beyond the ends the end values are held.
        """
        x = np.asarray(distance_m, dtype=float)
        y = np.asarray(values, dtype=float)
        if np.all(y == y[0]):
            return cls.constant(float(y[0]))
        knots = x.copy()
        coefficients = pchip_coefficients(knots, y)
        cubic = PiecewiseCubic(knots, coefficients)
        scalar = _ScalarCubic(knots, coefficients)
        lo, hi = float(x[0]), float(x[-1])

        def function(s: FloatArray) -> FloatArray:
            return cubic.value(np.clip(s, lo, hi))

        def derivative(s: FloatArray) -> FloatArray:
            s = np.asarray(s, dtype=float)
            inside = (s >= lo) & (s <= hi)
            return np.where(inside, cubic.slope(np.clip(s, lo, hi)), 0.0)

        return cls(
            function=function,
            derivative_function=derivative,
            scalar_function=scalar.value,
            scalar_derivative=scalar.slope,
            cubic=(knots, coefficients),
        )

    @classmethod
    def from_function(
        cls,
        function: Callable[[FloatArray], ArrayLike],
        derivative: Callable[[FloatArray], ArrayLike] | None = None,
        step_m: float = 1e-2,
        scalar_function: Callable[[float], float] | None = None,
        scalar_derivative: Callable[[float], float] | None = None,
    ) -> Field:
        """Wrap a function of distance; its derivative by central differences if not given.

        Parameters
        ----------
        function : callable
            ``x [m] -> value``, vectorised over numpy arrays.
        derivative : callable, optional
            ``x [m] -> d value / dx``. If omitted, a central difference with
            ``step_m`` is used.
        step_m : float
            Step of the central difference [m].
        scalar_function, scalar_derivative : callable, optional
            The same on plain floats, for :meth:`at` and :meth:`derivative_at`
            (the integrators' single points); by default ``function`` and
            ``derivative`` on one-point arrays.
        """

        def value(x: FloatArray) -> FloatArray:
            return _fresh(function(x), np.shape(x))

        def scalar(x: float) -> float:
            return float(function(np.float64(x)))  # type: ignore[arg-type]

        if derivative is None:

            def scalar_slope(x: float) -> float:
                return (scalar(x + step_m) - scalar(x - step_m)) / (2.0 * step_m)

            def slope(x: FloatArray) -> FloatArray:
                return (value(x + step_m) - value(x - step_m)) / (2.0 * step_m)
        else:
            given = derivative

            def scalar_slope(x: float) -> float:
                return float(given(np.float64(x)))  # type: ignore[arg-type]

            def slope(x: FloatArray) -> FloatArray:
                return _fresh(given(x), np.shape(x))

        return cls(
            function=value,
            derivative_function=slope,
            scalar_function=scalar_function or scalar,
            scalar_derivative=scalar_derivative or scalar_slope,
        )

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        """The value at ``distance_m`` [m]; a single distance takes the scalar path (a 0-d array)."""
        if isinstance(distance_m, float) and self.scalar_function is not None:
            return np.array(self.scalar_function(distance_m))
        return self.function(np.asarray(distance_m, dtype=float))

    def at(self, distance_m: float) -> float:
        """The value at one distance [m], without array overhead."""
        if self.constant_value is not None:
            return self.constant_value
        if self.scalar_function is not None:
            return self.scalar_function(distance_m)
        return float(self.function(np.array(distance_m)))

    def derivative_at(self, distance_m: float) -> float:
        """The first derivative at one distance [unit / m], without array overhead."""
        if self.constant_value is not None:
            return 0.0
        if self.scalar_derivative is not None:
            return self.scalar_derivative(distance_m)
        return float(self.derivative_function(np.array(distance_m)))

    def derivative(self, distance_m: ArrayLike) -> FloatArray:
        """The first derivative at ``distance_m`` [unit / m]; a single distance as in :meth:`__call__`."""
        if isinstance(distance_m, float) and self.scalar_derivative is not None:
            return np.array(self.scalar_derivative(distance_m))
        return self.derivative_function(np.asarray(distance_m, dtype=float))

    @property
    def is_constant(self) -> bool:
        """Whether the field has one value everywhere."""
        return self.constant_value is not None


def _fresh(values: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """A function's values as a new float array of ``shape`` (a scalar or a row broadcast), never the caller's own."""
    result = np.asarray(values, dtype=float)
    if result.shape != shape:
        result = np.broadcast_to(result, shape)
    return result.copy()


def as_field(value: float | Field | Callable[[FloatArray], ArrayLike]) -> Field:
    """Turn a number, a :class:`Field` or a function of distance into a :class:`Field`."""
    if isinstance(value, Field):
        return value
    if callable(value):
        return Field.from_function(value)
    return Field.constant(float(value))


class _ScalarCubic:
    """A sampled field's value and slope at one distance [m], by bisection and Horner's rule on plain floats.

    Held beyond the ends as the array path is. The knots and coefficients are
    made lists at the first call: most fields are only ever evaluated on arrays,
    and making the lists of a long course's cubic takes milliseconds (the 29 fields
    of the 41 km Edge 810 plan spent 70 ms in ``tolist`` when made at construction).
    """

    def __init__(self, knots: FloatArray, coefficients: FloatArray) -> None:
        self._knots, self._coefficients = knots, coefficients
        self._lo, self._hi = float(knots[0]), float(knots[-1])

    @cached_property
    def _tables(self) -> tuple[list[float], list[float], list[list[float]]]:
        """The knots, the inner knots (bisecting them gives the interval, the ends clamped), the coefficients."""
        return self._knots.tolist(), self._knots[1:-1].tolist(), self._coefficients.tolist()

    def value(self, s: float) -> float:
        """The value at ``s`` [m]."""
        knots, inner, pieces = self._tables
        i = bisect_right(inner, s)
        c0, c1, c2, c3 = pieces[i]
        t = s - knots[i]
        if t < 0.0:
            t = 0.0
        elif s > self._hi:
            t = self._hi - knots[i]
        return ((c0 * t + c1) * t + c2) * t + c3

    def slope(self, s: float) -> float:
        """The first derivative at ``s`` [m]; zero beyond the ends."""
        if s < self._lo or s > self._hi:
            return 0.0
        knots, inner, pieces = self._tables
        i = bisect_right(inner, s)
        c0, c1, c2, _ = pieces[i]
        t = s - knots[i]
        return (3.0 * c0 * t + 2.0 * c1) * t + c2
