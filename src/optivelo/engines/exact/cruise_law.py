r"""The cruise speed ``V(x)`` of one multiplier as a cheap, accurate interpolant.

Where ``d``, the wind or a speed-dependent rolling resistance vary along the
course, the cruise speed varies too, and the exact engine needs it at single
points many times over: inside root-finders, in the event functions of the
integrators and in the cruise arc's control law during the re-simulation.
:class:`CruiseLaw` solves the cruise condition ``v^2 dR/dv = lambda`` on all
nodes of a grid at once, with the exact slopes ``dV/dx`` there (implicit
differentiation, :func:`~optivelo.engines.exact.cruise.cruise_speed_slope`), and represents
``V`` between nodes by the piecewise-cubic Hermite interpolant of roots and slopes.

An interval of the grid is refined the first time it is needed between its
nodes (:meth:`CruiseLaw.knots_between` refines a stretch and returns its knots):
it is cut in thirds, again and again, until the interpolant agrees with the
true root at the points of thirds of every part to within half of
:data:`RELATIVE_TOLERANCE` -- two points, so that errors odd about the midpoint
are seen as well as even ones. Intervals are refined in blocks, all at once.

The interpolant is continuously differentiable, and the control law built on
its own values and slopes makes the state equation follow it exactly, so a
plan's cruise speeds and its re-simulation agree to the integrator's tolerance.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.exact.cruise import cruise_speed, cruise_speed_slope
from optivelo.model.problem import Problem

__all__ = ["RELATIVE_TOLERANCE", "SMALLEST_INTERVAL_M", "CruiseLaw"]

IndexArray = NDArray[np.intp]
_Local = tuple[list[float], list[float], list[list[float]]]
"""An interval's knots (left ends of its parts), the same less the first, and each part's cubic ``(c3, c2, c1, c0)``."""

RELATIVE_TOLERANCE = 1e-9
"""Largest relative difference between the interpolant and the true root that refinement aims at [-]."""
SMALLEST_INTERVAL_M = 1e-3
"""Parts of intervals are not cut below this length [m] (a field that jumps cannot be resolved further)."""
_CHECK_SHARE = 0.5
"""At the points of thirds the interpolant must be within this share of the tolerance [-]."""
_BLOCK = (4, 28)
"""A miss in interval ``i`` refines intervals ``i - 4`` to ``i + 27`` together [-]."""


class CruiseLaw:
    """``V(x)`` [m/s] for one multiplier: the roots on a grid and their Hermite interpolant, refined as needed.

    Parameters
    ----------
    problem : Problem
        The model.
    multiplier_w : float
        The Lagrange multiplier ``lambda`` [W].
    grid_m : ndarray
        Strictly increasing distances [m], at least two, where the roots are
        solved first; the law covers ``[grid_m[0], grid_m[-1]]`` and holds its end
        values beyond.
    grid_speed_mps : ndarray, optional
        The roots at ``grid_m`` [m/s], when already known.

    Attributes
    ----------
    grid_m, grid_speed_mps, grid_slope_per_s : ndarray
        The grid [m], ``V`` there [m/s] and ``dV/dx`` there [1/s].
    """

    def __init__(
        self, problem: Problem, multiplier_w: float, grid_m: FloatArray, grid_speed_mps: FloatArray | None = None
    ) -> None:
        self.problem = problem
        self.multiplier_w = multiplier_w
        self.grid_m = np.asarray(grid_m, dtype=float)
        if grid_speed_mps is None:
            grid_speed_mps = cruise_speed(problem, problem.inputs(self.grid_m), multiplier_w)
        self.grid_speed_mps = np.asarray(grid_speed_mps, dtype=float)
        self.grid_slope_per_s = cruise_speed_slope(problem, self.grid_m, self.grid_speed_mps, multiplier_w)
        self._inner = self.grid_m[1:-1].tolist()
        self._end = float(self.grid_m[-1])
        self._locals: list[_Local | None] = [None] * (self.grid_m.size - 1)

    def speed_at(self, distance_m: float) -> float:
        """``V`` at one distance [m/s], on plain floats."""
        c3, c2, c1, c0, t = self._cubic(distance_m)
        return ((c3 * t + c2) * t + c1) * t + c0

    def speed_and_slope_at(self, distance_m: float) -> tuple[float, float]:
        """``V`` [m/s] and ``dV/dx`` [1/s] at one distance, on plain floats."""
        c3, c2, c1, c0, t = self._cubic(distance_m)
        return ((c3 * t + c2) * t + c1) * t + c0, (3.0 * c3 * t + 2.0 * c2) * t + c1

    def speed(self, distance_m: ArrayLike) -> FloatArray:
        """``V`` at distances [m/s]; at the grid's nodes the roots themselves."""
        return self._evaluate(distance_m, self.grid_speed_mps, 0)

    def slope(self, distance_m: ArrayLike) -> FloatArray:
        """``dV/dx`` at distances [1/s]; at the grid's nodes the exact slopes."""
        return self._evaluate(distance_m, self.grid_slope_per_s, 1)

    def knots_between(self, start_m: float, end_m: float) -> FloatArray:
        """Refine every grid interval overlapping ``[start_m, end_m]`` [m], all at once; the knots inside [m].

        These are the grid's nodes there and the points refinement added, where
        ``V`` changes faster than the grid resolves.
        """
        first, last = self._interval(start_m), self._interval(end_m)
        self._refine(np.arange(first, last + 1))
        locals_ = [self._locals[i] for i in range(first, last + 1)]
        knots = np.array([knot for local in locals_ if local is not None for knot in local[0]])
        return knots[(knots > start_m) & (knots < end_m)]

    def _evaluate(self, distance_m: ArrayLike, at_nodes: FloatArray, which: int) -> FloatArray:
        x = np.atleast_1d(np.clip(np.asarray(distance_m, dtype=float), self.grid_m[0], self.grid_m[-1]))
        index = np.minimum(np.searchsorted(self.grid_m, x), self.grid_m.size - 1)
        node = self.grid_m[index] == x
        result = np.where(node, at_nodes[index], 0.0)
        between = np.flatnonzero(~node)
        if between.size:
            intervals = np.unique(index[between] - 1)
            self._refine(intervals)
            locals_ = [self._locals[i] for i in intervals.tolist()]
            knots = np.array([knot for local in locals_ if local is not None for knot in local[0]])
            cubics = np.array([cubic for local in locals_ if local is not None for cubic in local[2]])
            part = np.searchsorted(knots, x[between], side="right") - 1
            c3, c2, c1, c0 = cubics[part].T
            t = x[between] - knots[part]
            result[between] = ((c3 * t + c2) * t + c1) * t + c0 if which == 0 else (3.0 * c3 * t + 2.0 * c2) * t + c1
        return result

    def _interval(self, distance_m: float) -> int:
        """The grid interval holding a distance (the first and last hold what lies beyond the ends) [-]."""
        return bisect_right(self._inner, distance_m)

    def _cubic(self, distance_m: float) -> tuple[float, float, float, float, float]:
        """The cubic's coefficients on the part holding ``distance_m`` and the offset into the part [m]."""
        i = bisect_right(self._inner, distance_m)
        local = self._locals[i]
        if local is None:
            low, high = _BLOCK
            self._refine(np.arange(max(i - low, 0), min(i + high, len(self._locals))))
            local = self._locals[i]
            assert local is not None
        knots, inner, cubics = local
        j = bisect_right(inner, distance_m)
        c3, c2, c1, c0 = cubics[j]
        t = distance_m - knots[j]
        if t < 0.0:  # before the start
            t = 0.0
        elif distance_m > self._end:
            t = self._end - knots[j]
        return c3, c2, c1, c0, t

    def _refine(self, intervals: IndexArray) -> None:
        """Refine the given grid intervals that are not refined yet, and store their cubics."""
        todo = np.array([i for i in intervals.tolist() if self._locals[i] is None], dtype=np.intp)
        if not todo.size:
            return
        x, v, s = self.grid_m, self.grid_speed_mps, self.grid_slope_per_s
        left, speed, slope, owner = _refined(self.problem, self.multiplier_w, todo, x, v, s)
        order = np.lexsort((left, owner))
        left, speed, slope, owner = left[order], speed[order], slope[order], owner[order]
        same = np.append(owner[1:] == owner[:-1], False)
        right = np.where(same, np.roll(left, -1), x[owner + 1])
        right_speed = np.where(same, np.roll(speed, -1), v[owner + 1])
        right_slope = np.where(same, np.roll(slope, -1), s[owner + 1])
        cubics = _hermite(right - left, speed, slope, right_speed, right_slope)
        bounds = [*np.searchsorted(owner, todo, side="left").tolist(), owner.size]
        knots_list, cubics_list = left.tolist(), cubics.tolist()
        for k, i in enumerate(todo.tolist()):
            a, b = bounds[k], bounds[k + 1]
            self._locals[i] = (knots_list[a:b], knots_list[a + 1 : b], cubics_list[a:b])


