r"""A coasting descent into a speed limit: coast, brake as late as possible, ride the limit, coast back to the cruise.

Around a steep descent the exact ride leaves the cruise at ``a`` coasting and
rejoins it at ``b`` (:mod:`~optivelo.engines.exact.steep`). Where that coast
would exceed the course's speed limit (a corner at the foot of the descent,
eq. 29), the state constraint ``v <= v_max(x)`` binds and the ride becomes

1. the cruise to ``a``, then coasting until the speed meets the *envelope* ``U``
   (at ``c``): the highest speed from which the rider can still keep the limit.
   ``U`` is the limit where the limit can be held (``-B_max <= T``, the thrust of
   eq. (8) on the limit; :func:`~optivelo.engines.exact.limits.hold_controls`) and,
   before a stretch where the limit falls faster than full braking can follow,
   the full-braking curve that lands on the limit at the end ``u_1`` of that stretch;
2. full braking along ``U`` from ``c`` to ``u_1`` (as late as possible: between ``a``
   and the limit the rider does no work, so the ride's cost there is ``lambda t``
   alone and the highest ride under the limit is the cheapest), then riding the
   limit (the brakes, or the power, that hold it) to ``w``, where holding it
   first needs power after the foot of the dip;
3. coasting from ``w`` until the speed falls back to the cruise ``V`` at ``b``:
   past ``w`` the ride is free again and lies above ``V``, where Miele's comparison
   (paper, Appendix; :mod:`~optivelo.engines.exact.limits`) makes the steepest fall
   without brakes, coasting, the cheapest way back.

At the junctions with the constraint the adjoint may jump, so the shooting
conditions of the free excursion (``sigma = 0`` at ``b``) do not hold; what fixes
``a`` is the cost itself. For the multiplier at hand the ride from the cruise
before the descent to ``w`` costs

.. math:: J(a) = \int_{x_0}^{a} (T^+ + \lambda / V)\,dx + \lambda\,t(a \to w) + E(c \to w),

and everything after ``w`` does not depend on ``a``: ``a`` is the minimiser of
``J`` over the cruise before the descent (a scan, then Brent's bounded method).

Scope: one group of descents coasted as one excursion (no power inside), the
first stretch where the free coast exceeds the limit; the coast from ``w`` must
keep the limit (a second corner on the same descent is not covered), and the
coast must meet the envelope after ``u_m``, where the braking curve rises above
the limit. Other cases raise :class:`~optivelo.errors.NotAdmissibleError` (so
that method "auto" hands them to collocation) or, where they depend on the
multiplier, :class:`~optivelo.engines.exact.steep.MissedError`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.engines.exact.brakes import BrakeArc, BrakedFinish
from optivelo.engines.exact.limits import LimitRide, Zone, hold_controls, ride_on_limit, speed_limit
from optivelo.engines.exact.roots import bounded_minimum, brentq
from optivelo.engines.exact.steep import ADJOINT_ATOL, ADJOINT_RTOL, Excursion, MissedError
from optivelo.errors import NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.simulate import ABSOLUTE_TOLERANCE, RELATIVE_TOLERANCE

if TYPE_CHECKING:  # scipy.integrate takes a while to load: solve_ivp is imported where it integrates
    from scipy.integrate import OdeSolution

__all__ = ["DescentLimits", "Envelope", "exceeds_limit"]

_SAMPLE_M = 0.5
"""Spacing of the samples on which an excursion is compared with the limit, and the limit's thrust found [m]."""
_SPEED_SLACK_MPS = 1e-6
"""A coast this little above the limit keeps it [m/s]."""
_REACH_M = 800.0
"""Farthest before the excursion's own entry the cruise is left to meet the limit [m]."""
_TABLE_M = 0.1
"""Spacing of the table of ``U`` on which the coast's cells are checked for meeting it [m]."""
_SCAN_POINTS = 24
"""Points of the first scan of ``J(a)`` [-]."""
_GUESS_WINDOW_M = 3.0
"""Half-width of the window around the last multiplier's ``a`` searched first [m]."""
_XTOL_M = 1e-3
"""Brent's tolerance on ``a`` [m] (``J`` is stationary there: its error is second order)."""


