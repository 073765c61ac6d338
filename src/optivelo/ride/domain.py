"""The admissible domain in the (x, v) plane (paper, Fig. 3 and Appendix).

Every ride that uses power settings in [0, 1] and keeps above the floor
``v_min`` lies between the borders obtained by integrating the state equation
forward from A and backward from B at ``eta = 1`` and ``eta = 0``:

* upper border: ``min(forward at full power, backward coasting)`` -- faster than
  the first cannot be reached from A, faster than the second cannot slow down to
  ``v_B`` without brakes;
* lower border: ``max(forward coasting, backward at full power, v_min)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from itertools import pairwise

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InfeasibleError
from optivelo.model.problem import Problem
from optivelo.ride.arcs import BoundaryArc, boundary_arc
from optivelo.units import format_duration, format_speed

__all__ = ["AdmissibleDomain", "admissible_domain", "check_slowest_time"]



@dataclass(frozen=True)
class AdmissibleDomain:
    """The four border arcs and the floor, with the borders sampled on the course grid.

    Attributes
    ----------
    forward_full_power, forward_coast, backward_full_power, backward_coast : BoundaryArc
        The arcs from A (forward) and from B (backward) at ``eta = 1`` and ``eta = 0``.
    min_speed_mps : float
        The floor ``v_min`` [m/s].
    distance_m : ndarray
        The course grid [m].
    """

    forward_full_power: BoundaryArc
    forward_coast: BoundaryArc
    backward_full_power: BoundaryArc
    backward_coast: BoundaryArc
    min_speed_mps: float
    distance_m: FloatArray

    @cached_property
    def upper_mps(self) -> FloatArray:
        """Upper border on the grid [m/s]."""
        return np.minimum(
            _or(self.forward_full_power, self.distance_m, np.inf), _or(self.backward_coast, self.distance_m, np.inf)
        )

    @cached_property
    def lower_mps(self) -> FloatArray:
        """Lower border on the grid [m/s]."""
        return np.maximum.reduce(
            [
                _or(self.forward_coast, self.distance_m, self.min_speed_mps),
                _or(self.backward_full_power, self.distance_m, self.min_speed_mps),
                np.full(self.distance_m.shape, self.min_speed_mps),
            ]
        )

    def fastest_time_s(self) -> float:
        """Time along the upper border [s]: the shortest time in which the course can be ridden.

        Raises
        ------
        InfeasibleError
            If full power from A cannot reach ``v_B`` at B.
        """
        full, coast = self.forward_full_power, self.backward_coast
        end = float(self.distance_m[-1])
        if full.stop_reason != "end":
            raise InfeasibleError(
                f"full power from the start cannot carry the rider to the finish (it stops at {full.stop_m:.0f} m)"
            )
        arrival = float(full.speed(end)[0])
        target = float(coast.speed(end)[0])
        if arrival < target * (1.0 - 1e-9):
            raise InfeasibleError(
                f"boundary.end_speed_mps = {target:g} m/s cannot be reached: full power from the start "
                f"arrives at {arrival:.3f} m/s ({format_speed(arrival)})",
                limit=arrival,
            )
        x = self.distance_m
        gap = _or(full, x, np.inf) - _or(coast, x, np.inf)
        crossings = [_root(full, coast, x[i], x[i + 1]) for i in np.flatnonzero(np.sign(gap[:-1]) != np.sign(gap[1:]))]
        marks = [float(x[0]), *crossings, end]
        total = 0.0
        for a, b in pairwise(marks):
            middle = 0.5 * (a + b)
            slower_coast = coast.covers(middle) and coast.speed(middle)[0] < full.speed(middle)[0]
            times = (coast if slower_coast else full).state([a, b])[1]
            total += float(times[1] - times[0])
        return total


def _or(arc: BoundaryArc, x: FloatArray, fill: float) -> FloatArray:
    speed = arc.speed(x)
    return np.where(np.isnan(speed), fill, speed)


def _root(full: BoundaryArc, coast: BoundaryArc, a: float, b: float) -> float:
    def gap(s: float) -> float:
        if not coast.covers(s):
            return -1.0
        return float(full.speed(s)[0] - coast.speed(s)[0])

    if gap(a) * gap(b) > 0.0:
        return 0.5 * (a + b)
    from scipy.optimize import brentq  # here: scipy.optimize takes a while to load

    return float(brentq(gap, a, b, xtol=1e-9))


def admissible_domain(problem: Problem) -> AdmissibleDomain:
    """The admissible domain of a problem (paper, Fig. 3)."""
    return AdmissibleDomain(
        forward_full_power=boundary_arc(problem, forward=True, power_setting=1.0),
        forward_coast=boundary_arc(problem, forward=True, power_setting=0.0),
        backward_full_power=boundary_arc(problem, forward=False, power_setting=1.0),
        backward_coast=boundary_arc(problem, forward=False, power_setting=0.0),
        min_speed_mps=problem.boundary.floor_mps,
        distance_m=problem.course.distance_m,
    )


def check_slowest_time(problem: Problem, launch_s: float = 0.0, launch_m: float = 0.0) -> None:
    """Refuse a target time [s] longer than riding the whole course at the floor ``v_min`` takes (Problem 1).

    No ride faster than the floor everywhere takes longer than ``L / v_min``; from standing,
    where the launch (full power, the only admissible control below the floor) takes
    ``launch_s`` [s] over its first ``launch_m`` [m], no ride takes longer than
    ``launch_s + (L - launch_m) / v_min``.

    Raises
    ------
    InfeasibleError
        With that time as the limit.
    """
    objective = problem.objective
    if objective.kind != "min-energy":
        return
    floor = problem.boundary.floor_mps
    slowest = launch_s + (problem.course.length_m - launch_m) / floor
    if objective.target > slowest:
        after = " after the start from standing" if launch_s > 0.0 else " all the way"
        raise InfeasibleError(
            f"the target time {format_duration(objective.target)} (objective.time_s = {objective.target:g} s) is "
            f"longer than the slowest admissible ride of this course, {format_duration(slowest)} ({slowest:.1f} s): "
            f"the {problem.course.length_m:.1f} m at the floor speed {format_speed(floor)}{after} (no admissible "
            f"ride is slower anywhere); give a time of at most {format_duration(slowest)} (the floor is "
            "boundary.min_speed_mps, by default 5 km/h)",
            limit=slowest,
        )
