"""Boundary arcs: the state equation integrated at full power or coasting from A or from B.

These are the borders of the admissible domain (paper, Fig. 3 and Appendix) and the
first and last arcs of the optimal ride.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import OdeSolution

from .problem import Problem
from .simulate import integrate_state

__all__ = ["SPEED_CAP_MPS", "BoundaryArc", "boundary_arc"]

FloatArray = NDArray[np.float64]

SPEED_CAP_MPS = 50.0
"""Arcs stop at this speed [m/s] (180 km/h): above it the domain is of no interest."""


@dataclass(frozen=True)
class BoundaryArc:
    """The state along an arc at a constant power setting, from A forward or from B backward.

    Attributes
    ----------
    origin_m : float
        Where the arc starts: A (forward) or B (backward) [m].
    power_setting : float
        ``eta``: 1 (full power) or 0 (coasting).
    forward : bool
        Integrated from A towards B (``True``) or from B towards A.
    stop_m : float
        Where the arc ends [m]: the other end of the course, or where it met
        the floor or the speed cap.
    stop_reason : {"end", "floor", "cap"}
        Why it ends there.
    steps_m : ndarray
        The integrator's step points [m], ordered from the origin.
    """

    origin_m: float
    power_setting: float
    forward: bool
    stop_m: float
    stop_reason: str
    steps_m: FloatArray
    solution: OdeSolution

    def covers(self, distance_m: ArrayLike) -> NDArray[np.bool_]:
        """Whether the arc reaches each distance [m]."""
        x = np.asarray(distance_m, dtype=float)
        lo, hi = sorted((self.origin_m, self.stop_m))
        return (x >= lo) & (x <= hi)

    def state(self, distance_m: ArrayLike) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances within the arc, shape ``(5, n)``.

        ``t``, ``E``, ``W_D``, ``W_F`` count from the origin; backwards from B they
        are negative (they grow with distance).
        """
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        lo, hi = sorted((self.origin_m, self.stop_m))
        return np.asarray(self.solution(np.clip(x, lo, hi)), dtype=float).reshape(5, x.size)

    def speed(self, distance_m: ArrayLike) -> FloatArray:
        """Speed [m/s] at distances within the arc; NaN outside it."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        return np.where(self.covers(x), self.state(x)[0], np.nan)


def boundary_arc(problem: Problem, forward: bool, power_setting: float) -> BoundaryArc:
    """Integrate the state equation (8) from A forward or from B backward at constant ``eta``.

    Parameters
    ----------
    problem : Problem
        The model and the boundary speeds.
    forward : bool
        From A at ``v_A`` towards B, or from B at ``v_B`` towards A.
    power_setting : float
        ``eta`` [-], 0 or 1 for the borders of the admissible domain.

    The arc stops at the floor ``v_min`` or at :data:`SPEED_CAP_MPS`.
    """
    course = problem.course
    origin, other = (course.start_m, course.end_m) if forward else (course.end_m, course.start_m)
    speed = problem.boundary.start_speed_mps if forward else problem.boundary.end_speed_mps

    def power(x: float, v: float) -> float:
        return power_setting * float(problem.rider.max_power(np.array(v)))

    # The floor itself is admissible: stop just below it so that an arc starting on it is kept.
    floor = problem.boundary.floor_mps * (1.0 - 1e-9)
    solution, stop, reason, steps, _ = integrate_state(
        problem, origin, other, [speed, 0.0, 0.0, 0.0, 0.0], power, floor_mps=floor, cap_mps=SPEED_CAP_MPS
    )
    return BoundaryArc(origin, power_setting, forward, stop, reason, steps, solution)