class DescentEngine(Protocol):
    """What :class:`DescentLimits` needs of the exact engine."""

    problem: Problem

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """``V(x)`` [m/s] for a multiplier [W]."""
        ...

    def cruise_speeds(self, distance_m: FloatArray, multiplier: float) -> FloatArray:
        """``V`` [m/s] at an array of distances for a multiplier [W]."""
        ...

    def cruise_thrust(self, x: FloatArray, multiplier: float) -> FloatArray:
        """``T`` [N] that holds the cruise at sorted distances [m]."""
        ...


def exceeds_limit(problem: Problem, excursion: Excursion) -> bool:
    """Whether the excursion's speed exceeds the course's speed limit anywhere."""
    limit = problem.course.speed_limit_mps
    if limit is None:
        return False
    x = _samples(excursion.entry_m, excursion.exit_m)
    return bool(np.any(excursion.state(x)[0] > limit(x) + _SPEED_SLACK_MPS))


def _samples(a: float, b: float) -> FloatArray:
    return np.linspace(a, b, max(int((b - a) / _SAMPLE_M), 2) + 1)


@dataclass(frozen=True)
class Envelope:
    """The highest speed from which the rider keeps the limit before ``w``, and the ride along it.

    Attributes
    ----------
    exit_m : float
        ``w``: where the ride leaves the limit coasting [m].
    landing_m : float
        ``u_1``: where the braking curve lands on the limit (``-inf``: the limit can be held all along) [m].
    meets_m : float
        ``u_m``: where the braking curve, followed back, rises above the limit [m].
    braking : OdeSolution or None
        ``(v, t, W_D, W_F)`` of full braking, counted from ``u_1`` (``t`` negative before it).
    braking_steps_m : ndarray
        Its integrator's steps [m].
    held : OdeSolution
        ``(t, E, W_D, W_F)`` along the limit, counted from ``held_from_m``.
    held_from_m : float
        Where ``held`` starts [m].
    held_steps_m : ndarray
        Its integrator's steps [m].
    """

    exit_m: float
    landing_m: float
    meets_m: float
    braking: OdeSolution | None
    braking_steps_m: FloatArray
    held: OdeSolution
    held_from_m: float
    held_steps_m: FloatArray
    _table: list[tuple[FloatArray, FloatArray]] = field(default_factory=list, repr=False, compare=False)

    def speed(self, problem: Problem, x: FloatArray) -> FloatArray:
        """``U`` at distances [m/s]."""
        u = speed_limit(problem)(x)
        if self.braking is not None:
            on = (x >= self.meets_m) & (x <= self.landing_m)
            if np.any(on):
                u[on] = np.asarray(self.braking(x[on]), dtype=float)[0]
        return u

    def table(self, problem: Problem) -> tuple[FloatArray, FloatArray]:
        """``U`` on samples :data:`_TABLE_M` apart up to ``w``, from :data:`_REACH_M` before the envelope's start."""
        if not self._table:
            start = max(min(self.meets_m, self.held_from_m) - _REACH_M, problem.course.start_m)
            x = np.arange(start, self.exit_m + _TABLE_M, _TABLE_M)
            self._table.append((x, self.speed(problem, x)))
        return self._table[0]

    def cost_from(self, point_m: float, multiplier: float) -> float:
        """``lambda t + E`` [J] along ``U`` from ``point_m`` to ``w``."""
        start = max(point_m, self.landing_m)
        held_end = np.asarray(self.held(self.exit_m), dtype=float)
        held_start = np.asarray(self.held(start), dtype=float)
        cost = multiplier * (held_end[0] - held_start[0]) + held_end[1] - held_start[1]
        if point_m < self.landing_m:
            assert self.braking is not None
            cost -= multiplier * float(np.asarray(self.braking(point_m), dtype=float)[1])
        return float(cost)


