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

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.engines.exact.roots import brentq
from optivelo.errors import NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.arcs import BoundaryArc
from optivelo.ride.simulate import ABSOLUTE_TOLERANCE

if TYPE_CHECKING:  # scipy.integrate takes a while to load: solve_ivp is imported where it integrates
    from scipy.integrate import OdeSolution

__all__ = [
    "ADJOINT_ATOL",
    "ADJOINT_RTOL",
    "CruiseEngine",
    "Excursion",
    "Excursions",
    "MissedError",
    "Section",
    "shoot",
    "state_adjoint_rates",
]

CruiseSpeed = Callable[[float], float]
"""``x [m] -> V(x) [m/s]`` for the multiplier at hand."""

_GUESS_RADIUS_M = 500.0
"""An excursion's entry at the last multiplier seeds the search for sections this close [m]."""
_RECOVERY_M = 3000.0
"""An excursion must rejoin the cruise within this distance after its sections, plus their length [m]."""
_EVALUATION_BUDGET = 250_000
"""Most evaluations of state and adjoint rates one solve may spend on excursions before it gives up [-]."""
_MOST_SWITCHES = 40
"""Most switches of the control one excursion may make; more is chattering on a singular stretch [-]."""
_SEARCH_STEP_M = 4.0
"""First step of the search for an excursion's entry point [m]; the steps double."""
ADJOINT_RTOL = 1e-9
"""Relative tolerance of the integration of state and adjoint [-]."""
ADJOINT_ATOL = np.append(ABSOLUTE_TOLERANCE, 1e-9) * 10.0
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

    def __init__(self, side: str, reason: str, reached_finish: bool = False, evaluations: int = 0) -> None:
        self.side = side
        self.reached_finish = reached_finish
        self.evaluations = evaluations
        super().__init__(reason)


@dataclass(frozen=True)
class Arc:
    """One bang arc of an excursion: constant ``eta`` between two distances."""

    start_m: float
    end_m: float
    power_setting: float
    solution: Callable[[ArrayLike], FloatArray]
    steps_m: FloatArray
    evaluations: int = 0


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
    def evaluations(self) -> int:
        """Evaluations of the rates the integration took [-]."""
        return sum(arc.evaluations for arc in self.arcs)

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


def state_adjoint_rates(problem: Problem, multiplier: float, x: float, y: FloatArray, eta: float) -> list[float]:
    """Derivatives of ``(v, t, E, W_D, W_F, p)`` on a bang arc (state equation (8) and its adjoint)."""
    v, p = float(y[0]), float(y[5])
    m = problem.rider.mass_kg
    drag, rolling, weight, resistance_slope = problem.point_resistance(x, v)
    resistance = drag + rolling + weight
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
    cruise_array: Callable[[FloatArray], FloatArray] | None = None,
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
    cruise_array : callable, optional
        ``V`` on an array of distances (by default ``cruise`` point by point).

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
    if not to_finish:  # an excursion that has not rejoined the cruise by then will not
        end = min(end, sections[-1].end_m + _RECOVERY_M + (sections[-1].end_m - sections[0].start_m))
    stops = [sections[0].end_m, sections[-1].start_m, sections[-1].end_m, end]
    for k, stop in enumerate(stops):
        if stop <= x and k < len(stops) - 1:
            continue
        switching = (0 < k < 2 and len(sections) > 1) or (k == 3 and final_switch)
        exiting = k == 3 and not to_finish
        while True:
            arc, y, event = _integrate(problem, multiplier, (cruise, cruise_array), x, stop, y, eta, switching,
                                       exiting)
            arcs.append(arc)
            x = arc.end_m
            if event == "switch" and len(arcs) > _MOST_SWITCHES:
                raise MissedError(
                    "fast" if eta == 1.0 else "slow",
                    f"the control switches more than {_MOST_SWITCHES} times in the excursion from {entry_m:.0f} m "
                    f"(it chatters at {x:.0f} m): a singular stretch inside the steep sections",
                    evaluations=sum(arc.evaluations for arc in arcs),
                )
            if event == "switch":
                eta = 1.0 - eta
                continue
            break
        if event == "exit":
            return Excursion(tuple(arcs), switching_function(problem, y))
        if k == 3 and final_switch and eta == sections[-1].power_setting:
            raise MissedError(
                "slow",
                "the control never switches into the arc into the finish",
                reached_finish=True,
                evaluations=sum(arc.evaluations for arc in arcs),
            )
        if event == "stall":
            used = sum(arc.evaluations for arc in arcs)
            raise MissedError("fast" if eta == 1.0 else "slow", f"the rider stalls at {x:.0f} m", evaluations=used)
    if to_finish:
        return Excursion(tuple(arcs), float(y[0]) - problem.boundary.end_speed_mps)
    raise MissedError(
        "fast" if eta == 1.0 else "slow",
        f"{'full power' if eta == 1.0 else 'coasting'} after the steep section at "
        f"{sections[-1].start_m:.0f}-{sections[-1].end_m:.0f} m never meets the cruise speed again",
        reached_finish=end == problem.course.end_m,
        evaluations=sum(arc.evaluations for arc in arcs),
    )


