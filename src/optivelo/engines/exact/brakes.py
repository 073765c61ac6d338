r"""Braking into the finish: leave the cruise coasting, then brake at full force down to ``v_B``.

Where the course ends on a descent and the finishing speed ``v_B`` is low,
coasting backwards from B falls to the floor before it meets the cruise arc:
without brakes no ride reaches B at ``v_B``. With a brake force
``B \in [0, B_max]`` (``B_max = m a_brake``) on top of the resistance, the
Hamiltonian of :mod:`optivelo.engines.exact.steep` gains the term ``-p B / (m v)``, so the
brakes are on at full force where the adjoint ``p > 0`` (``sigma > 1``) and off
where ``p < 0``; a singular braking arc (``p = 0`` on an interval) cannot occur,
since there ``p' = lambda / v^2 > 0``. The adjoint equation gains
``-p B / (m v^2)``.

The ride leaves the cruise arc at ``a`` coasting (``v = V``, ``p = -m v``), the
brakes come on where ``p`` rises through 0, and it reaches B; ``a`` is found by
root-finding on ``v(B) - v_B`` (energy-efficient train control: hold, coast,
brake; Howlett and Pudney 1995).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.engines.exact.roots import brentq
from optivelo.engines.exact.steep import (
    ADJOINT_ATOL,
    ADJOINT_RTOL,
    MissedError,
    integrate_until,
    state_adjoint_rates,
)
from optivelo.model.problem import Problem

__all__ = ["BrakeArc", "BrakedFinish", "StalledError", "brake_arc", "braked_finish", "braked_rates", "coast_and_brake"]


_FIRST_STEP_M = 8.0
"""First step back from B in the search for the point that leaves the cruise [m]; the steps double."""
_GUESS_STEP_M = 0.5
"""First step either side of the last multiplier's point [m]; the steps double."""
_MOST_ARCS = 6
"""Most coast and brake arcs one shot may alternate through [-]."""
_STALL_FRACTION = 0.5
"""A shot stalls where the speed falls to this fraction of the floor [-]."""
_STALL_BRACKET_M = 1e-3
"""A bracket between a shot that stalls and one that reaches B is given up this narrow [m]."""
_EXIT_XTOL_M = 1e-9
"""Brent's tolerance on the point that leaves the cruise [m]: ``t_B(lambda)`` is smooth to 1e-9 s with it."""


class StalledError(MissedError):
    """The rider stalls at ``distance_m`` [m] coasting or braking (into the finish, or before a speed limit)."""

    def __init__(self, distance_m: float, where: str = "into the finish") -> None:
        self.distance_m = distance_m
        super().__init__("slow", f"the rider stalls at {distance_m:.0f} m coasting and braking {where}")


@dataclass(frozen=True)
class BrakeArc:
    """One arc of the finish: coasting (``brake_force_n = 0``) or braking at full force, with its dense output."""

    start_m: float
    end_m: float
    brake_force_n: float
    solution: Callable[[ArrayLike], FloatArray]
    steps_m: FloatArray


@dataclass(frozen=True)
class BrakedFinish:
    """The arcs from the point that leaves the cruise to B, coasting and braking.

    Attributes
    ----------
    arcs : tuple of BrakeArc
        Coasting first, then braking (and, rarely, alternating).
    residual_mps : float
        ``v(B) - v_B`` [m/s], zero for the finish returned by :func:`braked_finish`.
    """

    arcs: tuple[BrakeArc, ...]
    residual_mps: float

    @property
    def exit_m(self) -> float:
        """Where the ride leaves the cruise arc [m]."""
        return self.arcs[0].start_m

    def state(self, distance_m: ArrayLike) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances of the finish, counted from :attr:`exit_m`."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        result = np.empty((5, x.size))
        for arc in self.arcs:
            inside = (x >= arc.start_m) & (x <= arc.end_m)
            if np.any(inside):
                result[:, inside] = np.asarray(arc.solution(x[inside]), dtype=float).reshape(6, -1)[:5]
        return result


def braked_rates(problem: Problem, multiplier: float, x: float, y: FloatArray, brake_n: float) -> list[float]:
    """Derivatives of ``(v, t, E, W_D, W_F, p)`` coasting with a brake force ``brake_n`` [N]."""
    rates = state_adjoint_rates(problem, multiplier, x, y, 0.0)
    v, p = float(y[0]), float(y[5])
    m = problem.rider.mass_kg
    rates[0] -= brake_n / (m * v)
    rates[5] -= p * brake_n / (m * v**2)
    return rates