class _BrakingState:
    """Full braking along ``U`` from ``c`` as an arc of an approach: ``(v, t, E, W_D, W_F, p)`` counted from ``a``."""

    def __init__(self, braking: OdeSolution, start: FloatArray, start_m: float) -> None:
        self.braking = braking
        self.start = start
        self.origin = np.asarray(braking(start_m), dtype=float)

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        curve = np.asarray(self.braking(x), dtype=float).reshape(4, -1)
        rows = np.empty((6, x.size))
        rows[0] = curve[0]
        rows[1] = self.start[1] + curve[1] - self.origin[1]
        rows[2] = self.start[2]
        rows[3] = self.start[3] + curve[2] - self.origin[2]
        rows[4] = self.start[4] + curve[3] - self.origin[3]
        rows[5] = 0.0
        return rows


class _Offset:
    """A dense output less its value at a point (the held state counted from the limit's entry)."""

    def __init__(self, solution: Callable[[ArrayLike], FloatArray], origin_m: float) -> None:
        self.solution = solution
        self.origin = np.asarray(solution(origin_m), dtype=float)

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        value = np.asarray(self.solution(distance_m), dtype=float)
        return value - (self.origin if value.ndim == 1 else self.origin[:, None])


class _StateRows:
    """A bang arc's ``(v, t, E, W_D, W_F)`` without its adjoint."""

    def __init__(self, solution: Callable[[ArrayLike], FloatArray]) -> None:
        self.solution = solution

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        return np.asarray(self.solution(distance_m), dtype=float)[:5]