def _integrate(
    problem: Problem,
    multiplier: float,
    cruises: tuple[CruiseSpeed, Callable[[FloatArray], FloatArray] | None],
    start_m: float,
    end_m: float,
    y: FloatArray,
    eta: float,
    switching: bool,
    exiting: bool,
) -> tuple[Arc, FloatArray, str]:
    """One bang arc until ``end_m`` or the first event: stall, switch of ``sigma``, or exit onto the cruise.

    On the compiled kernel (:func:`~optivelo.engines.exact.bang.bang_arc`) unless the
    rider's ``N(v)`` is a Python function, then by scipy (:func:`integrate_until`).
    """
    from optivelo.model.kernels import power_table

    cruise, cruise_array = cruises
    floor = 0.5 * problem.boundary.floor_mps
    table = power_table(problem.rider)
    solution: Callable[[ArrayLike], FloatArray]
    if table is not None:
        from optivelo.engines.exact.bang import BangEvents, bang_arc

        def speeds(x: FloatArray) -> FloatArray:
            return cruise_array(x) if cruise_array is not None else np.array([cruise(float(s)) for s in x])

        events = BangEvents(floor, switching, (1.0 if eta == 1.0 else -1.0) if exiting else 0.0, cruise, speeds)
        solution, stop, event, steps, evaluations = bang_arc(
            problem, table, multiplier, eta, start_m, end_m, y, events, ADJOINT_RTOL, ADJOINT_ATOL
        )
    else:
        solution, stop, event, steps, evaluations = _integrate_scipy(
            problem, multiplier, cruise, start_m, end_m, y, eta, switching, exiting
        )
    state = np.asarray(solution(stop), dtype=float).reshape(6)
    if event == "exit":  # land exactly on the cruise arc
        state[0] = cruise(stop)
    return Arc(start_m, stop, eta, solution, steps, evaluations), state, event


def _integrate_scipy(
    problem: Problem,
    multiplier: float,
    cruise: CruiseSpeed,
    start_m: float,
    end_m: float,
    y: FloatArray,
    eta: float,
    switching: bool,
    exiting: bool,
) -> tuple[Callable[[ArrayLike], FloatArray], float, str, FloatArray, int]:
    """:func:`_integrate`'s arc by scipy's DOP853 on the Python rates."""
    floor = 0.5 * problem.boundary.floor_mps

    def stall(x: float, s: FloatArray) -> float:
        return float(s[0]) - floor

    def switch(x: float, s: FloatArray) -> float:
        return switching_function(problem, s)

    def exit_(x: float, s: FloatArray) -> float:
        return float(s[0]) - cruise(x)

    exit_.direction = 1.0 if eta == 1.0 else -1.0  # type: ignore[attr-defined]
    events: dict[str, Callable[[float, FloatArray], float]] = {"stall": stall}
    if switching:
        events["switch"] = switch
    if exiting:
        events["exit"] = exit_
    return integrate_until(
        lambda x, s: state_adjoint_rates(problem, multiplier, x, s, eta), start_m, end_m, y, events
    )


def integrate_until(
    rates: Callable[[float, FloatArray], list[float]],
    start_m: float,
    end_m: float,
    y: FloatArray,
    events: Mapping[str, Callable[[float, FloatArray], float]],
    where: str = "",
    after_start: bool = False,
) -> tuple[OdeSolution, float, str, FloatArray, int]:
    """Integrate state and adjoint from ``start_m`` to ``end_m`` [m] until the first of the named events.

    Parameters
    ----------
    rates : callable
        ``(x, y) -> dy/dx`` of ``(v, t, E, W_D, W_F, p)``.
    start_m, end_m : float
        The interval [m].
    y : ndarray
        The state and adjoint at ``start_m``.
    events : mapping of str to callable
        Event functions by name, all terminal (a ``direction`` attribute is kept).
    where : str
        Names the arc in the error of a failed integration.
    after_start : bool
        Ignore events exactly at ``start_m``.

    Returns
    -------
    solution, stop_m, event, steps_m, evaluations
        Dense output, where it stopped [m], the event's name (``"end"`` without
        one), the integrator's steps [m] and its evaluations of ``rates``.
    """
    from scipy.integrate import solve_ivp  # here: scipy.integrate takes a while to load
    for function in events.values():
        function.terminal = True  # type: ignore[attr-defined]
    result = solve_ivp(
        rates, (start_m, end_m), y, method="DOP853", dense_output=True, events=list(events.values()),
        rtol=ADJOINT_RTOL, atol=ADJOINT_ATOL,
    )  # fmt: skip
    if result.status < 0:
        raise RuntimeError(f"integration of state and adjoint{where and ' ' + where} failed: {result.message}")
    stop, event = float(end_m), "end"
    for name, hits in zip(events, result.t_events, strict=True):
        if hits.size and (not after_start or float(hits[0]) > start_m):
            stop, event = float(hits[0]), name
    return result.sol, stop, event, np.asarray(result.sol.ts, dtype=float), int(result.nfev)


