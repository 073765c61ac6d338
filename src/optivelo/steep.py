r"""Full power around steep climbs, coasting around steep descents: the exact treatment.

Where holding the cruise speed ``V(x)`` would need ``eta > 1`` (a climb) or
``eta < 0`` (a descent), the singular arc is not admissible. The optimal ride then
leaves the cruise *before* the steep section and rejoins it *after* it, at full
power around a climb and coasting around a descent -- the structure known from
energy-efficient train control (Howlett and Pudney 1995; Khmelnitsky 2000;
Albrecht et al. 2016).

Pontryagin's principle in distance form (running cost ``eta q(v) + lambda / v``,
``q = N(v) / v``, resistance ``R(x, v)``) gives the Hamiltonian

.. math:: H = \eta q \sigma + \lambda / v - p R / (m v), \qquad \sigma = 1 + p / (m v)

and the adjoint equation ``p' = -dH/dv``. On the cruise arc ``p = -m v``
(``sigma = 0``). The switching points ``a`` (leave the cruise) and ``b`` (rejoin
it) satisfy ``v = V`` and ``sigma = 0`` at both ends: starting at ``a`` on the
cruise arc, state and adjoint are integrated through the section, and ``a`` is
found by root-finding on ``sigma`` where the speed meets ``V`` again after it.
Consecutive sections whose excursions overlap form one excursion in which the
control switches where ``sigma`` changes sign (power straight into coasting).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import OdeSolution, solve_ivp

from .problem import Problem
from .simulate import ABSOLUTE_TOLERANCE

__all__ = ["Excursion", "MissedError", "Section", "shoot"]

FloatArray = NDArray[np.float64]
CruiseSpeed = Callable[[float], float]
"""``x [m] -> V(x) [m/s]`` for the multiplier at hand."""

_RTOL = 1e-9
"""Relative tolerance of the integration of state and adjoint [-]."""
_ATOL = np.append(ABSOLUTE_TOLERANCE, 1e-9) * 10.0
"""Absolute tolerances of ``(v, t, E, W_D, W_F, p)``; ``p`` is in kg m/s."""


@dataclass(frozen=True)
class Section:
    """A steep stretch where the cruise speed cannot be held.

    Attributes
    ----------
    start_m, end_m : float
        Extent [m] (the grid nodes where the cruise needs ``eta`` outside [0, 1]).
    power_setting : float
        1 for a climb (full power around it), 0 for a descent (coasting).
    """

    start_m: float
    end_m: float
    power_setting: float


class MissedError(Exception):
    """The excursion does not rejoin the cruise arc (or reach the target) on the course.

    Attributes
    ----------
    side : {"fast", "slow"}
        ``"fast"``: full power cannot regain the cruise speed (it is too fast);
        ``"slow"``: coasting does not fall back to it.
    reached_finish : bool
        Whether the excursion went on to B (rather than stalling).
    """

    def __init__(self, side: str, reason: str, reached_finish: bool = False) -> None:
        self.side = side
        self.reached_finish = reached_finish
        super().__init__(reason)


@dataclass(frozen=True)
class Arc:
    """One bang arc of an excursion: constant ``eta`` between two distances."""

    start_m: float
    end_m: float
    power_setting: float
    solution: OdeSolution
    steps_m: FloatArray


@dataclass(frozen=True)
class Excursion:
    """Bang arcs that leave the cruise arc (or start at A) and rejoin it (or end at B).

    Attributes
    ----------
    arcs : tuple of Arc
        In order; ``eta`` alternates between them.
    residual : float
        The condition the entry point must zero: ``sigma`` where the speed meets
        the cruise arc again, or ``v - v_B`` at B.
    """

    arcs: tuple[Arc, ...]
    residual: float

    @property
    def entry_m(self) -> float:
        """Where the excursion leaves the cruise [m]."""
        return self.arcs[0].start_m

    @property
    def exit_m(self) -> float:
        """Where it rejoins the cruise [m]."""
        return self.arcs[-1].end_m

    def state(self, distance_m: ArrayLike) -> FloatArray:
        """``(v, t, E, W_D, W_F, p)`` at distances within the excursion, counted from its entry."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        result = np.empty((6, x.size))
        for arc in self.arcs:
            inside = (x >= arc.start_m) & (x <= arc.end_m)
            if np.any(inside):
                result[:, inside] = np.asarray(arc.solution(x[inside]), dtype=float).reshape(6, -1)
        return result


def _rates(problem: Problem, multiplier: float, x: float, y: FloatArray, eta: float) -> list[float]:
    """Derivatives of ``(v, t, E, W_D, W_F, p)`` on a bang arc (state equation (8) and its adjoint)."""
    v, p = float(y[0]), float(y[5])
    m = problem.rider.mass_kg
    drag, rolling, weight = problem.point_forces(x, v)
    resistance = drag + rolling + weight
    resistance_slope = problem.point_resistance_speed_derivative(x, v)
    power = problem.rider.max_power_at(v)
    q = power / v
    q_slope = (problem.rider.max_power_slope_at(v) * v - power) / v**2
    sigma = 1.0 + p / (m * v)
    adjoint = (
        -eta * q_slope * sigma
        + eta * q * p / (m * v**2)
        + multiplier / v**2
        + (p / m) * (resistance_slope * v - resistance) / v**2
    )
    return [(eta * q - resistance) / (m * v), 1.0 / v, eta * q, drag, rolling, adjoint]