class DescentLimits:
    """The rides of coasting descents into speed limits, one engine's worth (see the module).

    Attributes
    ----------
    guesses : dict
        ``a`` for the last multiplier, by the rounded ``w`` [m]: the next search starts there
        (given: shared with other problems on the same course and rider, as are the envelopes).
    """

    def __init__(
        self,
        engine: DescentEngine,
        guesses: dict[int, float] | None = None,
        envelopes: dict[tuple[int, int], Envelope] | None = None,
    ) -> None:
        self.engine = engine
        self.problem = engine.problem
        self.guesses = {} if guesses is None else guesses
        self._envelopes = {} if envelopes is None else envelopes

    def ride(self, multiplier: float, excursion: Excursion, latest_entry_m: float, earliest_m: float,
             latest_m: float) -> LimitRide:
        """The ride around a coasting excursion that exceeds the limit, leaving the cruise after ``earliest_m``.

        ``latest_entry_m`` is where the descent begins (the cruise cannot be held past
        it); ``latest_m`` where the next piece of the path begins [m].

        Raises
        ------
        NotAdmissibleError
            Where the case is outside the construction's scope (the module).
        MissedError
            Where no ride of this form exists for the multiplier.
        """
        if not self.problem.rider.has_brakes:  # the corner is then kept by coasting earlier: another structure
            raise NotAdmissibleError(
                f"the coast around the descent at {excursion.entry_m:.0f}-{excursion.exit_m:.0f} m exceeds the speed "
                "limit and the rider has no brakes (rider.brake_deceleration_mps2): the exact construction does not "
                "cover it",
                excursion.entry_m,
            )
        if any(arc.power_setting != 0.0 for arc in excursion.arcs):
            raise NotAdmissibleError(
                f"the excursion at {excursion.entry_m:.0f}-{excursion.exit_m:.0f} m exceeds the speed limit with power "
                "inside it: the exact construction does not cover it",
                excursion.entry_m,
            )
        envelope = self.envelope(excursion, earliest_m)
        lo = max(earliest_m, excursion.entry_m - _REACH_M)
        hi = min(latest_entry_m, envelope.exit_m)
        cruise = _CruiseCost(self.engine, multiplier, lo, hi)
        key = round(envelope.exit_m)

        def cost(a: float) -> float:
            shot = self._coast(multiplier, envelope, a)
            if shot is None:
                return np.inf
            solution, c = shot
            return cruise(a) + multiplier * float(solution(c)[1]) + envelope.cost_from(c, multiplier)

        best = self._minimum(cost, lo, hi, self.guesses.get(key))
        self.guesses[key] = best
        return self._build(multiplier, envelope, excursion, best, latest_m)

    def _minimum(self, cost: Callable[[float], float], lo: float, hi: float, guess: float | None) -> float:
        """The minimiser of ``cost`` on ``[lo, hi]``: near ``guess`` when it is interior there, else after a scan."""
        if guess is not None and lo < guess < hi:
            a, b = max(lo, guess - _GUESS_WINDOW_M), min(hi, guess + _GUESS_WINDOW_M)
            found = bounded_minimum(cost, a, b, xatol=_XTOL_M)
            if a + 10 * _XTOL_M < found < b - 10 * _XTOL_M and np.isfinite(cost(found)):
                return found
        points = np.linspace(lo, hi, _SCAN_POINTS)
        values = np.array([cost(float(a)) for a in points])
        if not np.any(np.isfinite(values)):
            raise MissedError("slow", f"no coast from the cruise before {hi:.0f} m meets the speed limit")
        k = int(np.argmin(values))
        a, b = float(points[max(k - 1, 0)]), float(points[min(k + 1, points.size - 1)])
        return bounded_minimum(cost, a, b, xatol=_XTOL_M)

    def _coast(
        self, multiplier: float, envelope: Envelope, a: float
    ) -> tuple[Callable[[ArrayLike], FloatArray], float] | None:
        """Coasting from the cruise at ``a`` until it meets ``U``: its dense output and ``c`` [m] (``None``: never)."""
        from optivelo.engines.exact.bang import BangEvents, bang_arc
        from optivelo.model.kernels import power_table

        problem = self.problem
        table = power_table(problem.rider)
        if table is None:
            raise NotAdmissibleError("a descent into a speed limit needs a rider whose N(v) is tabulated")
        v0 = self.engine.cruise_at(a, multiplier)
        y = np.array([v0, 0.0, 0.0, 0.0, 0.0, -problem.rider.mass_kg * v0])

        def envelope_at(s: float) -> float:
            return float(envelope.speed(problem, np.array([s]))[0])

        table_x, table_u = envelope.table(problem)

        def envelope_on(s: FloatArray) -> FloatArray:  # flags the cell of the event; envelope_at places it
            x = np.asarray(s, dtype=float)
            return np.interp(x, table_x, table_u) if x[0] >= table_x[0] else envelope.speed(problem, x)

        events = BangEvents(0.5 * problem.boundary.floor_mps, False, 1.0, envelope_at, envelope_on, after_start=True)
        solution, stop, event, _, _ = bang_arc(
            problem, table, multiplier, 0.0, a, envelope.exit_m, y, events, ADJOINT_RTOL, ADJOINT_ATOL
        )
        if event != "exit":
            return None
        if stop < envelope.meets_m:
            raise NotAdmissibleError(
                f"the coast from {a:.0f} m meets the speed limit at {stop:.0f} m, before the braking into the corner "
                f"at {envelope.landing_m:.0f} m: the exact construction does not cover it",
                stop,
            )
        return solution, stop

    # -- the envelope (the same for every multiplier) -----------------------------------------------------------
    def envelope(self, excursion: Excursion, earliest_m: float) -> Envelope:
        """The envelope under the first stretch where ``excursion`` exceeds the limit (see the module)."""
        problem = self.problem
        limit = speed_limit(problem)
        x = _samples(excursion.entry_m, excursion.exit_m)
        over = excursion.state(x)[0] > limit(x) + _SPEED_SLACK_MPS
        first = int(np.argmax(over))
        last = first + int(np.argmin(over[first:])) if not np.all(over[first:]) else x.size - 1
        bottom = first + int(np.argmin(limit(x[first : last + 1])))
        key = (round(float(x[first])), round(float(x[bottom])))
        if key not in self._envelopes:
            self._envelopes[key] = self._envelope(float(x[bottom]), max(earliest_m, excursion.entry_m - _REACH_M))
        return self._envelopes[key]

    def _envelope(self, bottom_m: float, earliest_m: float) -> Envelope:
        problem = self.problem
        end = problem.course.end_m
        ahead = _samples(bottom_m, min(bottom_m + _REACH_M, end))
        thrust = hold_controls(problem, ahead)[0]
        exit_ = bottom_m if thrust[0] >= 0.0 else self._root(ahead, thrust, lambda s: hold_controls(problem, s)[0])
        behind = _samples(earliest_m, bottom_m)
        margin = hold_controls(problem, behind)[0] + problem.rider.max_brake_force_n
        if np.all(margin >= 0.0):
            held, steps = ride_on_limit(problem, float(behind[0]), exit_)
            return Envelope(exit_, -np.inf, -np.inf, None, np.empty(0), held, float(behind[0]), steps)
        k = behind.size - 1 - int(np.argmax(margin[::-1] < 0.0))  # the last sample that cannot be held
        brake = problem.rider.max_brake_force_n

        def low_margin(s: float) -> float:
            return float(hold_controls(problem, np.array([s]))[0][0]) + brake

        landing = float(brentq(low_margin, float(behind[k]), float(behind[k + 1]), xtol=1e-10,
                               rtol=4 * np.finfo(float).eps))  # fmt: skip
        braking, braking_steps, meets = self._braking(landing, earliest_m)
        held, steps = ride_on_limit(problem, landing, exit_)
        return Envelope(exit_, landing, meets, braking, braking_steps, held, landing, steps)

    @staticmethod
    def _root(x: FloatArray, values: FloatArray, function: Callable[[FloatArray], FloatArray]) -> float:
        """The first sign change of ``values`` from negative along ``x``, refined by Brent's method [m]."""
        k = int(np.argmax(values >= 0.0))
        if values[k] < 0.0:
            raise NotAdmissibleError(
                f"holding the speed limit after {x[0]:.0f} m needs the brakes for more than {x[-1] - x[0]:.0f} m: the "
                "exact construction does not cover it",
                float(x[0]),
            )
        return float(brentq(lambda s: float(function(np.array([s]))[0]), float(x[k - 1]), float(x[k]), xtol=1e-10,
                            rtol=4 * np.finfo(float).eps))

    def _braking(self, landing_m: float, earliest_m: float) -> tuple[OdeSolution, FloatArray, float]:
        """Full braking followed back from the limit at ``u_1`` until it rises above the limit: ``(v, t, W_D, W_F)``."""
        from scipy.integrate import solve_ivp  # here: scipy.integrate takes a while to load

        problem = self.problem
        limit = speed_limit(problem)
        m, brake = problem.rider.mass_kg, problem.rider.max_brake_force_n

        def rates(x: float, y: FloatArray) -> list[float]:
            v = float(y[0])
            drag, rolling, weight = problem.point_forces(x, v)
            return [-(drag + rolling + weight + brake) / (m * v), 1.0 / v, drag, rolling]

        def above(x: float, y: FloatArray) -> float:
            return float(y[0]) - limit.at(x)

        above.terminal = True  # type: ignore[attr-defined]
        above.direction = 1.0  # type: ignore[attr-defined]  # rising above the limit as x falls
        result = solve_ivp(
            rates, (landing_m, earliest_m), np.array([limit.at(landing_m), 0.0, 0.0, 0.0]), method="DOP853",
            dense_output=True, events=[above], rtol=RELATIVE_TOLERANCE, atol=ABSOLUTE_TOLERANCE[[0, 1, 3, 4]],
        )  # fmt: skip
        if result.status < 0:
            raise RuntimeError(f"integration of the braking into the speed limit failed: {result.message}")
        hits = result.t_events[0]
        hits = hits[hits < landing_m - 1e-9]
        meets = float(hits[0]) if hits.size else earliest_m
        return result.sol, np.asarray(result.sol.ts, dtype=float), meets

    # -- the ride kept --------------------------------------------------------------------------------------------
    def _build(
        self, multiplier: float, envelope: Envelope, excursion: Excursion, a: float, latest_m: float
    ) -> LimitRide:
        """The ride from ``a``: approach (coast, braking), the limit, coasting back to the cruise."""
        problem = self.problem
        shot = self._coast(multiplier, envelope, a)
        if shot is None:
            raise MissedError("slow", f"the coast from {a:.0f} m does not meet the speed limit")
        solution, c = shot
        steps = np.asarray(getattr(solution, "ends_m", np.empty(0)), dtype=float)
        coast = BrakeArc(a, c, 0.0, solution, steps[(steps > a) & (steps < c)])
        arcs: tuple[BrakeArc, ...] = (coast,)
        entry = c
        if c < envelope.landing_m:
            assert envelope.braking is not None
            start = np.asarray(solution(c), dtype=float).reshape(6)
            braking = _BrakingState(envelope.braking, start, c)
            inner = envelope.braking_steps_m
            inner = inner[(inner > c) & (inner < envelope.landing_m)]
            arcs = (coast, BrakeArc(c, envelope.landing_m, problem.rider.max_brake_force_n, braking, np.sort(inner)))
            entry = envelope.landing_m
        on_limit = _Offset(envelope.held, entry)
        held_steps = envelope.held_steps_m[(envelope.held_steps_m > entry) & (envelope.held_steps_m < envelope.exit_m)]
        recovery, recovery_steps, end = self._recovery(multiplier, envelope.exit_m, latest_m)
        zone = Zone(excursion.entry_m, excursion.exit_m, entry, envelope.exit_m)
        return LimitRide(zone, BrakedFinish(arcs, 0.0), on_limit, held_steps, recovery, recovery_steps, end, 0.0)

    def _recovery(self, multiplier: float, exit_m: float, latest_m: float) -> tuple[_StateRows, FloatArray, float]:
        """Coasting from the limit at ``w`` until the speed falls to the cruise: ``(v, t, E, W_D, W_F)``, steps, b."""
        from optivelo.engines.exact.bang import BangEvents, bang_arc
        from optivelo.model.kernels import power_table

        problem = self.problem
        table = power_table(problem.rider)
        assert table is not None
        v0 = speed_limit(problem).at(exit_m)
        y = np.array([v0, 0.0, 0.0, 0.0, 0.0, -problem.rider.mass_kg * v0])

        def cruise_on(s: FloatArray) -> FloatArray:
            return self.engine.cruise_speeds(np.asarray(s, dtype=float), multiplier)

        events = BangEvents(0.5 * problem.boundary.floor_mps, False, -1.0,
                            lambda s: self.engine.cruise_at(s, multiplier), cruise_on, after_start=True)
        solution, stop, event, steps, _ = bang_arc(
            problem, table, multiplier, 0.0, exit_m, latest_m, y, events, ADJOINT_RTOL, ADJOINT_ATOL
        )
        if event != "exit":
            raise MissedError("slow", f"coasting after the speed limit at {exit_m:.0f} m never meets the cruise")
        x = _samples(exit_m, stop)
        excess = np.asarray(solution(x), dtype=float)[0] - speed_limit(problem)(x)
        if excess.max() > _SPEED_SLACK_MPS:
            where = float(x[int(np.argmax(excess))])
            raise NotAdmissibleError(
                f"coasting after the speed limit at {exit_m:.0f} m exceeds the limit again at {where:.0f} m (a second "
                "corner on one descent): the exact construction does not cover it",
                where,
            )
        return _StateRows(solution), steps[(steps > exit_m) & (steps < stop)], stop


class _CruiseCost:
    """``int_{x_0}^{a} (T^+ + lambda / V) dx`` [J] for ``a`` in ``[x_0, x_1]``: the trapezoidal rule on fine samples."""

    def __init__(self, engine: DescentEngine, multiplier: float, start_m: float, end_m: float) -> None:
        self.x = _samples(start_m, max(end_m, start_m + _SAMPLE_M))
        speed = engine.cruise_speeds(self.x, multiplier)
        rate = np.maximum(engine.cruise_thrust(self.x, multiplier), 0.0) + multiplier / speed
        self.total = np.concatenate(([0.0], np.cumsum(0.5 * np.diff(self.x) * (rate[1:] + rate[:-1]))))

    def __call__(self, a: float) -> float:
        return float(np.interp(a, self.x, self.total))