def shoot_finish(problem: Problem, multiplier: float, cruise: Callable[[float], float], exit_m: float) -> BrakedFinish:
    """Coast from the cruise arc at ``exit_m`` [m], braking wherever ``p > 0``, to B; the residual is ``v(B) - v_B``.

    Raises
    ------
    StalledError
        If the rider stalls.
    MissedError
        If the brakes switch more often than a finish can.
    """
    return coast_and_brake(
        problem, multiplier, cruise, exit_m, problem.course.end_m, problem.boundary.end_speed_mps
    )


def coast_and_brake(
    problem: Problem,
    multiplier: float,
    cruise: Callable[[float], float],
    exit_m: float,
    end_m: float,
    target_mps: float,
    where: str = "into the finish",
) -> BrakedFinish:
    """Coast from the cruise arc at ``exit_m`` [m], braking wherever ``p > 0``, to ``end_m`` [m].

    The residual of the result is the speed at ``end_m`` less ``target_mps`` [m/s];
    ``where`` names the arcs in errors.

    Raises
    ------
    StalledError
        If the rider stalls.
    MissedError
        If the brakes switch more often than :data:`_MOST_ARCS` allows.
    """
    m = problem.rider.mass_kg
    v0 = cruise(exit_m)
    y = np.array([v0, 0.0, 0.0, 0.0, 0.0, -m * v0])
    arcs: list[BrakeArc] = []
    x, braking = exit_m, False
    while x < end_m:
        if len(arcs) == _MOST_ARCS:
            raise MissedError("slow", f"the brakes switch more than {_MOST_ARCS} times {where}")
        brake = problem.rider.max_brake_force_n if braking else 0.0
        arc, y, event = brake_arc(problem, multiplier, x, end_m, y, brake, where=where)
        arcs.append(arc)
        x = arc.end_m
        if event == "stall":
            raise StalledError(x, where)
        braking = not braking
    return BrakedFinish(tuple(arcs), float(y[0]) - target_mps)


def brake_arc(
    problem: Problem,
    multiplier: float,
    start_m: float,
    end_m: float,
    y: FloatArray,
    brake_n: float,
    switching: bool = True,
    where: str = "into the finish",
) -> tuple[BrakeArc, FloatArray, str]:
    """One arc of state and adjoint at a fixed brake force [N] until ``end_m`` [m] or the first event.

    The events: a stall, and (``switching``, for a rider with brakes) the adjoint
    crossing 0, where the brakes switch. Returns the arc, the state where it stops
    and ``"end"``, ``"stall"`` or ``"switch"``; ``where`` names the arc in errors.
    """
    from optivelo.model.kernels import power_table

    floor = _STALL_FRACTION * problem.boundary.floor_mps
    direction = -1.0 if brake_n > 0.0 else 1.0
    switches = switching and problem.rider.has_brakes
    table = power_table(problem.rider)
    solution: Callable[[ArrayLike], FloatArray]
    if table is not None:  # compiled (engines.exact.bang); N(v) does not enter: eta = 0
        from optivelo.engines.exact.bang import BangEvents, bang_arc

        events = BangEvents(floor, False, brake_n=brake_n, brake_switch=direction if switches else 0.0,
                            after_start=True)
        solution, stop, event, steps, _ = bang_arc(
            problem, table, multiplier, 0.0, start_m, end_m, y, events, ADJOINT_RTOL, ADJOINT_ATOL
        )
    else:
        solution, stop, event, steps = _brake_arc_scipy(
            problem, multiplier, start_m, end_m, y, brake_n, (floor, direction, switches), where
        )
    state = np.asarray(solution(stop), dtype=float).reshape(6)
    return BrakeArc(start_m, stop, brake_n, solution, steps), state, event