class CruiseEngine(Protocol):
    """What :class:`Excursions` needs of the exact engine."""

    problem: Problem
    entry_guesses: dict[tuple[float, int], float]
    shots: int

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """``V(x)`` [m/s] for a multiplier [W]."""
        ...

    def cruise_speeds(self, distance_m: FloatArray, multiplier: float) -> FloatArray:
        """``V`` [m/s] at an array of distances for a multiplier [W]."""
        ...


class Excursions:
    """The excursions around the steep sections of one candidate path.

    Sections are taken in order; an excursion whose entry would lie before the
    end of the previous one is merged with it (the control then switches inside,
    power straight into coasting), and one that would start before the start arc
    meets the cruise begins at A when the start arc has the same power setting.
    Likewise at the finish.

    Attributes
    ----------
    found : list of Excursion
        In order along the course.
    from_start, to_finish : bool
        Whether the first starts at A, and whether the last ends at B.
    """

    def __init__(
        self,
        engine: CruiseEngine,
        multiplier: float,
        start_arc: BoundaryArc | None,
        entry: float,
        end_arc: BoundaryArc | None,
        exit_: float,
        open_end: bool = False,
    ) -> None:
        self.engine = engine
        self.open_end = open_end
        self.multiplier = multiplier
        self.start_arc, self.entry = start_arc, entry
        self.end_arc, self.exit = end_arc, exit_
        self.found: list[Excursion] = []
        self.groups: list[list[Section]] = []
        self.from_start = False
        self.to_finish = False
        self._shots: dict[tuple[float, float, float, bool], Excursion | MissedError] = {}

    def cruise(self, distance_m: float) -> float:
        """``V(x)`` [m/s] for this multiplier."""
        return self.engine.cruise_at(distance_m, self.multiplier)

    def cruise_array(self, distance_m: FloatArray) -> FloatArray:
        """``V`` [m/s] at an array of distances for this multiplier."""
        return self.engine.cruise_speeds(distance_m, self.multiplier)

    def solve(self, sections: list[Section]) -> Excursions:
        """Find the excursions around ``sections`` (in order); returns itself."""
        pending = list(sections)
        while pending:
            group = [pending.pop(0)]
            while True:
                excursion = self.free(group, self.found[-1].exit_m if self.found else self.entry, last=not pending)
                if excursion is None and self.found:
                    self.found.pop()
                    group = self.groups.pop() + group
                    continue
                if excursion is None:
                    excursion = self.from_a(group)
                if pending and not self.to_finish and pending[0].start_m <= excursion.exit_m:
                    group.append(pending.pop(0))
                    self.to_finish = False
                    continue
                break
            self.found.append(excursion)
            self.groups.append(group)
        if self.open_end and not self.to_finish:
            raise MissedError("slow", "full power into the finish falls to the floor before it meets the cruise")
        return self

    def final_switch(self, group: list[Section]) -> bool:
        """Whether the control must switch once more between the last section and B."""
        return self.end_arc is not None and self.end_arc.power_setting != group[-1].power_setting

    def free(self, group: list[Section], earliest_m: float, last: bool) -> Excursion | None:
        """The excursion around ``group`` with its entry between ``earliest_m`` and the first section.

        ``None`` when no entry in that range zeroes the residual (the excursion
        would begin before ``earliest_m``).
        """
        first = group[0].start_m
        self.to_finish = self.open_end and last
        if not self.to_finish:
            try:
                probe = self.shoot(group, first)
                self.to_finish = probe.exit_m > self.exit and self.end_arc is not None
            except MissedError as missed:
                if not (missed.reached_finish and self.end_arc is not None):
                    raise
                self.to_finish = True
        residuals: list[tuple[float, float]] = []
        for a in self.candidates(group, earliest_m):
            try:
                residual = self.shoot(group, a).residual
            except MissedError:
                continue
            residuals.append((a, residual))
            residuals.sort()
            k = residuals.index((a, residual))
            for left, right in ((k - 1, k), (k, k + 1)):
                if left >= 0 and right < len(residuals) and np.sign(residuals[left][1]) != np.sign(residuals[right][1]):
                    lo, hi = residuals[left][0], residuals[right][0]
                    root = float(brentq(lambda s: self.shoot(group, s).residual, lo, hi, xtol=1e-5, rtol=1e-12))
                    self.engine.entry_guesses[(group[0].power_setting, round(first))] = root
                    return self.shoot(group, root)
        return None

    def candidates(self, group: list[Section], earliest_m: float) -> list[float]:
        """Entry points to try, nearest the last multiplier's entry first, else backwards from the section."""
        first = group[0].start_m
        guesses = [
            entry
            for (setting, start), entry in self.engine.entry_guesses.items()
            if setting == group[0].power_setting
            and abs(start - first) < _GUESS_RADIUS_M
            and earliest_m <= entry < first
        ]
        points: list[float] = []
        step = _SEARCH_STEP_M
        if guesses:
            centre = guesses[0]
            points.append(centre)
            while centre - step > earliest_m or centre + step < first:
                points.extend(p for p in (centre - step, centre + step) if earliest_m <= p <= first)
                step *= 2.0
            return [*points, earliest_m, first]
        points.append(first)
        while points[-1] > earliest_m:
            points.append(max(first - step, earliest_m))
            step *= 2.0
        return points

    def shoot(self, group: list[Section], entry_m: float) -> Excursion:
        """The excursion from ``entry_m`` on the cruise arc (to B when it runs into the end arc); memoised."""
        key = (group[0].start_m, group[-1].end_m, entry_m, self.to_finish)
        if key not in self._shots:
            if self.engine.shots > _EVALUATION_BUDGET:
                raise NotAdmissibleError(
                    f"the steep sections need more than {_EVALUATION_BUDGET} rate evaluations of trial excursions: "
                    'the exact construction gives up (method "collocation" or "auto" plans such courses)'
                )
            try:
                self._shots[key] = shoot(
                    self.engine.problem,
                    self.multiplier,
                    self.cruise,
                    group,
                    entry_m,
                    to_finish=self.to_finish,
                    final_switch=self.to_finish and self.final_switch(group),
                    cruise_array=self.cruise_array,
                )
            except MissedError as missed:
                self._shots[key] = missed
            spent = self._shots[key]
            self.engine.shots += spent.evaluations
        shot = self._shots[key]
        if isinstance(shot, MissedError):
            raise shot
        return shot

    def from_a(self, group: list[Section]) -> Excursion:
        """The excursion when the start arc runs into it before meeting the cruise.

        With the same power setting the start arc simply continues (its adjoint at A
        is free). With the other setting the control switches on the start arc, at
        the point where ``sigma = 0`` (``p = -m v``), found by root-finding on the
        residual where the excursion rejoins the cruise.
        """
        arc = self.start_arc
        problem = self.engine.problem
        if arc is None or len(group) > 1 or self.to_finish:
            raise self.too_close(group)
        self.from_start = True
        start = problem.course.start_m
        if arc.power_setting == group[0].power_setting:
            return shoot(
                problem, self.multiplier, self.cruise, group, start, arc.state(start)[:, 0],
                cruise_array=self.cruise_array,
            )

        def residual(s: float) -> float:
            return self.from_switch(group, s).residual

        candidates = np.linspace(start, self.entry, 17)[1:]
        previous: tuple[float, float] | None = None
        for s in candidates:
            try:
                value = residual(float(s))
            except MissedError:
                previous = None
                continue
            if previous is not None and np.sign(value) != np.sign(previous[1]):
                root = brentq(residual, previous[0], float(s), xtol=1e-6, rtol=1e-12)
                return self.from_switch(group, float(root))
            previous = (float(s), value)
        raise self.too_close(group)

    def from_switch(self, group: list[Section], switch_m: float) -> Excursion:
        """The excursion that leaves the start arc at ``switch_m`` [m], with the arc before it."""
        arc = self.start_arc
        assert arc is not None
        problem = self.engine.problem
        excursion = shoot(
            problem, self.multiplier, self.cruise, group, switch_m, arc.state(switch_m)[:, 0],
            cruise_array=self.cruise_array,
        )
        lead = Arc(problem.course.start_m, switch_m, arc.power_setting, _WithAdjoint(arc), arc.steps_m)
        return Excursion((lead, *excursion.arcs), excursion.residual)

    def too_close(self, group: list[Section]) -> NotAdmissibleError:
        """The error for a steep stretch the construction cannot join to the start arc."""
        where = f"{group[0].start_m:.0f}-{group[-1].end_m:.0f} m"
        return NotAdmissibleError(
            f"the steep section(s) at {where} lie too close to the start for the exact construction "
            "to join them to the start arc",
            group[0].start_m,
        )


class _WithAdjoint:
    """A boundary arc's dense output with a zero adjoint row appended, to sit in an excursion."""

    def __init__(self, arc: BoundaryArc) -> None:
        self.arc = arc

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        state = self.arc.state(distance_m)
        return np.vstack([state, np.zeros((1, state.shape[1]))])
