"""Boundary arcs: the state equation integrated at full power or coasting from A or from B.

These are the borders of the admissible domain (paper, Fig. 3 and Appendix) and the
first and last arcs of the optimal ride.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import OdeSolution

from optivelo.arrays import FloatArray
from optivelo.model.problem import Problem
from optivelo.ride.simulate import integrate_state

__all__ = ["SPEED_CAP_MPS", "BoundaryArc", "boundary_arc"]


SPEED_CAP_MPS = 50.0
"""Arcs stop at this speed [m/s] (180 km/h): above it the domain is of no interest."""


class BoundaryArc:
    """The state along an arc at a constant power setting, from A forward or from B backward.

    The arc is integrated lazily, in pieces of doubling length, as far as it is
    asked for (:meth:`reach`); :meth:`complete` integrates it to its end.

    Parameters
    ----------
    problem : Problem
        The model and the boundary speeds.
    forward : bool
        From A at ``v_A`` towards B, or from B at ``v_B`` towards A.
    power_setting : float
        ``eta`` [-]: 1 (full power) or 0 (coasting).

    Attributes
    ----------
    origin_m : float
        Where the arc starts: A (forward) or B (backward) [m].
    stop_m : float
        How far it has been integrated [m].
    stop_reason : {"open", "end", "floor", "cap"}
        ``"open"`` while it can be integrated further; else why it ends: the other
        end of the course, the floor ``v_min``, or :data:`SPEED_CAP_MPS`.
    """

    FIRST_PIECE_M = 256.0
    """Length of the first piece of integration [m]."""

    def __init__(self, problem: Problem, forward: bool, power_setting: float) -> None:
        course = problem.course
        self.problem = problem
        self.forward = forward
        self.power_setting = power_setting
        self.origin_m, self._far_m = (course.start_m, course.end_m) if forward else (course.end_m, course.start_m)
        speed = problem.boundary.start_speed_mps if forward else problem.boundary.end_speed_mps
        self.stop_m = self.origin_m
        self.stop_reason = "open"
        self._state = np.array([speed, 0.0, 0.0, 0.0, 0.0])
        self._pieces: list[tuple[float, float, OdeSolution]] = []
        self._steps: list[FloatArray] = []
        self._piece_m = self.FIRST_PIECE_M

    @property
    def steps_m(self) -> FloatArray:
        """The integrator's step points so far [m], ordered from the origin."""
        return np.concatenate(self._steps) if self._steps else np.array([self.origin_m])

    def _extend(self) -> None:
        direction = 1.0 if self.forward else -1.0
        target = self.stop_m + direction * self._piece_m
        target = min(target, self._far_m) if self.forward else max(target, self._far_m)
        problem, setting = self.problem, self.power_setting

        def power(x: float, v: float) -> float:
            return setting * problem.rider.max_power_at(v)

        # The floor itself is admissible: stop just below it so that an arc starting on it is kept.
        floor = problem.boundary.floor_mps * (1.0 - 1e-9)
        solution, stop, reason, steps, _ = integrate_state(
            problem, self.stop_m, target, self._state, power, floor_mps=floor, cap_mps=SPEED_CAP_MPS
        )
        lo, hi = sorted((self.stop_m, stop))
        self._pieces.append((lo, hi, solution))
        self._steps.append(steps)
        self._state = np.asarray(solution(stop), dtype=float)
        self.stop_m = stop
        self._piece_m *= 2.0
        if reason != "end":
            self.stop_reason = reason
        elif stop == self._far_m:
            self.stop_reason = "end"

    def reach(self, distance_m: float) -> None:
        """Integrate at least as far as ``distance_m`` [m], unless the arc ends before."""
        while self.stop_reason == "open" and (
            (self.forward and self.stop_m < distance_m) or (not self.forward and self.stop_m > distance_m)
        ):
            self._extend()

    def extend(self) -> bool:
        """Integrate one more piece; ``False`` if the arc has already ended."""
        if self.stop_reason != "open":
            return False
        self._extend()
        return True

    def complete(self) -> BoundaryArc:
        """Integrate to the end of the arc; returns the arc."""
        while self.extend():
            pass
        return self

    def covers(self, distance_m: ArrayLike) -> NDArray[np.bool_]:
        """Whether the arc has been integrated to each distance [m]."""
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
        x = np.clip(x, lo, hi)
        result = np.empty((5, x.size))
        for a, b, solution in self._pieces:
            inside = (x >= a) & (x <= b)
            if np.any(inside):
                result[:, inside] = np.asarray(solution(x[inside]), dtype=float).reshape(5, -1)
        if not self._pieces:
            result[:] = self._state[:, None]
        return result

    def speed(self, distance_m: ArrayLike) -> FloatArray:
        """Speed [m/s] at distances within the arc; NaN outside it."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        return np.where(self.covers(x), self.state(x)[0], np.nan)


def boundary_arc(problem: Problem, forward: bool, power_setting: float) -> BoundaryArc:
    """The whole arc of the state equation (8) from A forward or from B backward at constant ``eta``.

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
    return BoundaryArc(problem, forward, power_setting).complete()