def _brake_arc_scipy(
    problem: Problem,
    multiplier: float,
    start_m: float,
    end_m: float,
    y: FloatArray,
    brake_n: float,
    events_given: tuple[float, float, bool],
    where: str,
) -> tuple[Callable[[ArrayLike], FloatArray], float, str, FloatArray]:
    """:func:`brake_arc` by scipy's DOP853 on the Python rates (a rider whose ``N(v)`` is a Python function)."""
    floor, direction, switches = events_given

    def stall(x: float, s: FloatArray) -> float:
        return float(s[0]) - floor

    def switch(x: float, s: FloatArray) -> float:
        return float(s[5])

    switch.direction = direction  # type: ignore[attr-defined]
    events = {"stall": stall, "switch": switch} if switches else {"stall": stall}
    solution, stop, event, steps, _ = integrate_until(
        lambda x, s: braked_rates(problem, multiplier, x, s, brake_n), start_m, end_m, y, events, where, True
    )
    return solution, stop, event, steps


def braked_finish(
    problem: Problem,
    multiplier: float,
    cruise: Callable[[float], float],
    earliest_m: float,
    guess_m: float | None = None,
) -> BrakedFinish:
    """The finish that leaves the cruise at ``a >= earliest_m`` [m] and reaches B at exactly ``v_B``.

    The search brackets a sign change of ``v(B) - v_B`` in ``a``: outwards from
    ``guess_m`` (the point found for the last multiplier) when given, else back
    from B, in doubling steps. A shot that stalls counts as too slow, the more
    so the earlier it stalls (:func:`finish_residual`). Brent's method then fixes ``a``.

    Raises
    ------
    MissedError
        If no point after ``earliest_m`` leads to ``v_B``.
    """
    end = problem.course.end_m

    def residual(a: float) -> tuple[float, bool]:
        return finish_residual(problem, multiplier, cruise, a)

    points = [end]
    centre = end if guess_m is None or not earliest_m <= guess_m < end else guess_m
    step = _FIRST_STEP_M if centre == end else _GUESS_STEP_M
    if centre < end:
        points.append(centre)
    values = {end: cruise(end) - problem.boundary.end_speed_mps}
    while centre - step > earliest_m or centre + step < end:
        points.extend(p for p in (centre - step, centre + step) if earliest_m <= p < end and p not in values)
        step *= 2.0
    stalled: dict[float, bool] = {}
    for a in [p for p in points if p != end] + [earliest_m]:
        values[a], stalled[a] = residual(a)
        ordered = sorted(values)
        k = ordered.index(a)
        for left, right in ((k - 1, k), (k, k + 1)):
            if left < 0 or right >= len(ordered):
                continue
            lo, hi = ordered[left], ordered[right]
            if np.sign(values[lo]) == np.sign(values[hi]):
                continue
            bracket = _without_stalls(residual, lo, hi, values[lo], stalled.get(lo, False))
            if bracket is not None:
                root = float(brentq(lambda a: residual(a)[0], *bracket, xtol=_EXIT_XTOL_M, rtol=1e-12))
                return shoot_finish(problem, multiplier, cruise, root)
    raise MissedError("fast", "coasting and braking from the cruise arc does not bring the rider to the finish speed")


def _without_stalls(
    residual: Callable[[float], tuple[float, bool]], lo: float, hi: float, lo_value: float, lo_stalled: bool
) -> tuple[float, float] | None:
    """Shrink a bracket whose earlier end stalls until neither end does; ``None`` if the sign change is the stall.

    The residual jumps where the shot just fails to cross a rise and stalls: only
    a sign change between shots that reach B is a root.
    """
    while lo_stalled:
        if hi - lo < _STALL_BRACKET_M:
            return None
        middle = 0.5 * (lo + hi)
        value, stalls = residual(middle)
        if stalls or np.sign(value) == np.sign(lo_value):
            lo, lo_value, lo_stalled = middle, value, stalls
        else:
            hi = middle
    return lo, hi


def finish_residual(
    problem: Problem, multiplier: float, cruise: Callable[[float], float], exit_m: float
) -> tuple[float, bool]:
    """``v(B) - v_B`` [m/s] of the finish from ``exit_m`` [m], and whether it stalls.

    A shot that stalls at ``x_s`` scores ``v_stall - v_B - (B - x_s) / (1 s)``:
    lower the earlier it stalls.
    """
    try:
        return shoot_finish(problem, multiplier, cruise, exit_m).residual_mps, False
    except StalledError as stalled:
        floor = _STALL_FRACTION * problem.boundary.floor_mps
        return floor - problem.boundary.end_speed_mps - (problem.course.end_m - stalled.distance_m) / 1.0, True