def _hermite(h: FloatArray, y0: FloatArray, s0: FloatArray, y1: FloatArray, s1: FloatArray) -> FloatArray:
    """Coefficients ``(c3, c2, c1, c0)`` in the offset of the cubic Hermite pieces, shape ``(n, 4)``."""
    secant = (y1 - y0) / h
    return np.stack(((s0 + s1 - 2.0 * secant) / h**2, (3.0 * secant - 2.0 * s0 - s1) / h, s0, y0), axis=1)


def _refined(
    problem: Problem, multiplier: float, intervals: IndexArray, x: FloatArray, v: FloatArray, slope: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, IndexArray]:
    """Left ends of the accepted parts of some grid intervals, ``V`` and ``V'`` there, and the interval of each.

    Each round checks the parts not yet accepted at their points of thirds, all
    at once; a failing part gains both points as knots, and its three new parts
    are checked in the next round.
    """
    found = [(x[intervals], v[intervals], slope[intervals], intervals)]
    a, b, va, vb, sa, sb, owner = (
        x[intervals],
        x[intervals + 1],
        v[intervals],
        v[intervals + 1],
        slope[intervals],
        slope[intervals + 1],
        intervals,
    )
    while a.size:
        h = b - a
        first, second = a + h / 3.0, a + 2.0 * h / 3.0
        predicted = np.concatenate(
            (
                (20.0 * va + 7.0 * vb + h * (4.0 * sa - 2.0 * sb)) / 27.0,
                (7.0 * va + 20.0 * vb + h * (2.0 * sa - 4.0 * sb)) / 27.0,
            )
        )
        points = np.concatenate((first, second))
        true = cruise_speed(problem, problem.inputs(points), multiplier, guess_mps=predicted)
        off = np.abs(predicted - true) > _CHECK_SHARE * RELATIVE_TOLERANCE * true
        bad = (off[: a.size] | off[a.size :]) & (h > 3.0 * SMALLEST_INTERVAL_M)
        if not np.any(bad):
            break
        x1, x2 = first[bad], second[bad]
        v1, v2 = true[: a.size][bad], true[a.size :][bad]
        new_slopes = cruise_speed_slope(problem, np.concatenate((x1, x2)), np.concatenate((v1, v2)), multiplier)
        s1, s2 = np.split(new_slopes, 2)
        found += [(x1, v1, s1, owner[bad]), (x2, v2, s2, owner[bad])]
        a, b = np.concatenate((a[bad], x1, x2)), np.concatenate((x1, x2, b[bad]))
        va, vb = np.concatenate((va[bad], v1, v2)), np.concatenate((v1, v2, vb[bad]))
        sa, sb = np.concatenate((sa[bad], s1, s2)), np.concatenate((s1, s2, sb[bad]))
        owner = np.concatenate((owner[bad],) * 3)
    left, speed, slopes, owners = (np.concatenate(column) for column in zip(*found, strict=True))
    return left, speed, slopes, owners