def switching_function(problem: Problem, state: FloatArray) -> float:
    """``sigma = 1 + p / (m v)`` [-]: negative calls for full power, positive for coasting."""
    return 1.0 + float(state[5]) / (problem.rider.mass_kg * float(state[0]))


def shoot(
    problem: Problem,
    multiplier: float,
    cruise: CruiseSpeed,
    sections: list[Section],
    entry_m: float,
    entry_state: FloatArray | None = None,
    to_finish: bool = False,
    final_switch: bool = False,
) -> Excursion:
    """Integrate an excursion from ``entry_m`` through ``sections`` and report its residual.

    Parameters
    ----------
    problem : Problem
        The model.
    multiplier : float
        ``lambda`` [W].
    cruise : callable
        ``V(x)`` for this multiplier [m/s].
    sections : list of Section
        The steep sections the excursion spans, in order.
    entry_m : float
        Where it starts [m].
    entry_state : ndarray, optional
        ``(v, t, E, W_D, W_F)`` at the start when it begins at A (the start arc runs
        into the section); by default it leaves the cruise arc: ``v = V``, ``p = -m v``.
    to_finish : bool
        End at B (the residual is ``v(B) - v_B``) instead of rejoining the cruise.
    final_switch : bool
        With ``to_finish``: after the last section the control may switch once
        more, where ``sigma`` changes sign (into an end arc of the other setting).

    Raises
    ------
    MissedError
        If the rider stalls, or the excursion does not meet the cruise arc again
        before B.
    """
    m = problem.rider.mass_kg
    if entry_state is None:
        v0 = cruise(entry_m)
        y = np.array([v0, 0.0, 0.0, 0.0, 0.0, -m * v0])
    else:
        y = np.append(np.asarray(entry_state, dtype=float), -m * float(entry_state[0]))
    eta = sections[0].power_setting
    arcs: list[Arc] = []
    x = entry_m
    end = problem.course.end_m
    stops = [sections[0].end_m, sections[-1].start_m, sections[-1].end_m, end]
    for k, stop in enumerate(stops):
        if stop <= x and k < len(stops) - 1:
            continue
        switching = (0 < k < 2 and len(sections) > 1) or (k == 3 and final_switch)
        exiting = k == 3 and not to_finish
        while True:
            arc, y, event = _integrate(problem, multiplier, cruise, x, stop, y, eta, switching, exiting)
            arcs.append(arc)
            x = arc.end_m
            if event == "switch":
                eta = 1.0 - eta
                continue
            break
        if event == "exit":
            return Excursion(tuple(arcs), switching_function(problem, y))
        if k == 3 and final_switch and eta == sections[-1].power_setting:
            raise MissedError("slow", "the control never switches into the arc into the finish", reached_finish=True)
        if event == "stall":
            raise MissedError("fast" if eta == 1.0 else "slow", f"the rider stalls at {x:.0f} m")
    if to_finish:
        return Excursion(tuple(arcs), float(y[0]) - problem.boundary.end_speed_mps)
    raise MissedError(
        "fast" if eta == 1.0 else "slow",
        f"{'full power' if eta == 1.0 else 'coasting'} after the steep section at "
        f"{sections[-1].start_m:.0f}-{sections[-1].end_m:.0f} m never meets the cruise speed again",
        reached_finish=True,
    )


def _integrate(
    problem: Problem,
    multiplier: float,
    cruise: CruiseSpeed,
    start_m: float,
    end_m: float,
    y: FloatArray,
    eta: float,
    switching: bool,
    exiting: bool,
) -> tuple[Arc, FloatArray, str]:
    """One bang arc until ``end_m`` or the first event: stall, switch of ``sigma``, or exit onto the cruise."""
    floor = 0.5 * problem.boundary.floor_mps

    def stall(x: float, s: FloatArray) -> float:
        return float(s[0]) - floor

    def switch(x: float, s: FloatArray) -> float:
        return switching_function(problem, s)

    def exit_(x: float, s: FloatArray) -> float:
        return float(s[0]) - cruise(x)

    stall.terminal = True  # type: ignore[attr-defined]
    switch.terminal = True  # type: ignore[attr-defined]
    exit_.terminal = True  # type: ignore[attr-defined]
    exit_.direction = 1.0 if eta == 1.0 else -1.0  # type: ignore[attr-defined]
    events: list[Callable[[float, FloatArray], float]] = [stall]
    names = ["stall"]
    if switching:
        events.append(switch)
        names.append("switch")
    if exiting:
        events.append(exit_)
        names.append("exit")
    result = solve_ivp(
        lambda x, s: _rates(problem, multiplier, x, s, eta),
        (start_m, end_m),
        y,
        method="DOP853",
        dense_output=True,
        events=events,
        rtol=_RTOL,
        atol=_ATOL,
    )
    if result.status < 0:
        raise RuntimeError(f"integration of state and adjoint failed: {result.message}")
    stop, event = float(end_m), "end"
    for name, hits in zip(names, result.t_events, strict=True):
        if hits.size:
            stop, event = float(hits[0]), name
    state = np.asarray(result.sol(stop), dtype=float)
    if event == "exit":  # land exactly on the cruise arc
        state[0] = cruise(stop)
    arc = Arc(start_m, stop, eta, result.sol, np.asarray(result.sol.ts, dtype=float))
    return arc, state, event
